// Dataset metadata (dataset.yaml), the merged per-robot event stream and the DatasetReader entry
// point. Ground truth is read with io/trajectory.hpp; the binary streams are in dataset_streams.cpp.
#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "colrio/io/dataset.hpp"

namespace colrio::io {
namespace {

constexpr const char* kMetadataFile = "dataset.yaml";
constexpr const char* kFormatName = "colrio-dataset";

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Shortest text that reads back as the same double.
std::string num(double v) {
  for (int precision = 6; precision <= 17; ++precision) {
    const std::string s = format("%.*g", precision, v);
    if (std::strtod(s.c_str(), nullptr) == v) return s;
  }
  return format("%.17g", v);
}

std::string vec(const Eigen::Vector3d& v) { return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]"; }

// Metadata parsing with errors naming the file, the key and the line.
struct Fields {
  std::string file;

  [[noreturn]] void fail(const YAML::Node& node, const std::string& key, const std::string& what) const {
    const auto mark = node.Mark();
    throw std::runtime_error(file + (mark.line >= 0 ? ":" + std::to_string(mark.line + 1) : std::string()) + ": " +
                             key + ": " + what);
  }
  YAML::Node child(const YAML::Node& map, const std::string& key, const std::string& path) const {
    if (!map.IsMap()) fail(map, path, "expected a map");
    const YAML::Node n = map[key];
    if (!n) fail(map, path + "." + key, "missing");
    return n;
  }
  template <typename T>
  T get(const YAML::Node& map, const std::string& key, const std::string& path) const {
    const YAML::Node n = child(map, key, path);
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      fail(n, path + "." + key, "cannot read '" + (n.IsScalar() ? n.Scalar() : std::string("<non-scalar>")) + "'");
    }
  }
  double number(const YAML::Node& map, const std::string& key, const std::string& path) const {
    const double v = get<double>(map, key, path);
    if (!std::isfinite(v)) fail(map[key], path + "." + key, "must be finite");
    return v;
  }
  Eigen::Vector3d vector3(const YAML::Node& map, const std::string& key, const std::string& path) const {
    const YAML::Node n = child(map, key, path);
    if (!n.IsSequence() || n.size() != 3) fail(n, path + "." + key, "expected [x, y, z]");
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) {
      try {
        v[i] = n[i].as<double>();
      } catch (const YAML::Exception&) {
        fail(n, path + "." + key, "expected three numbers");
      }
      if (!std::isfinite(v[i])) fail(n, path + "." + key, "must be finite");
    }
    return v;
  }
};

}  // namespace

const RobotInfo& DatasetMetadata::robot(std::uint32_t id) const {
  std::string ids;
  for (const auto& r : robots) {
    if (r.id == id) return r;
    ids += (ids.empty() ? "" : ", ") + std::to_string(r.id);
  }
  throw std::runtime_error("dataset '" + name + "' has no robot " + std::to_string(id) + " (robots: " + ids + ")");
}

RobotInfo with_default_files(RobotInfo robot) {
  const std::string dir = "robot_" + std::to_string(robot.id) + "/";
  robot.imu_file = dir + "imu.bin";
  robot.lidar_file = dir + "lidar.bin";
  robot.uwb_file = dir + "uwb.bin";
  robot.ground_truth_file = "ground_truth/robot_" + std::to_string(robot.id) + ".tum";
  return robot;
}

