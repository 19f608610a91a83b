#include "colrio/io/murp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <unordered_map>

namespace colrio::io {
namespace {

namespace fs = std::filesystem;

// The files write I_J, I_J_t and I_J_err to full double precision, so I_J_err is I_J - I_J_t to
// rounding; a larger difference means the columns do not come from the same numbers.
constexpr double kErrTolerance = 1e-6;

// What a recording's file name says about it.
struct FileName {
  int trial = 0, base = 0, target = 0;
  double window_s = 0.0, step_s = 0.0;
};

std::optional<FileName> parse_file_name(const std::string& name) {
  // Few digits, so that std::stoi cannot overflow.
  static const std::regex pattern(
      R"((\d{1,4})_base-(\d{1,4})_targ-(\d{1,4})_win-(\d{1,4}(?:\.\d+)?)_step-(\d{1,4}(?:\.\d+)?)\.csv)");
  std::smatch m;
  if (!std::regex_match(name, m, pattern)) return std::nullopt;
  return FileName{std::stoi(m[1]), std::stoi(m[2]), std::stoi(m[3]), std::stod(m[4]), std::stod(m[5])};
}

std::string antenna_pair(int i, int j) { return std::to_string(i + 1) + "_" + std::to_string(j + 1); }

std::string str(double v) {
  std::ostringstream s;
  s.precision(12);
  s << v;
  return s.str();
}

// Plain comma-separated fields (the files quote nothing); an empty field stays a field, so that a
// row with a missing value still has the header's count and fails as "not a number".
std::vector<std::string> split_fields(std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();  // CRLF line ends
  std::vector<std::string> fields;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma - start));
    if (comma == std::string::npos) return fields;
    start = comma + 1;
  }
}

// Where the columns a recording needs stand in the header.
struct Columns {
  struct Range {
    std::size_t measured = 0, truth = 0, err = 0, window_std = 0;
  };
  std::vector<std::string> names;  // the whole header, to name a column in errors
  std::size_t t = 0;
  std::array<std::array<Range, kMurpAntennas>, kMurpAntennas> ranges{};
};

Columns find_columns(const std::string& header, const std::string& path) {
  Columns c;
  c.names = split_fields(header);
  std::unordered_map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < c.names.size(); ++k) {
    if (!index.emplace(c.names[k], k).second)
      throw std::runtime_error(path + ": column '" + c.names[k] + "' appears twice in the header");
  }
  auto at = [&](const std::string& name) {
    const auto it = index.find(name);
    if (it == index.end()) throw std::runtime_error(path + ": missing column '" + name + "'");
    return it->second;
  };
  c.t = at("t");
  for (int i = 0; i < kMurpAntennas; ++i) {
    for (int j = 0; j < kMurpAntennas; ++j) {
      const std::string pair = antenna_pair(i, j);
      c.ranges[i][j] = {at(pair), at(pair + "_t"), at(pair + "_err"), at(pair + "_std")};
    }
  }
  return c;
}

// A data line that can name itself (file:line) in errors.
struct Line {
  const std::string& path;
  std::size_t number;
  const Columns& columns;

  [[noreturn]] void fail(const std::string& problem) const {
    throw std::runtime_error(path + ":" + std::to_string(number) + ": " + problem);
  }

  // Every field, the poses too, as a finite number: a NaN anywhere marks a broken export.
  std::vector<double> values(const std::string& text) const {
    const std::vector<std::string> fields = split_fields(text);
    if (fields.size() != columns.names.size())
      fail(std::to_string(fields.size()) + " fields, the header has " + std::to_string(columns.names.size()));
    std::vector<double> values(fields.size());
    for (std::size_t k = 0; k < fields.size(); ++k) {
      const std::string& s = fields[k];
      const std::string cell = "column '" + columns.names[k] + "' value '" + s + "'";
      char* end = nullptr;
      values[k] = std::strtod(s.c_str(), &end);
      if (end == s.c_str() || *end != '\0') fail(cell + " is not a number");
      if (!std::isfinite(values[k])) fail(cell + " is not finite");
    }
    return values;
  }

  MurpRow row(const std::vector<double>& v) const {
    MurpRow row;
    row.t = v[columns.t];
    for (int i = 0; i < kMurpAntennas; ++i) {
      for (int j = 0; j < kMurpAntennas; ++j) {
        const Columns::Range& k = columns.ranges[i][j];
        MurpRange& r = row.ranges[i][j];
        r = {v[k.measured], v[k.truth], v[k.window_std]};
        const std::string pair = antenna_pair(i, j);
        if (std::abs(v[k.err] - (r.measured - r.truth)) > kErrTolerance)
          fail("column '" + pair + "_err' is " + str(v[k.err]) + " but " + pair + " - " + pair + "_t is " +
               str(r.measured - r.truth) + ": the file is inconsistent");
        if (r.window_std < 0.0) fail("column '" + pair + "_std' is negative: " + str(r.window_std));
      }
    }
    return row;
  }
};

}  // namespace

MurpPairRecording read_murp_csv(const std::string& path) {
  const std::optional<FileName> name = parse_file_name(fs::path(path).filename().string());
  if (!name) throw std::runtime_error(path + ": not a MURP file name (TRIAL_base-A_targ-B_win-W_step-S.csv)");
  if (name->base == name->target)
    throw std::runtime_error(path + ": base and target are the same agent " + std::to_string(name->base));
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open MURP file");
  std::string text;
  if (!std::getline(in, text)) throw std::runtime_error(path + ": empty file, no header");
  const Columns columns = find_columns(text, path);

  MurpPairRecording recording;
  recording.path = path;
  recording.trial = name->trial;
  recording.base = name->base;
  recording.target = name->target;
  recording.window_s = name->window_s;
  recording.step_s = name->step_s;
  for (std::size_t number = 2; std::getline(in, text); ++number) {
    if (text.empty() || text == "\r") continue;  // a blank last line
    const Line line{path, number, columns};
    const MurpRow row = line.row(line.values(text));
    if (!recording.rows.empty() && !(row.t > recording.rows.back().t))
      line.fail("t " + str(row.t) + " is not after the previous row's t " + str(recording.rows.back().t));
    recording.rows.push_back(row);
  }
  if (in.bad()) throw std::runtime_error(path + ": read error");
  if (recording.rows.empty()) throw std::runtime_error(path + ": no data rows");
  return recording;
}

std::vector<MurpPairRecording> read_murp_dir(const std::string& dir) {
  std::error_code ec;
  fs::directory_iterator entries(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot read directory: " + ec.message());
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : entries) {
    if (e.is_regular_file() && parse_file_name(e.path().filename().string())) files.push_back(e.path());
  }
  if (files.empty())
    throw std::runtime_error(dir + ": no MURP recordings (TRIAL_base-A_targ-B_win-W_step-S.csv) in the directory");
  std::sort(files.begin(), files.end());
  std::vector<MurpPairRecording> recordings;
  for (const fs::path& f : files) recordings.push_back(read_murp_csv(f.string()));
  return recordings;
}

}  // namespace colrio::io
