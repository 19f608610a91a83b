#include "colrio/io/trajectory.hpp"

#include "colrio/geometry/so3.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <ostream>
#include <sstream>

namespace colrio::io {

namespace {

std::string error_text(const std::string& file, std::size_t line, const std::string& problem) {
  std::ostringstream s;
  s << file << ':';
  if (line > 0) s << line << ':';
  s << ' ' << problem;
  return s.str();
}

std::string format_double(double value) {
  // Shortest text that parses back to the same double; locale-independent.
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

/// One data line split into numbers. Returns false for blank and comment-only lines.
bool parse_numbers(const std::string& text, const std::string& file, std::size_t line_number,
                   std::vector<double>& numbers) {
  numbers.clear();
  const std::size_t end_of_data = std::min(text.find('#'), text.size());
  std::size_t i = 0;
  while (i < end_of_data) {
    while (i < end_of_data && is_space(text[i])) ++i;
    if (i == end_of_data) break;
    std::size_t token_end = i;
    while (token_end < end_of_data && !is_space(text[token_end])) ++token_end;
    const char* first = text.data() + i;
    const char* last = text.data() + token_end;
    if (*first == '+') ++first;  // from_chars rejects an explicit plus sign
    double value = 0.0;
    const auto result = std::from_chars(first, last, value);
    const std::string token = text.substr(i, token_end - i);
    if (result.ec == std::errc::result_out_of_range) {
      throw TrajectoryError(file, line_number,
                            "field " + std::to_string(numbers.size() + 1) + " '" + token + "' is out of range");
    }
    if (result.ec != std::errc() || result.ptr != last) {
      throw TrajectoryError(file, line_number,
                            "field " + std::to_string(numbers.size() + 1) + " '" + token + "' is not a number");
    }
    if (!std::isfinite(value)) {
      throw TrajectoryError(file, line_number,
                            "field " + std::to_string(numbers.size() + 1) + " is NaN or infinite");
    }
    numbers.push_back(value);
    i = token_end;
  }
  return !numbers.empty();
}

void expect_field_count(const std::vector<double>& numbers, std::size_t expected, const char* layout,
                        const std::string& file, std::size_t line_number) {
  if (numbers.size() != expected) {
    throw TrajectoryError(file, line_number,
                          "expected " + std::to_string(expected) + " fields (" + layout + "), found " +
                              std::to_string(numbers.size()));
  }
}

/// Calls on_line(numbers, line_number) for every line holding data; blank and comment lines are skipped.
template <typename OnLine>
void for_each_data_line(std::istream& in, const std::string& name, OnLine on_line) {
  std::string text;
  std::vector<double> numbers;
  std::size_t line_number = 0;
  while (std::getline(in, text)) {
    ++line_number;
    if (parse_numbers(text, name, line_number, numbers)) on_line(numbers, line_number);
  }
  if (in.bad()) throw TrajectoryError(name, line_number, "read error");
}

std::ifstream open_for_reading(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw TrajectoryError(path, 0, "cannot open for reading");
  return in;
}

template <typename Writer>
void write_file(const std::string& path, const Trajectory& trajectory, Writer write) {
  // Render first so that a trajectory the writer rejects leaves no partial file behind.
  std::ostringstream text;
  write(text, trajectory);
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw TrajectoryError(path, 0, "cannot open for writing");
  out << text.str();
  out.close();
  if (!out) throw TrajectoryError(path, 0, "write failed");
}

}  // namespace

TrajectoryError::TrajectoryError(const std::string& file, std::size_t line, const std::string& problem)
    : std::runtime_error(error_text(file, line, problem)), file_(file), line_(line) {}

Trajectory read_tum(std::istream& in, const std::string& name) {
  Trajectory trajectory;
  std::size_t previous_line = 0;
  for_each_data_line(in, name, [&](const std::vector<double>& n, std::size_t line_number) {
    expect_field_count(n, 8, "t x y z qx qy qz qw", name, line_number);
    const double stamp = n[0];
    if (!trajectory.stamps.empty() && !(stamp > trajectory.stamps.back())) {
      throw TrajectoryError(name, line_number,
                            "timestamp " + format_double(stamp) + " is not greater than " +
                                format_double(trajectory.stamps.back()) + " on line " +
                                std::to_string(previous_line));
    }
    const Eigen::Quaterniond q(n[7], n[4], n[5], n[6]);
    const double norm = q.norm();
    if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
      throw TrajectoryError(name, line_number,
                            "quaternion norm " + format_double(norm) + " is not 1 (tolerance " +
                                format_double(kQuaternionNormTolerance) + ")");
    }
    trajectory.stamps.push_back(stamp);
    trajectory.poses.push_back(geometry::make_pose(q, Eigen::Vector3d(n[1], n[2], n[3])));
    previous_line = line_number;
  });
  return trajectory;
}

Trajectory read_tum(const std::string& path) {
  std::ifstream in = open_for_reading(path);
  return read_tum(in, path);
}

void write_tum(std::ostream& out, const Trajectory& trajectory) {
  if (trajectory.stamps.size() != trajectory.poses.size()) {
    throw TrajectoryError("<tum output>", 0,
                          "TUM needs one timestamp per pose: " + std::to_string(trajectory.stamps.size()) +
                              " stamps for " + std::to_string(trajectory.poses.size()) + " poses");
  }
  for (std::size_t i = 1; i < trajectory.stamps.size(); ++i) {
    if (!(trajectory.stamps[i] > trajectory.stamps[i - 1])) {
      throw TrajectoryError("<tum output>", 0,
                            "timestamps must increase: pose " + std::to_string(i) + " has " +
                                format_double(trajectory.stamps[i]) + " after " +
                                format_double(trajectory.stamps[i - 1]));
    }
  }
  for (std::size_t i = 0; i < trajectory.poses.size(); ++i) write_tum_pose(out, trajectory.stamps[i], trajectory.poses[i]);
}

void write_tum_pose(std::ostream& out, double stamp, const Eigen::Isometry3d& T) {
  Eigen::Quaterniond q(T.linear());
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // one sign for the same rotation
  const Eigen::Vector3d t = T.translation();
  out << format_double(stamp) << ' ' << format_double(t.x()) << ' ' << format_double(t.y()) << ' '
      << format_double(t.z()) << ' ' << format_double(q.x()) << ' ' << format_double(q.y()) << ' '
      << format_double(q.z()) << ' ' << format_double(q.w()) << '\n';
}

void write_tum(const std::string& path, const Trajectory& trajectory) {
  write_file(path, trajectory, [](std::ostream& out, const Trajectory& t) { write_tum(out, t); });
}

Trajectory read_kitti(std::istream& in, const std::string& name) {
  Trajectory trajectory;
  for_each_data_line(in, name, [&](const std::vector<double>& n, std::size_t line_number) {
    expect_field_count(n, 12, "3x4 matrix row by row", name, line_number);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int row = 0; row < 3; ++row) {
      for (int col = 0; col < 4; ++col) T.matrix()(row, col) = n[4 * row + col];
    }
    const Eigen::Matrix3d R = T.linear();
    const double off_identity = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (off_identity > kRotationOrthonormalityTolerance) {
      throw TrajectoryError(name, line_number,
                            "rotation block is not orthonormal (max |R^T R - I| = " + format_double(off_identity) +
                                ")");
    }
    if (R.determinant() < 0.0) {
      throw TrajectoryError(name, line_number, "rotation block is a reflection (determinant < 0)");
    }
    trajectory.poses.push_back(T);
  });
  return trajectory;
}

Trajectory read_kitti(const std::string& path) {
  std::ifstream in = open_for_reading(path);
  return read_kitti(in, path);
}

void write_kitti(std::ostream& out, const Trajectory& trajectory) {
  for (const Eigen::Isometry3d& T : trajectory.poses) {
    for (int row = 0; row < 3; ++row) {
      for (int col = 0; col < 4; ++col) {
        if (row > 0 || col > 0) out << ' ';
        out << format_double(T.matrix()(row, col));
      }
    }
    out << '\n';
  }
}

void write_kitti(const std::string& path, const Trajectory& trajectory) {
  write_file(path, trajectory, [](std::ostream& out, const Trajectory& t) { write_kitti(out, t); });
}

}  // namespace colrio::io
