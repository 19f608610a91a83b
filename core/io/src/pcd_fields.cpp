#include "colrio/io/pcd_fields.hpp"

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace colrio::io {
namespace {

struct Field {
  std::string name;
  std::size_t size = 4, count = 1;
  char type = 'F';
};

struct Header {
  std::vector<Field> fields;
  std::size_t points = 0, point_bytes = 0;
  std::string data;
};

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::size_t parse_size(const std::string& path, const std::string& key, const std::string& token) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(token.c_str(), &end, 10);
  if (token.empty() || token[0] == '-' || *end != '\0' || v > (1ull << 40)) {
    fail(path, key + " value '" + token + "' is not a count");
  }
  return static_cast<std::size_t>(v);
}

std::vector<std::string> words(std::istringstream& in) {
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// Checks the per-field lists against FIELDS and each type against what a PCD can hold.
void finish_fields(const std::string& path, Header& h, const std::vector<std::string>& sizes,
                   const std::vector<std::string>& types, const std::vector<std::string>& counts) {
  const std::size_t n = h.fields.size();
  if (n == 0) fail(path, "header has no FIELDS");
  if (sizes.size() != n || types.size() != n || (!counts.empty() && counts.size() != n)) {
    fail(path, "header's SIZE, TYPE or COUNT does not list one entry per field");
  }
  for (std::size_t i = 0; i < n; ++i) {
    Field& f = h.fields[i];
    f.size = parse_size(path, "SIZE", sizes[i]);
    f.count = counts.empty() ? 1 : parse_size(path, "COUNT", counts[i]);
    f.type = types[i].size() == 1 ? types[i][0] : '?';
    const bool ok = (f.type == 'F' && (f.size == 4 || f.size == 8)) ||
                    ((f.type == 'I' || f.type == 'U') &&
                     (f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8));
    if (!ok || f.count == 0 || f.count > 4096) {
      fail(path, "field '" + f.name + "' has TYPE " + types[i] + " SIZE " + sizes[i] +
                     " COUNT " + std::to_string(f.count) + ", which this reader does not take");
    }
    h.point_bytes += f.size * f.count;
  }
}

Header read_header(const std::string& path, std::istream& in) {
  Header h;
  std::vector<std::string> sizes, types, counts;
  std::size_t width = 0, height = 1;
  bool have_points = false;
  for (std::string line; h.data.empty() && std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string key;
    fields >> key;
    std::vector<std::string> values = words(fields);
    if (key == "FIELDS" || key == "COLUMNS") {
      for (const auto& v : values) h.fields.push_back(Field{v});
    } else if (key == "SIZE") {
      sizes = values;
    } else if (key == "TYPE") {
      types = values;
    } else if (key == "COUNT") {
      counts = values;
    } else if ((key == "WIDTH" || key == "HEIGHT" || key == "POINTS" || key == "DATA") &&
               values.size() == 1) {
      if (key == "WIDTH") width = parse_size(path, key, values[0]);
      if (key == "HEIGHT") height = parse_size(path, key, values[0]);
      if (key == "POINTS") h.points = parse_size(path, key, values[0]), have_points = true;
      if (key == "DATA") h.data = values[0];
    } else if (key != "VERSION" && key != "VIEWPOINT") {
      fail(path, "unexpected header line '" + line + "' (not a PCD file?)");
    }
  }
  if (h.data.empty()) fail(path, "no DATA line (not a PCD file, or a truncated header)");
  if (!have_points) h.points = width * height;
  finish_fields(path, h, sizes, types, counts);
  return h;
}

double load_value(const unsigned char* p, const Field& f) {
  if (f.type == 'F') {
    if (f.size == 4) { float v; std::memcpy(&v, p, 4); return v; }
    double v; std::memcpy(&v, p, 8); return v;
  }
  std::uint64_t bits = 0;
  std::memcpy(&bits, p, f.size);  // little-endian, as PCD binary is
  if (f.type == 'U') return static_cast<double>(bits);
  const unsigned shift = static_cast<unsigned>(64 - 8 * f.size);  // sign-extend
  return static_cast<double>(static_cast<std::int64_t>(bits << shift) >> shift);
}

void read_binary(const std::string& path, std::istream& in, const Header& h, PcdFields& out) {
  const std::streampos start = in.tellg();
  in.seekg(0, std::ios::end);
  const auto available = static_cast<std::size_t>(in.tellg() - start);
  in.seekg(start);
  if (h.point_bytes != 0 && available / h.point_bytes < h.points) {
    fail(path, "binary data holds " + std::to_string(available) + " bytes, fewer than " +
                   std::to_string(h.points) + " points of " + std::to_string(h.point_bytes));
  }
  std::vector<unsigned char> point(h.point_bytes);
  for (auto& column : out.columns) column.resize(h.points);
  for (std::size_t i = 0; i < h.points; ++i) {
    in.read(reinterpret_cast<char*>(point.data()), static_cast<std::streamsize>(point.size()));
    const unsigned char* p = point.data();
    std::size_t k = 0;
    for (const Field& f : h.fields) {
      for (std::size_t c = 0; c < f.count; ++c, p += f.size) out.columns[k++][i] = load_value(p, f);
    }
  }
  if (!in) fail(path, "binary data ends early");
}

void read_ascii(const std::string& path, std::istream& in, const Header& h, PcdFields& out) {
  std::string line;
  for (std::size_t i = 0; i < h.points; ++i) {
    do {
      if (!std::getline(in, line)) {
        fail(path, "ascii data ends after " + std::to_string(i) + " of " +
                       std::to_string(h.points) + " points");
      }
    } while (line.find_first_not_of(" \t\r") == std::string::npos);
    std::istringstream values(line);
    for (std::size_t k = 0; k < out.columns.size(); ++k) {
      std::string token;
      char* end = nullptr;
      if (!(values >> token)) fail(path, "ascii point " + std::to_string(i) + " has too few values");
      const double v = std::strtod(token.c_str(), &end);
      if (*end != '\0') fail(path, "ascii point " + std::to_string(i) + ": '" + token + "'");
      out.columns[k].push_back(v);
    }
  }
}

}  // namespace

bool PcdFields::has(const std::string& name) const {
  for (const auto& n : names) {
    if (n == name) return true;
  }
  return false;
}

const std::vector<double>& PcdFields::column(const std::string& name) const {
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (names[k] == name) return columns[k];
  }
  std::string list;
  for (const auto& n : names) list += " " + n;
  throw std::runtime_error(path + ": no field '" + name + "' (fields:" + list + ")");
}

PcdFields read_pcd_fields(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open");
  const Header h = read_header(path, in);
  PcdFields out;
  out.path = path;
  out.points = h.points;
  for (const Field& f : h.fields) {
    for (std::size_t c = 0; c < f.count; ++c) {
      out.names.push_back(f.count == 1 ? f.name : f.name + "_" + std::to_string(c));
    }
  }
  out.columns.resize(out.names.size());
  if (h.data == "binary") {
    read_binary(path, in, h, out);
  } else if (h.data == "ascii") {
    read_ascii(path, in, h, out);
  } else {
    fail(path, "DATA " + h.data + " is not read here (ascii and binary are; read_pcd takes "
                                  "binary_compressed)");
  }
  return out;
}

}  // namespace colrio::io
