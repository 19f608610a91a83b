#include "colrio/io/pyfg.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include <Eigen/Cholesky>

namespace colrio::io {
namespace {

// A tokenised line that can name itself (file:line) in errors.
struct Line {
  const std::string& file;
  std::size_t number;
  std::vector<std::string> fields;

  [[noreturn]] void fail(const std::string& problem) const {
    throw std::runtime_error(file + ":" + std::to_string(number) + ": " + problem);
  }
  void expect_fields(std::size_t n) const {
    const std::size_t have = fields.size() - 1;
    if (have != n)
      fail(fields[0] + " has " + std::to_string(have) + " fields, expected " + std::to_string(n));
  }
  double number_at(std::size_t i) const {
    const std::string& s = fields[i];
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0') fail("field " + std::to_string(i) + " '" + s + "' is not a number");
    if (!std::isfinite(v) || errno == ERANGE) fail("field " + std::to_string(i) + " '" + s + "' is not finite");
    return v;
  }
};

}  // namespace

PyfgGraph parse_pyfg(std::istream& in, const std::string& name) {
  PyfgGraph graph;
  std::unordered_map<std::string, std::size_t> defined;  // variable name -> line
  struct Reference {
    std::size_t line;
    std::string name;
  };
  std::vector<Reference> references;

  auto define = [&](const Line& l, const std::string& var) {
    const auto [it, inserted] = defined.emplace(var, l.number);
    if (!inserted) l.fail("variable '" + var + "' already defined on line " + std::to_string(it->second));
  };

  std::string text;
  for (std::size_t number = 1; std::getline(in, text); ++number) {
    Line l{name, number, {}};
    std::istringstream tokens(text);
    for (std::string t; tokens >> t;) l.fields.push_back(t);
    if (l.fields.empty() || l.fields[0][0] == '#') continue;
    const std::string& tag = l.fields[0];
    if (tag == "VERTEX_SE2") {
      l.expect_fields(5);
      PyfgPose p{l.number_at(1), l.fields[2], {l.number_at(3), l.number_at(4), l.number_at(5)}};
      define(l, p.name);
      graph.poses.push_back(std::move(p));
    } else if (tag == "VERTEX_XY") {
      l.expect_fields(3);
      PyfgLandmark m{l.fields[1], {l.number_at(2), l.number_at(3)}};
      define(l, m.name);
      graph.landmarks.push_back(std::move(m));
    } else if (tag == "EDGE_SE2") {
      l.expect_fields(12);
      PyfgRelativePose e;
      e.time = l.number_at(1);
      e.from = l.fields[2];
      e.to = l.fields[3];
      e.measurement = {l.number_at(4), l.number_at(5), l.number_at(6)};
      std::size_t k = 7;
      for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j) e.covariance(i, j) = e.covariance(j, i) = l.number_at(k++);
      if (Eigen::LLT<Eigen::Matrix3d>(e.covariance).info() != Eigen::Success)
        l.fail("covariance is not positive definite");
      references.push_back({number, e.from});
      references.push_back({number, e.to});
      graph.relative_poses.push_back(std::move(e));
    } else if (tag == "EDGE_RANGE") {
      l.expect_fields(5);
      PyfgRange r{l.number_at(1), l.fields[2], l.fields[3], l.number_at(4), l.number_at(5)};
      if (r.range < 0.0) l.fail("negative range " + l.fields[4]);
      if (r.variance <= 0.0) l.fail("range variance " + l.fields[5] + " is not positive");
      references.push_back({number, r.from});
      references.push_back({number, r.to});
      graph.ranges.push_back(std::move(r));
    } else {
      l.fail("unsupported record type '" + tag + "'");
    }
  }
  if (in.bad()) throw std::runtime_error(name + ": read error");
  for (const Reference& r : references) {
    if (!defined.count(r.name))
      throw std::runtime_error(name + ":" + std::to_string(r.line) + ": unknown variable '" + r.name + "'");
  }
  return graph;
}

PyfgGraph read_pyfg(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open pyfg file");
  return parse_pyfg(in, path);
}

}  // namespace colrio::io