void write_metadata(const std::filesystem::path& dir, const DatasetMetadata& meta) {
  std::ostringstream y;
  y << "# CoLRIO-DDS dataset (docs/DATASET.md). Units: metres, seconds, radians unless named _deg.\n";
  y << "format: " << kFormatName << "\n";
  y << "format_version: " << meta.format_version << "\n";
  y << "name: \"" << meta.name << "\"\n";
  y << "seed: " << meta.seed << "\n";
  y << "gravity: " << num(meta.gravity) << "\n";
  y << "start_time: " << num(meta.start_time) << "\n";
  y << "end_time: " << num(meta.end_time) << "\n";
  y << "robots:\n";
  for (const auto& r : meta.robots) {
    const Eigen::Quaterniond q(r.body_T_lidar.linear());
    y << "  - id: " << r.id << "\n";
    y << "    name: \"" << r.name << "\"\n";
    y << "    kind: " << r.kind << "\n";
    y << "    files:\n";
    y << "      imu: " << r.imu_file << "\n";
    y << "      lidar: " << r.lidar_file << "\n";
    y << "      uwb: " << r.uwb_file << "\n";
    y << "      ground_truth: " << r.ground_truth_file << "\n";
    y << "    body_T_lidar:\n";
    y << "      translation: " << vec(r.body_T_lidar.translation()) << "\n";
    y << "      rotation_xyzw: [" << num(q.x()) << ", " << num(q.y()) << ", " << num(q.z()) << ", " << num(q.w())
      << "]\n";
    y << "    uwb_antenna: " << vec(r.antenna) << "\n";
    const auto& l = r.lidar;
    y << "    lidar:\n";
    y << "      model: \"" << l.model << "\"\n";
    y << "      rings: " << l.rings << "\n      columns: " << l.columns << "\n      rate_hz: " << num(l.rate_hz)
      << "\n      min_elevation_deg: " << num(l.min_elevation_deg) << "\n      max_elevation_deg: "
      << num(l.max_elevation_deg) << "\n      min_range: " << num(l.min_range) << "\n      max_range: "
      << num(l.max_range) << "\n      range_noise: " << num(l.range_noise) << "\n      dropout: " << num(l.dropout)
      << "\n";
    const auto& i = r.imu;
    y << "    imu:\n";
    y << "      model: \"" << i.model << "\"\n";
    y << "      rate_hz: " << num(i.rate_hz) << "\n      gyro_noise_density: " << num(i.gyro_noise_density)
      << "\n      accel_noise_density: " << num(i.accel_noise_density) << "\n      gyro_bias_random_walk: "
      << num(i.gyro_bias_random_walk) << "\n      accel_bias_random_walk: " << num(i.accel_bias_random_walk)
      << "\n      gyro_bias_initial_sigma: " << num(i.gyro_bias_initial_sigma)
      << "\n      accel_bias_initial_sigma: " << num(i.accel_bias_initial_sigma) << "\n";
    const auto& u = r.uwb;
    y << "    uwb:\n";
    y << "      model: \"" << u.model << "\"\n";
    y << "      rate_hz: " << num(u.rate_hz) << "\n      noise: " << num(u.noise) << "\n      max_range: "
      << num(u.max_range) << "\n";
  }
  const auto path = dir / kMetadataFile;
  std::ofstream out(path, std::ios::binary);
  out << y.str();
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

DatasetMetadata read_metadata(const std::filesystem::path& dir) {
  const auto path = dir / kMetadataFile;
  if (!std::filesystem::exists(path))
    throw std::runtime_error(path.string() + ": missing (is " + dir.string() + " a colrio dataset directory?)");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  const Fields f{path.string()};
  DatasetMetadata m;
  if (f.get<std::string>(root, "format", "") != kFormatName)
    f.fail(root["format"], "format", std::string("expected '") + kFormatName + "'");
  m.format_version = f.get<int>(root, "format_version", "");
  if (m.format_version != 1)
    f.fail(root["format_version"], "format_version", "unsupported version " + std::to_string(m.format_version));
  m.name = f.get<std::string>(root, "name", "");
  m.seed = f.get<std::uint64_t>(root, "seed", "");
  m.gravity = f.number(root, "gravity", "");
  m.start_time = f.number(root, "start_time", "");
  m.end_time = f.number(root, "end_time", "");
  const YAML::Node robots = f.child(root, "robots", "");
  if (!robots.IsSequence() || robots.size() == 0) f.fail(robots, "robots", "expected a non-empty list");
  for (std::size_t k = 0; k < robots.size(); ++k) {
    const YAML::Node r = robots[k];
    const std::string at = "robots[" + std::to_string(k) + "]";
    RobotInfo info;
    info.id = f.get<std::uint32_t>(r, "id", at);
    for (const auto& other : m.robots)
      if (other.id == info.id) f.fail(r["id"], at + ".id", "duplicate robot id " + std::to_string(info.id));
    info.name = f.get<std::string>(r, "name", at);
    info.kind = f.get<std::string>(r, "kind", at);
    const YAML::Node files = f.child(r, "files", at);
    info.imu_file = f.get<std::string>(files, "imu", at + ".files");
    info.lidar_file = f.get<std::string>(files, "lidar", at + ".files");
    info.uwb_file = f.get<std::string>(files, "uwb", at + ".files");
    info.ground_truth_file = f.get<std::string>(files, "ground_truth", at + ".files");
    const YAML::Node ext = f.child(r, "body_T_lidar", at);
    const Eigen::Vector3d t = f.vector3(ext, "translation", at + ".body_T_lidar");
    const YAML::Node qn = f.child(ext, "rotation_xyzw", at + ".body_T_lidar");
    if (!qn.IsSequence() || qn.size() != 4) f.fail(qn, at + ".body_T_lidar.rotation_xyzw", "expected [qx, qy, qz, qw]");
    Eigen::Quaterniond q(qn[3].as<double>(), qn[0].as<double>(), qn[1].as<double>(), qn[2].as<double>());
    if (!(std::fabs(q.norm() - 1.0) < 1e-6))
      f.fail(qn, at + ".body_T_lidar.rotation_xyzw", "must be a unit quaternion");
    info.body_T_lidar = Eigen::Isometry3d::Identity();
    info.body_T_lidar.linear() = q.normalized().toRotationMatrix();
    info.body_T_lidar.translation() = t;
    info.antenna = f.vector3(r, "uwb_antenna", at);
    const YAML::Node l = f.child(r, "lidar", at);
    const std::string la = at + ".lidar";
    info.lidar.model = f.get<std::string>(l, "model", la);
    info.lidar.rings = f.get<int>(l, "rings", la);
    if (info.lidar.rings < 1 || info.lidar.rings > 256) f.fail(l["rings"], la + ".rings", "must be in 1..256");
    info.lidar.columns = f.get<int>(l, "columns", la);
    info.lidar.rate_hz = f.number(l, "rate_hz", la);
    info.lidar.min_elevation_deg = f.number(l, "min_elevation_deg", la);
    info.lidar.max_elevation_deg = f.number(l, "max_elevation_deg", la);
    info.lidar.min_range = f.number(l, "min_range", la);
    info.lidar.max_range = f.number(l, "max_range", la);
    info.lidar.range_noise = f.number(l, "range_noise", la);
    info.lidar.dropout = f.number(l, "dropout", la);
    const YAML::Node i = f.child(r, "imu", at);
    const std::string ia = at + ".imu";
    info.imu.model = f.get<std::string>(i, "model", ia);
    info.imu.rate_hz = f.number(i, "rate_hz", ia);
    info.imu.gyro_noise_density = f.number(i, "gyro_noise_density", ia);
    info.imu.accel_noise_density = f.number(i, "accel_noise_density", ia);
    info.imu.gyro_bias_random_walk = f.number(i, "gyro_bias_random_walk", ia);
    info.imu.accel_bias_random_walk = f.number(i, "accel_bias_random_walk", ia);
    info.imu.gyro_bias_initial_sigma = f.number(i, "gyro_bias_initial_sigma", ia);
    info.imu.accel_bias_initial_sigma = f.number(i, "accel_bias_initial_sigma", ia);
    const YAML::Node u = f.child(r, "uwb", at);
    const std::string ua = at + ".uwb";
    info.uwb.model = f.get<std::string>(u, "model", ua);
    info.uwb.rate_hz = f.number(u, "rate_hz", ua);
    info.uwb.noise = f.number(u, "noise", ua);
    info.uwb.max_range = f.number(u, "max_range", ua);
    m.robots.push_back(std::move(info));
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
RobotEventStream::RobotEventStream(const std::filesystem::path& dir, const RobotInfo& robot)
    : imu_reader_(dir / robot.imu_file), lidar_reader_(dir / robot.lidar_file), uwb_reader_(dir / robot.uwb_file) {
  if (imu_reader_.robot_id() != robot.id || lidar_reader_.robot_id() != robot.id || uwb_reader_.robot_id() != robot.id)
    throw std::runtime_error((dir / robot.imu_file).parent_path().string() + ": stream files belong to another robot id than " +
                             std::to_string(robot.id));
  has_imu_ = imu_reader_.next(imu_next_);
  has_lidar_ = lidar_reader_.next(lidar_next_);
  has_uwb_ = uwb_reader_.next(uwb_next_);
}

bool RobotEventStream::next(Event& event) {
  const double inf = std::numeric_limits<double>::infinity();
  const double ti = has_imu_ ? imu_next_.t : inf;
  const double tl = has_lidar_ ? lidar_next_.end_time() : inf;
  const double tu = has_uwb_ ? uwb_next_.t : inf;
  if (!has_imu_ && !has_lidar_ && !has_uwb_) return false;
  if (has_imu_ && ti <= tl && ti <= tu) {
    event = {Kind::Imu, ti};
    imu_ = imu_next_;
    has_imu_ = imu_reader_.next(imu_next_);
  } else if (has_lidar_ && tl <= tu) {
    event = {Kind::Lidar, tl};
    std::swap(lidar_, lidar_next_);  // keeps both buffers alive: no allocation per frame
    has_lidar_ = lidar_reader_.next(lidar_next_);
  } else {
    event = {Kind::Uwb, tu};
    uwb_ = uwb_next_;
    has_uwb_ = uwb_reader_.next(uwb_next_);
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
DatasetReader::DatasetReader(std::filesystem::path dir) : dir_(std::move(dir)), meta_(read_metadata(dir_)) {}

ImuReader DatasetReader::imu(std::uint32_t id) const { return ImuReader(dir_ / meta_.robot(id).imu_file); }
LidarReader DatasetReader::lidar(std::uint32_t id) const { return LidarReader(dir_ / meta_.robot(id).lidar_file); }
UwbReader DatasetReader::uwb(std::uint32_t id) const { return UwbReader(dir_ / meta_.robot(id).uwb_file); }
RobotEventStream DatasetReader::events(std::uint32_t id) const { return RobotEventStream(dir_, meta_.robot(id)); }
Trajectory DatasetReader::ground_truth(std::uint32_t id) const {
  return read_tum((dir_ / meta_.robot(id).ground_truth_file).string());
}

}  // namespace colrio::io
