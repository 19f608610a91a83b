#include "colrio/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "colrio/sim/random.hpp"

namespace colrio::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A YAML node that knows where it is, so every error names the file, the line and the key.
class Field {
 public:
  Field(YAML::Node node, std::string path, const std::string* file) : node_(node), path_(std::move(path)), file_(file) {}

  const std::string& path() const { return path_; }
  const YAML::Node& yaml() const { return node_; }

  [[noreturn]] void fail(const std::string& what) const {
    const auto mark = node_.Mark();
    std::string where = *file_;
    if (mark.line >= 0) where += ":" + std::to_string(mark.line + 1);
    throw ScenarioError(where + ": " + (path_.empty() ? std::string("(top level)") : path_) + ": " + what);
  }

  bool is_map() const { return node_.IsMap(); }
  bool is_sequence() const { return node_.IsSequence(); }
  std::size_t size() const { return node_.size(); }

  /// Rejects keys outside `allowed` (catches typos such as "raduis").
  void allow(std::initializer_list<const char*> allowed) const {
    if (!node_.IsMap()) fail("expected a map of keys");
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        Field(kv.first, join(key), file_).fail("unknown key (allowed: " + list + ")");
      }
    }
  }

  bool has(const std::string& key) const { return node_.IsMap() && node_[key]; }
  Field operator[](const std::string& key) const {
    if (!node_.IsMap()) fail("expected a map of keys");
    const YAML::Node child = node_[key];
    if (!child) fail("missing required key '" + key + "'");
    return Field(child, join(key), file_);
  }
  Field at(std::size_t i) const { return Field(node_[i], path_ + "[" + std::to_string(i) + "]", file_); }

  std::string text() const {
    if (!node_.IsScalar()) fail("expected a single value");
    return node_.Scalar();
  }
  double number() const {
    if (!node_.IsScalar()) fail("expected a number");
    double v;
    try {
      v = node_.as<double>();
    } catch (const YAML::Exception&) {
      fail("expected a number, got '" + node_.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail("must be finite, got '" + node_.Scalar() + "'");
    return v;
  }
  double number_in(double lo, double hi) const {
    const double v = number();
    if (v < lo || v > hi) fail("must be in [" + fmt(lo) + ", " + fmt(hi) + "], got " + fmt(v));
    return v;
  }
  double positive() const {
    const double v = number();
    if (!(v > 0.0)) fail("must be positive, got " + fmt(v));
    return v;
  }
  double non_negative() const {
    const double v = number();
    if (v < 0.0) fail("must not be negative, got " + fmt(v));
    return v;
  }
  bool boolean() const {
    if (!node_.IsScalar()) fail("expected true or false");
    bool v;
    try {
      v = node_.as<bool>();
    } catch (const YAML::Exception&) {
      fail("expected true or false, got '" + node_.Scalar() + "'");
    }
    return v;
  }
  long long integer(long long lo, long long hi) const {
    if (!node_.IsScalar()) fail("expected an integer");
    long long v;
    try {
      v = node_.as<long long>();
    } catch (const YAML::Exception&) {
      fail("expected an integer, got '" + node_.Scalar() + "'");
    }
    if (v < lo || v > hi) fail("must be in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " + std::to_string(v));
    return v;
  }
  /// A list of numbers of one of the allowed lengths.
  std::vector<double> numbers(std::initializer_list<std::size_t> lengths) const {
    std::string expect;
    for (auto n : lengths) expect += (expect.empty() ? "" : " or ") + std::to_string(n);
    if (!node_.IsSequence() || std::find(lengths.begin(), lengths.end(), node_.size()) == lengths.end())
      fail("expected a list of " + expect + " numbers");
    std::vector<double> out;
    for (std::size_t i = 0; i < node_.size(); ++i) out.push_back(at(i).number());
    return out;
  }
  /// [lo, hi] range (or a single number meaning lo = hi), for scattered object sizes.
  std::pair<double, double> span() const {
    if (node_.IsScalar()) {
      const double v = positive();
      return {v, v};
    }
    const auto v = numbers({2});
    if (!(v[0] > 0.0) || v[1] < v[0]) fail("expected [low, high] with 0 < low <= high");
    return {v[0], v[1]};
  }

  // Optional keys with defaults.
  double number(const std::string& key, double fallback) const { return has(key) ? (*this)[key].number() : fallback; }
  double positive(const std::string& key, double fallback) const { return has(key) ? (*this)[key].positive() : fallback; }
  double non_negative(const std::string& key, double fallback) const {
    return has(key) ? (*this)[key].non_negative() : fallback;
  }
  double fraction(const std::string& key, double fallback) const {
    return has(key) ? (*this)[key].number_in(0.0, 1.0) : fallback;
  }
  std::string text(const std::string& key, const std::string& fallback) const {
    return has(key) ? (*this)[key].text() : fallback;
  }
  bool boolean(const std::string& key, bool fallback) const { return has(key) ? (*this)[key].boolean() : fallback; }

 private:
  static std::string fmt(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
  }
  std::string join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  YAML::Node node_;
  std::string path_;
  const std::string* file_;
};

// ---- sensors ---------------------------------------------------------------------------------
void parse_lidar(const Field& f, LidarConfig& c) {
  f.allow({"model", "rings", "columns", "rate_hz", "min_elevation_deg", "max_elevation_deg", "min_range", "max_range",
           "range_noise", "dropout", "firing_interval", "intensity_noise", "intensity_falloff"});
  auto& in = c.info;
  in.model = f.text("model", in.model);
  if (f.has("rings")) in.rings = static_cast<int>(f["rings"].integer(1, 256));
  if (f.has("columns")) in.columns = static_cast<int>(f["columns"].integer(1, 100000));
  in.rate_hz = f.positive("rate_hz", in.rate_hz);
  in.min_elevation_deg = f.has("min_elevation_deg") ? f["min_elevation_deg"].number_in(-90, 90) : in.min_elevation_deg;
  in.max_elevation_deg = f.has("max_elevation_deg") ? f["max_elevation_deg"].number_in(-90, 90) : in.max_elevation_deg;
  if (in.max_elevation_deg < in.min_elevation_deg) f["max_elevation_deg"].fail("must not be below min_elevation_deg");
  in.min_range = f.non_negative("min_range", in.min_range);
  in.max_range = f.positive("max_range", in.max_range);
  if (in.max_range <= in.min_range) f["max_range"].fail("must exceed min_range");
  in.range_noise = f.non_negative("range_noise", in.range_noise);
  in.dropout = f.fraction("dropout", in.dropout);
  c.firing_interval = f.non_negative("firing_interval", c.firing_interval);
  c.intensity_noise = f.non_negative("intensity_noise", c.intensity_noise);
  c.intensity_falloff = f.positive("intensity_falloff", c.intensity_falloff);
  if (c.firing_interval * in.rings * in.columns * in.rate_hz > 1.0)
    f.fail("rings * firing_interval exceeds the column period 1 / (rate_hz * columns)");
}

void parse_imu(const Field& f, io::ImuInfo& c) {
  f.allow({"model", "rate_hz", "gyro_noise_density", "accel_noise_density", "gyro_bias_random_walk",
           "accel_bias_random_walk", "gyro_bias_initial_sigma", "accel_bias_initial_sigma"});
  c.model = f.text("model", c.model);
  c.rate_hz = f.positive("rate_hz", c.rate_hz);
  c.gyro_noise_density = f.non_negative("gyro_noise_density", c.gyro_noise_density);
  c.accel_noise_density = f.non_negative("accel_noise_density", c.accel_noise_density);
  c.gyro_bias_random_walk = f.non_negative("gyro_bias_random_walk", c.gyro_bias_random_walk);
  c.accel_bias_random_walk = f.non_negative("accel_bias_random_walk", c.accel_bias_random_walk);
  c.gyro_bias_initial_sigma = f.non_negative("gyro_bias_initial_sigma", c.gyro_bias_initial_sigma);
  c.accel_bias_initial_sigma = f.non_negative("accel_bias_initial_sigma", c.accel_bias_initial_sigma);
}

void parse_uwb(const Field& f, UwbConfig& c) {
  f.allow({"model", "rate_hz", "noise", "pair_bias", "dropout", "max_range", "nlos_bias", "nlos_noise",
           "signal_reported", "rssi_at_1m_dbm", "los_rssi_gap_db", "nlos_rssi_gap_db", "rssi_gap_noise_db"});
  c.info.model = f.text("model", c.info.model);
  c.info.rate_hz = f.positive("rate_hz", c.info.rate_hz);
  c.info.noise = f.non_negative("noise", c.info.noise);
  c.info.max_range = f.positive("max_range", c.info.max_range);
  c.pair_bias = f.non_negative("pair_bias", c.pair_bias);
  c.dropout = f.fraction("dropout", c.dropout);
  if (f.has("nlos_bias")) {
    const auto b = f["nlos_bias"].numbers({2});
    if (b[0] < 0.0 || b[1] < b[0]) f["nlos_bias"].fail("expected [min, max] with 0 <= min <= max");
    c.nlos_bias_min = b[0];
    c.nlos_bias_max = b[1];
  }
  c.nlos_noise = f.non_negative("nlos_noise", c.nlos_noise);
  c.signal_reported = f.boolean("signal_reported", c.signal_reported);
  c.rssi_at_1m_dbm = f.number("rssi_at_1m_dbm", c.rssi_at_1m_dbm);
  c.los_rssi_gap_db = f.non_negative("los_rssi_gap_db", c.los_rssi_gap_db);
  c.nlos_rssi_gap_db = f.non_negative("nlos_rssi_gap_db", c.nlos_rssi_gap_db);
  c.rssi_gap_noise_db = f.non_negative("rssi_gap_noise_db", c.rssi_gap_noise_db);
}

// `realism: hard` or `none`, or a map of its keys (`preset` first, the others override it).
Realism parse_realism(const Field& f) {
  auto preset = [](const Field& p) {
    const std::string name = p.text();
    if (name == "hard") return hard_realism();
    if (name == "none") return Realism{};
    p.fail("unknown preset '" + name + "' (hard, none)");
  };
  if (!f.is_map()) return preset(f);
  f.allow({"preset", "lidar_time_offset", "extrinsic_error", "imu_scale_error", "imu_misalignment_deg",
           "pedestrians_per_ha", "vehicles_per_ha", "mover_margin", "mover_clearance", "foliage_mean_free_path",
           "ground_tilt_deg", "ground_heave_m", "uwb_nlos_hold_s", "uwb_nlos_hidden_fraction"});
  Realism r = f.has("preset") ? preset(f["preset"]) : Realism{};
  if (f.has("lidar_time_offset")) r.lidar_time_offset = f["lidar_time_offset"].number_in(-0.1, 0.1);
  if (f.has("extrinsic_error")) {
    const auto e = f["extrinsic_error"].numbers({2});
    if (e[0] < 0.0 || e[0] > 1.0 || e[1] < 0.0 || e[1] > 30.0)
      f["extrinsic_error"].fail("expected [metres, degrees] within [0, 1] and [0, 30]");
    r.extrinsic_error_m = e[0];
    r.extrinsic_error_deg = e[1];
  }
  if (f.has("imu_scale_error")) r.imu_scale_error = f["imu_scale_error"].number_in(0.0, 0.1);
  if (f.has("imu_misalignment_deg")) r.imu_misalignment_deg = f["imu_misalignment_deg"].number_in(0.0, 5.0);
  if (f.has("pedestrians_per_ha")) r.movers.pedestrians_per_ha = f["pedestrians_per_ha"].number_in(0.0, 200.0);
  if (f.has("vehicles_per_ha")) r.movers.vehicles_per_ha = f["vehicles_per_ha"].number_in(0.0, 50.0);
  r.movers.margin = f.non_negative("mover_margin", r.movers.margin);
  r.movers.clearance = f.non_negative("mover_clearance", r.movers.clearance);
  r.foliage_mean_free_path = f.non_negative("foliage_mean_free_path", r.foliage_mean_free_path);
  if (f.has("ground_tilt_deg")) r.ground_tilt_deg = f["ground_tilt_deg"].number_in(0.0, 10.0);
  if (f.has("ground_heave_m")) r.ground_heave_m = f["ground_heave_m"].number_in(0.0, 0.2);
  r.uwb_nlos_hold_s = f.non_negative("uwb_nlos_hold_s", r.uwb_nlos_hold_s);
  r.uwb_nlos_hidden_fraction = f.fraction("uwb_nlos_hidden_fraction", r.uwb_nlos_hidden_fraction);
  return r;
}

Eigen::Vector3d vector3(const Field& f) {
  const auto v = f.numbers({3});
  return {v[0], v[1], v[2]};
}

Eigen::Quaterniond rpy(double roll_deg, double pitch_deg, double yaw_deg) {
  return Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(pitch_deg * kDeg, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitX());
}

Eigen::Isometry3d parse_extrinsic(const Field& f) {
  f.allow({"translation", "rpy_deg"});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (f.has("translation")) T.translation() = vector3(f["translation"]);
  if (f.has("rpy_deg")) {
    const Eigen::Vector3d a = vector3(f["rpy_deg"]);
    T.linear() = rpy(a.x(), a.y(), a.z()).toRotationMatrix();
  }
  return T;
}

// ---- world -----------------------------------------------------------------------------------
void parse_ground(const Field& f, TerrainSpec& t) {
  f.allow({"extent", "height", "slope", "reflectance", "cell", "bumps", "waves"});
  const auto e = f["extent"].numbers({4});
  if (!(e[2] > e[0] && e[3] > e[1])) f["extent"].fail("expected [xmin, ymin, xmax, ymax] with min < max");
  t.min = {e[0], e[1]};
  t.max = {e[2], e[3]};
  t.base_height = f.number("height", 0.0);
  if (f.has("slope")) {
    const auto s = f["slope"].numbers({2});
    t.slope = {s[0], s[1]};
  }
  t.reflectance = f.fraction("reflectance", t.reflectance);
  t.cell = f.positive("cell", t.cell);
  if ((t.max - t.min).prod() / (t.cell * t.cell) > 16e6) f["cell"].fail("ground grid would exceed 16 million cells");
  if (f.has("bumps")) {
    const Field list = f["bumps"];
    if (!list.is_sequence()) list.fail("expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Field b = list.at(i);
      b.allow({"center", "height", "radius"});
      const auto c = b["center"].numbers({2});
      t.bumps.push_back({{c[0], c[1]}, b["height"].number(), b["radius"].positive()});
    }
  }
  if (f.has("waves")) {
    const Field list = f["waves"];
    if (!list.is_sequence()) list.fail("expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Field w = list.at(i);
      w.allow({"amplitude", "wavelength", "direction_deg", "phase_deg"});
      t.waves.push_back({w["amplitude"].number(), w["wavelength"].positive(), w.number("direction_deg", 0.0) * kDeg,
                         w.number("phase_deg", 0.0) * kDeg});
    }
  }
}

struct WorldBuilder {
  const Terrain& terrain;
  std::vector<Primitive>& out;
  double foliage_mean_free_path = 0.0;  ///< given to every tree crown (Realism)
  int counter = 0;

  std::string name_of(const Field& f, const std::string& kind) {
    ++counter;
    return f.text("name", kind + "_" + std::to_string(counter));
  }

  // Base of an object standing on the ground: sunk below the lowest terrain point of its footprint
  // so that no gap opens on a slope.
  double footing(const Eigen::Vector2d& c, double radius) const {
    double lowest = terrain.height(c.x(), c.y());
    for (double a = 0.0; a < 2.0 * M_PI; a += M_PI / 4.0)
      lowest = std::min(lowest, terrain.height(c.x() + radius * std::cos(a), c.y() + radius * std::sin(a)));
    return lowest - 0.3;
  }

  void add_box(const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& size, double yaw,
               double reflectance) {
    Primitive p;
    p.shape = Shape::Box;
    p.pose = Eigen::Isometry3d::Identity();
    p.pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.pose.translation() = center;
    p.size = size / 2.0;
    p.reflectance = reflectance;
    p.name = name;
    out.push_back(p);
  }
  // A box standing on the ground with its top `height` above the terrain at its centre.
  void add_standing_box(const std::string& name, const Eigen::Vector2d& c, const Eigen::Vector2d& footprint,
                        double height, double yaw, double reflectance) {
    const double base = footing(c, 0.5 * footprint.norm());
    const double top = terrain.height(c.x(), c.y()) + height;
    add_box(name, {c.x(), c.y(), 0.5 * (base + top)}, {footprint.x(), footprint.y(), top - base}, yaw, reflectance);
  }
  void add_pole(const std::string& name, const Eigen::Vector2d& c, double radius, double height, double reflectance) {
    const double base = footing(c, radius);
    const double top = terrain.height(c.x(), c.y()) + height;
    Primitive p;
    p.shape = Shape::Cylinder;
    p.pose = Eigen::Isometry3d::Identity();
    p.pose.translation() = Eigen::Vector3d(c.x(), c.y(), 0.5 * (base + top));
    p.size = Eigen::Vector3d(radius, 0.5 * (top - base), 1.0);
    p.reflectance = reflectance;
    p.name = name;
    out.push_back(p);
  }
  void add_sphere(const std::string& name, const Eigen::Vector3d& c, double radius, double reflectance) {
    Primitive p;
    p.shape = Shape::Sphere;
    p.pose = Eigen::Isometry3d::Identity();
    p.pose.translation() = c;
    p.size = Eigen::Vector3d(radius, 1.0, 1.0);
    p.reflectance = reflectance;
    p.name = name;
    out.push_back(p);
  }
  void add_tree(const std::string& name, const Eigen::Vector2d& c, double trunk_radius, double height,
                double crown_radius, double reflectance, double crown_reflectance) {
    const double trunk_height = std::max(height - crown_radius, 0.5 * height);
    add_pole(name + ".trunk", c, trunk_radius, trunk_height, reflectance);
    add_sphere(name + ".crown", {c.x(), c.y(), terrain.height(c.x(), c.y()) + height - crown_radius}, crown_radius,
               crown_reflectance);
    out.back().mean_free_path = foliage_mean_free_path;
  }
  // Horizontal distance from an object's centre within which it occupies space.
  static double footprint_radius(const Primitive& p) { return World::bounds(p).sizes().head<2>().norm() / 2.0; }

  void object(const Field& f) {
    const std::string type = f["type"].text();
    const double refl = f.fraction("reflectance", 0.5);
    auto xy = [&](const char* key) {
      const auto v = f[key].numbers({2});
      return Eigen::Vector2d(v[0], v[1]);
    };
    if (type == "box" || type == "building") {
      // Stands on the ground, or with `elevation` floats with its bottom that high above it.
      f.allow({"type", "name", "position", "size", "yaw_deg", "elevation", "reflectance"});
      const auto s = f["size"].numbers({3});
      for (int i = 0; i < 3; ++i)
        if (!(s[i] > 0.0)) f["size"].fail("sizes must be positive");
      const Eigen::Vector2d c = xy("position");
      const double yaw = f.number("yaw_deg", 0.0) * kDeg;
      if (f.has("elevation")) {
        const double bottom = terrain.height(c.x(), c.y()) + f["elevation"].non_negative();
        add_box(name_of(f, type), {c.x(), c.y(), bottom + 0.5 * s[2]}, {s[0], s[1], s[2]}, yaw, refl);
      } else {
        add_standing_box(name_of(f, type), c, {s[0], s[1]}, s[2], yaw, refl);
      }
    } else if (type == "wall") {
      f.allow({"type", "name", "from", "to", "height", "thickness", "reflectance"});
      const Eigen::Vector2d a = xy("from"), b = xy("to");
      if ((b - a).norm() < 1e-3) f["to"].fail("wall has zero length");
      add_standing_box(name_of(f, type), 0.5 * (a + b), {(b - a).norm(), f.positive("thickness", 0.3)},
                       f["height"].positive(), std::atan2(b.y() - a.y(), b.x() - a.x()), refl);
    } else if (type == "cylinder" || type == "pole") {
      f.allow({"type", "name", "position", "radius", "height", "reflectance"});
      add_pole(name_of(f, type), xy("position"), f["radius"].positive(), f["height"].positive(), refl);
    } else if (type == "sphere") {
      f.allow({"type", "name", "position", "radius", "reflectance"});
      const auto v = f["position"].numbers({3});
      add_sphere(name_of(f, type), {v[0], v[1], terrain.height(v[0], v[1]) + v[2]}, f["radius"].positive(), refl);
    } else if (type == "tree") {
      f.allow({"type", "name", "position", "trunk_radius", "height", "crown_radius", "reflectance", "crown_reflectance"});
      add_tree(name_of(f, type), xy("position"), f.positive("trunk_radius", 0.2), f["height"].positive(),
               f.positive("crown_radius", 2.0), f.fraction("reflectance", 0.4), f.fraction("crown_reflectance", 0.25));
    } else if (type == "ring" || type == "torus") {
      // position z is the ring centre's height above the ground; tilt 0 = a vertical ring (fly
      // through it horizontally), 90 = lying flat.
      f.allow({"type", "name", "position", "major_radius", "minor_radius", "yaw_deg", "tilt_deg", "reflectance"});
      const auto v = f["position"].numbers({3});
      const double R = f["major_radius"].positive(), r = f["minor_radius"].positive();
      if (r >= R) f["minor_radius"].fail("must be smaller than major_radius");
      Primitive p;
      p.shape = Shape::Torus;
      p.pose = Eigen::Isometry3d::Identity();
      // Local z (the ring's axis) points along the yaw direction, tilted up by tilt_deg.
      p.pose.linear() = (Eigen::AngleAxisd(f.number("yaw_deg", 0.0) * kDeg, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd((90.0 - f.number("tilt_deg", 0.0)) * kDeg, Eigen::Vector3d::UnitY()))
                            .toRotationMatrix();
      p.pose.translation() = Eigen::Vector3d(v[0], v[1], terrain.height(v[0], v[1]) + v[2]);
      p.size = Eigen::Vector3d(R, r, 1.0);
      p.reflectance = refl;
      p.name = name_of(f, type);
      out.push_back(p);
    } else if (type == "archway") {
      // Two pillars and a lintel across a path; `yaw_deg` is the direction of travel through it.
      f.allow({"type", "name", "position", "yaw_deg", "width", "height", "pillar", "depth", "reflectance"});
      const std::string name = name_of(f, type);
      const Eigen::Vector2d c = xy("position");
      const double yaw = f.number("yaw_deg", 0.0) * kDeg, width = f["width"].positive(), height = f["height"].positive();
      const double pillar = f.positive("pillar", 1.0), depth = f.positive("depth", 1.5);
      const Eigen::Vector2d side(-std::sin(yaw), std::cos(yaw));
      for (double s : {-1.0, 1.0})
        add_standing_box(name + (s < 0 ? ".right" : ".left"), c + s * (0.5 * width + 0.5 * pillar) * side,
                         {depth, pillar}, height + pillar, yaw, refl);
      const double z = terrain.height(c.x(), c.y()) + height + 0.5 * pillar;
      add_box(name + ".lintel", {c.x(), c.y(), z}, {depth, width + 2.0 * pillar, pillar}, yaw, refl);
    } else if (type == "tunnel") {
      tunnel(f, refl);
    } else {
      f["type"].fail("unknown object type '" + type +
                     "' (box, building, wall, cylinder, pole, sphere, tree, ring, torus, archway, tunnel)");
    }
  }

  // A straight tunnel of identical segments: side walls and a roof, with a rib (two pilasters and
  // a roof beam) and a ceiling lamp at the start of every segment. Open at both ends.
  void tunnel(const Field& f, double refl) {
    f.allow({"type", "name", "start", "yaw_deg", "segments", "segment_length", "width", "height", "wall_thickness",
             "rib_width", "rib_depth", "reflectance"});
    const std::string name = name_of(f, "tunnel");
    const auto s = f["start"].numbers({2});
    const Eigen::Vector2d start(s[0], s[1]);
    const double yaw = f.number("yaw_deg", 0.0) * kDeg;
    const int segments = static_cast<int>(f["segments"].integer(1, 1000));
    const double seg = f["segment_length"].positive(), width = f["width"].positive(), height = f["height"].positive();
    const double wall = f.positive("wall_thickness", 0.5), rib_w = f.positive("rib_width", 0.4);
    const double rib_d = f.positive("rib_depth", 0.3);
    if (2.0 * rib_d >= width) f["rib_depth"].fail("ribs would close the tunnel");
    const Eigen::Vector2d along(std::cos(yaw), std::sin(yaw)), side(-std::sin(yaw), std::cos(yaw));
    const double length = segments * seg;
    const Eigen::Vector2d mid = start + 0.5 * length * along;
    const double floor = terrain.height(mid.x(), mid.y());
    for (double sgn : {-1.0, 1.0}) {
      const Eigen::Vector2d c = mid + sgn * (0.5 * width + 0.5 * wall) * side;
      add_box(name + (sgn < 0 ? ".wall_right" : ".wall_left"), {c.x(), c.y(), floor + 0.5 * height - 0.5},
              {length, wall, height + 1.0}, yaw, refl);
    }
    add_box(name + ".roof", {mid.x(), mid.y(), floor + height + 0.5 * wall}, {length, width + 2.0 * wall, wall}, yaw,
            refl);
    for (int k = 0; k < segments; ++k) {
      const Eigen::Vector2d c = start + (k * seg + 0.5 * rib_w) * along;
      const std::string seg_name = name + ".segment_" + std::to_string(k);
      for (double sgn : {-1.0, 1.0}) {
        const Eigen::Vector2d p = c + sgn * (0.5 * width - 0.5 * rib_d) * side;
        add_box(seg_name + (sgn < 0 ? ".rib_right" : ".rib_left"), {p.x(), p.y(), floor + 0.5 * height - 0.5},
                {rib_w, rib_d, height + 1.0}, yaw, refl);
      }
      add_box(seg_name + ".beam", {c.x(), c.y(), floor + height - 0.5 * rib_d}, {rib_w, width, rib_d}, yaw, refl);
      const Eigen::Vector2d lamp = start + (k + 0.5) * seg * along;
      add_box(seg_name + ".lamp", {lamp.x(), lamp.y(), floor + height - 0.1}, {1.2, 0.3, 0.2}, yaw, 0.9);
    }
  }

  // Objects placed at random (world seed) in a region, away from robot paths and other objects.
  void scatter(const Field& f, Rng& rng, const std::vector<std::vector<Eigen::Vector3d>>& paths) {
    const std::string type = f["type"].text();
    if (type == "tree")
      f.allow({"type", "count", "region", "clearance", "trunk_radius", "height", "crown_radius", "reflectance",
               "crown_reflectance"});
    else if (type == "pole")
      f.allow({"type", "count", "region", "clearance", "radius", "height", "reflectance"});
    else if (type == "box")
      f.allow({"type", "count", "region", "clearance", "size_x", "size_y", "height", "reflectance"});
    else
      f["type"].fail("scatter supports tree, pole and box, not '" + type + "'");
    const int count = static_cast<int>(f["count"].integer(0, 100000));
    const auto r = f["region"].numbers({4});
    if (!(r[2] > r[0] && r[3] > r[1])) f["region"].fail("expected [xmin, ymin, xmax, ymax] with min < max");
    const double clearance = f.non_negative("clearance", 2.0);
    const double refl = f.fraction("reflectance", type == "tree" ? 0.4 : 0.5);
    int placed = 0;
    for (int attempt = 0; placed < count && attempt < 200 * count; ++attempt) {
      const Eigen::Vector2d c(rng.uniform(r[0], r[2]), rng.uniform(r[1], r[3]));
      auto draw = [&](const char* key, std::pair<double, double> fallback) {
        const auto s = f.has(key) ? f[key].span() : fallback;
        return rng.uniform(s.first, s.second);
      };
      const std::size_t before = out.size();
      const std::string name = type + "_scattered_" + std::to_string(placed);
      if (type == "tree") {
        const double trunk = draw("trunk_radius", {0.15, 0.3}), height = draw("height", {5.0, 9.0});
        const double crown = draw("crown_radius", {1.5, 3.0});
        add_tree(name, c, trunk, height, crown, refl, f.fraction("crown_reflectance", 0.25));
      } else if (type == "pole") {
        add_pole(name, c, draw("radius", {0.05, 0.12}), draw("height", {3.0, 6.0}), refl);
      } else {
        add_standing_box(name, c, {draw("size_x", {1.0, 3.0}), draw("size_y", {1.0, 3.0})}, draw("height", {1.0, 3.0}),
                         rng.uniform(0.0, M_PI), refl);
      }
      // Reject if it lands outside the ground, near a path, or overlapping anything placed before.
      bool ok = true;
      double radius = 0.0;
      for (std::size_t i = before; i < out.size(); ++i) radius = std::max(radius, footprint_radius(out[i]));
      if (!terrain.contains(c.x() - radius, c.y() - radius) || !terrain.contains(c.x() + radius, c.y() + radius))
        ok = false;
      for (const auto& path : paths) {
        for (const auto& p : path)
          if ((p.head<2>() - c).norm() < radius + clearance) {
            ok = false;
            break;
          }
        if (!ok) break;
      }
      const Eigen::AlignedBox2d mine(c - Eigen::Vector2d::Constant(radius), c + Eigen::Vector2d::Constant(radius));
      for (std::size_t i = 0; ok && i < before; ++i) {
        const auto box = World::bounds(out[i]);
        if (Eigen::AlignedBox2d(box.min().head<2>(), box.max().head<2>()).intersects(mine)) ok = false;
      }
      if (ok) {
        ++placed;
      } else {
        out.resize(before);
      }
    }
    if (placed < count)
      f["count"].fail("could place only " + std::to_string(placed) + " of " + std::to_string(count) +
                      " objects in the region (too crowded: lower count or clearance)");
  }
};

RobotSpec parse_robot(const Field& f, std::size_t index, const LidarConfig& lidar, const io::ImuInfo& imu,
                      const Eigen::Isometry3d& body_T_lidar, const Eigen::Vector3d& antenna, double gravity,
                      const Terrain& terrain) {
  f.allow({"id", "name", "kind", "speed", "start_time", "rest_before", "ramp", "rest_after", "ride_height", "waypoints",
           "laps", "lidar", "imu", "body_T_lidar", "uwb_antenna"});
  RobotSpec r;
  r.id = f.has("id") ? static_cast<std::uint32_t>(f["id"].integer(0, 65535)) : static_cast<std::uint32_t>(index);
  r.name = f.text("name", "robot_" + std::to_string(r.id));
  const std::string kind = f.text("kind", "ground");
  if (kind == "ground") {
    r.trajectory.kind = VehicleKind::Ground;
  } else if (kind == "aerial") {
    r.trajectory.kind = VehicleKind::Aerial;
  } else {
    f["kind"].fail("expected 'ground' or 'aerial', got '" + kind + "'");
  }
  auto& t = r.trajectory;
  t.speed = f.positive("speed", t.speed);
  t.start_time = f.non_negative("start_time", 0.0);
  t.rest_before = f.non_negative("rest_before", t.rest_before);
  t.ramp = f.positive("ramp", t.ramp);
  t.rest_after = f.non_negative("rest_after", t.rest_after);
  t.ride_height = f.positive("ride_height", t.ride_height);
  t.gravity = gravity;
  const Field wps = f["waypoints"];
  if (!wps.is_sequence() || wps.size() < 2) wps.fail("expected a list of at least two waypoints");
  const bool aerial = t.kind == VehicleKind::Aerial;
  for (std::size_t i = 0; i < wps.size(); ++i) {
    const Field w = wps.at(i);
    const auto v = aerial ? w.numbers({3}) : w.numbers({2});
    if (!terrain.contains(v[0], v[1])) w.fail("waypoint lies outside the ground extent");
    // Aerial waypoints give the height above the ground below them.
    t.waypoints.emplace_back(v[0], v[1], aerial ? terrain.height(v[0], v[1]) + v[2] : 0.0);
    if (aerial && v[2] <= 0.0) w.fail("aerial waypoint height above ground must be positive");
    if (i > 0 && (t.waypoints[i] - t.waypoints[i - 1]).norm() < 1e-3) w.fail("waypoint repeats the previous one");
  }
  // A patrol: the route driven `laps` times, each lap after the first from the last waypoint on
  // to the second (the first is only where the robot starts).
  const auto laps = f.has("laps") ? f["laps"].integer(1, 1000) : 1;
  const std::vector<Eigen::Vector3d> route(t.waypoints.begin() + 1, t.waypoints.end());
  if (laps > 1 && (route.front() - t.waypoints.back()).norm() < 1e-3)
    f["laps"].fail("the last waypoint repeats the second: a lap would not move on");
  for (long lap = 1; lap < laps; ++lap) t.waypoints.insert(t.waypoints.end(), route.begin(), route.end());
  r.lidar = lidar;
  if (f.has("lidar")) parse_lidar(f["lidar"], r.lidar);
  r.imu = imu;
  if (f.has("imu")) parse_imu(f["imu"], r.imu);
  r.body_T_lidar = f.has("body_T_lidar") ? parse_extrinsic(f["body_T_lidar"]) : body_T_lidar;
  r.antenna = f.has("uwb_antenna") ? vector3(f["uwb_antenna"]) : antenna;
  return r;
}

// A path that crosses a solid (or for a drone, the ground) is a scenario error.
void check_path(const Field& f, const RobotSpec& robot, const Trajectory& trajectory, const World& world) {
  const double dt = 0.1;
  Eigen::Vector3d previous = trajectory.state(trajectory.start_time()).position;
  for (double t = trajectory.start_time() + dt; t <= trajectory.end_time() + dt; t += dt) {
    const Eigen::Vector3d p = trajectory.state(t).position;
    const auto blocker = world.first_blocker(previous, p);
    if (blocker && (*blocker >= 0 || robot.trajectory.kind == VehicleKind::Aerial)) {
      std::ostringstream s;
      s.precision(1);
      s << std::fixed << "robot '" << robot.name << "' runs into "
        << (*blocker >= 0 ? "'" + world.primitives()[*blocker].name + "'" : std::string("the ground")) << " at t="
        << t << " s near (" << p.x() << ", " << p.y() << ", " << p.z() << "): move its waypoints";
      f.fail(s.str());
    }
    previous = p;
  }
}

// ---- realism ---------------------------------------------------------------------------------
constexpr std::uint64_t kRealismStream = 0x5245414C49534D31ull;  // "REALISM1"
// One generator per robot and kind of draw, so turning one imperfection on does not move another.
enum RealismDraw : std::uint64_t { kExtrinsicDraw = 1, kImuDraw = 2, kVibrationDraw = 3, kMoverDraw = 4 };

Eigen::Vector3d random_unit(Rng& rng) {
  Eigen::Vector3d v;
  do v = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
  while (v.norm() < 1e-9);
  return v.normalized();
}

// The robot's own imperfections: a stated extrinsic that is off, IMU axis errors, vibration.
void apply_robot_realism(const Realism& r, std::uint64_t world_seed, RobotSpec& robot) {
  robot.stated_body_T_lidar = robot.body_T_lidar;
  if (r.extrinsic_error_m > 0.0 || r.extrinsic_error_deg > 0.0) {
    Rng rng(world_seed, kRealismStream, robot.id, kExtrinsicDraw);
    Eigen::Isometry3d error = Eigen::Isometry3d::Identity();
    error.linear() = Eigen::AngleAxisd(r.extrinsic_error_deg * kDeg, random_unit(rng)).toRotationMatrix();
    error.translation() = r.extrinsic_error_m * random_unit(rng);
    robot.stated_body_T_lidar = robot.body_T_lidar * error;
  }
  if (r.imu_scale_error > 0.0 || r.imu_misalignment_deg > 0.0) {
    Rng rng(world_seed, kRealismStream, robot.id, kImuDraw);
    auto triad = [&] {
      Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) M(i, j) += rng.normal(i == j ? r.imu_scale_error : r.imu_misalignment_deg * kDeg);
      return M;
    };
    ImuAxisErrors errors;
    errors.gyro = triad();
    errors.accel = triad();
    robot.imu_axis_errors = errors;
  }
  if (robot.trajectory.kind == VehicleKind::Ground && (r.ground_tilt_deg > 0.0 || r.ground_heave_m > 0.0)) {
    Rng rng(world_seed, kRealismStream, robot.id, kVibrationDraw);
    GroundVibration& v = robot.trajectory.vibration;
    v.tilt = r.ground_tilt_deg * kDeg;
    v.heave = r.ground_heave_m;
    for (int axis = 0; axis < 3; ++axis)
      for (int k = 0; k < 3; ++k) {
        v.omega(axis, k) = 2.0 * M_PI * rng.uniform(2.0, 10.0);
        v.phase(axis, k) = rng.uniform(0.0, 2.0 * M_PI);
      }
  }
}

double distance_to_segment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double s = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + s * ab)).norm();
}

// Distance between the segment a-b and the box (0 if they meet): attained at an end of the
// segment or at a corner of the box.
double segment_box_distance(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::AlignedBox2d& box) {
  double t0 = 0.0, t1 = 1.0;  // Liang-Barsky: the part of the segment inside the box
  const Eigen::Vector2d d = b - a;
  bool meets = true;
  for (int axis = 0; axis < 2 && meets; ++axis) {
    if (std::fabs(d[axis]) < 1e-15) {
      meets = a[axis] >= box.min()[axis] && a[axis] <= box.max()[axis];
      continue;
    }
    double ta = (box.min()[axis] - a[axis]) / d[axis], tb = (box.max()[axis] - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    meets = t0 <= t1;
  }
  if (meets) return 0.0;
  double best = std::min(box.exteriorDistance(a), box.exteriorDistance(b));
  for (int corner = 0; corner < 4; ++corner)
    best = std::min(best, distance_to_segment(box.corner(static_cast<Eigen::AlignedBox2d::CornerType>(corner)), a, b));
  return best;
}

// People and vehicles at the densities asked for, in the box around the robots' paths, each on a
// straight path that keeps clear of the robots' paths (they give way to robots, which are not
// modelled as obstacles) and of every solid of the world. A crowded world fits fewer than asked
// for (`wanted` tells how many were).
std::vector<MoverSpec> place_movers(const Realism& realism, const Terrain& terrain, const World& world,
                                    const std::vector<Trajectory>& trajectories, std::uint64_t world_seed,
                                    std::size_t& wanted) {
  const MoverDensity& density = realism.movers;
  wanted = 0;
  std::vector<MoverSpec> movers;
  if (density.pedestrians_per_ha <= 0.0 && density.vehicles_per_ha <= 0.0) return movers;
  struct Kind {
    const char* name;
    double per_ha;
    Eigen::Vector3d size;
    double speed_lo, speed_hi, length_lo, length_hi;
  };
  const Kind kinds[] = {{"pedestrian", density.pedestrians_per_ha, {0.5, 0.5, 1.75}, 0.8, 1.6, 10.0, 40.0},
                        {"vehicle", density.vehicles_per_ha, {4.5, 1.8, 1.5}, 2.0, 6.0, 20.0, 80.0}};
  constexpr double kMeetHeight = 3.0;  // m above the ground: a robot lower than this can meet a mover
  std::vector<Eigen::Vector2d> low_path;
  Eigen::AlignedBox2d region;
  for (const auto& t : trajectories)
    for (double s = t.start_time(); s <= t.end_time(); s += 0.25) {
      const Eigen::Vector3d p = t.state(s).position;
      region.extend(p.head<2>());
      if (p.z() - terrain.height(p.x(), p.y()) < kMeetHeight) low_path.push_back(p.head<2>());
    }
  const Eigen::AlignedBox2d ground(terrain.spec().min + Eigen::Vector2d::Constant(1.0),
                                   terrain.spec().max - Eigen::Vector2d::Constant(1.0));
  region = Eigen::AlignedBox2d(region.min() - Eigen::Vector2d::Constant(density.margin),
                               region.max() + Eigen::Vector2d::Constant(density.margin))
               .intersection(ground);
  if (region.isEmpty()) return movers;
  const double area_ha = region.sizes().prod() / 1e4;
  std::vector<Eigen::AlignedBox3d> solids;
  for (const auto& p : world.primitives()) solids.push_back(World::bounds(p));
  Rng rng(world_seed, kRealismStream, 0, kMoverDraw);
  for (const Kind& kind : kinds) {
    const auto count = static_cast<std::size_t>(std::lround(kind.per_ha * area_ha));
    wanted += count;
    const double radius = 0.5 * kind.size.head<2>().norm();
    std::size_t placed = 0;
    for (std::size_t attempt = 0; placed < count && attempt < 200 * count; ++attempt) {
      const Eigen::Vector2d a(rng.uniform(region.min().x(), region.max().x()),
                              rng.uniform(region.min().y(), region.max().y()));
      const double heading = rng.uniform(0.0, 2.0 * M_PI), length = rng.uniform(kind.length_lo, kind.length_hi);
      const Eigen::Vector2d b = a + length * Eigen::Vector2d(std::cos(heading), std::sin(heading));
      const double speed = rng.uniform(kind.speed_lo, kind.speed_hi), phase = rng.uniform(0.0, 2.0 * length);
      const double reflectance = rng.uniform(0.2, 0.6);
      if (!region.contains(b)) continue;
      bool clear = std::none_of(low_path.begin(), low_path.end(), [&](const Eigen::Vector2d& p) {
        return distance_to_segment(p, a, b) < radius + density.clearance;
      });
      // Solids whose height range meets the mover's and whose footprint comes within its reach.
      double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
      const int steps = static_cast<int>(std::ceil(length / 0.5));
      for (int k = 0; clear && k <= steps; ++k) {
        const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(k) / steps);
        const double h = terrain.height(p.x(), p.y());
        z_lo = std::min(z_lo, h), z_hi = std::max(z_hi, h + kind.size.z());
      }
      for (std::size_t i = 0; clear && i < solids.size(); ++i) {
        const auto& box = solids[i];
        if (box.max().z() < z_lo || box.min().z() > z_hi) continue;
        clear = segment_box_distance(a, b, Eigen::AlignedBox2d(box.min().head<2>(), box.max().head<2>())) >= radius;
      }
      if (!clear) continue;
      MoverSpec m;
      m.name = std::string(kind.name) + "_" + std::to_string(placed++);
      m.from = a;
      m.to = b;
      m.speed = speed;
      m.phase = phase;
      m.size = kind.size;
      m.reflectance = reflectance;
      movers.push_back(m);
    }
  }
  return movers;
}

}  // namespace

Scenario parse_scenario(const std::string& yaml, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ScenarioError(name + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  const Field top(root, "", &name);
  top.allow({"name", "seed", "world_seed", "gravity", "duration", "realism", "sensors", "world", "robots"});
  Scenario sc;
  sc.name = top["name"].text();
  sc.seed = static_cast<std::uint64_t>(top.has("seed") ? top["seed"].integer(0, (1ll << 62)) : 1);
  sc.world_seed = static_cast<std::uint64_t>(top.has("world_seed") ? top["world_seed"].integer(0, (1ll << 62)) : 1);
  sc.gravity = top.has("gravity") ? top["gravity"].number_in(1.0, 20.0) : 9.80;
  sc.duration = top.non_negative("duration", 0.0);
  if (top.has("realism")) sc.realism = parse_realism(top["realism"]);

  LidarConfig lidar;
  io::ImuInfo imu;
  imu.gyro_bias_initial_sigma = 2e-3;
  imu.accel_bias_initial_sigma = 2e-2;
  Eigen::Isometry3d body_T_lidar = Eigen::Isometry3d::Identity();
  body_T_lidar.translation() = Eigen::Vector3d(0.0, 0.0, 0.3);
  Eigen::Vector3d antenna(0.0, 0.0, 0.4);
  if (top.has("sensors")) {
    const Field s = top["sensors"];
    s.allow({"lidar", "imu", "uwb", "body_T_lidar", "uwb_antenna"});
    if (s.has("lidar")) parse_lidar(s["lidar"], lidar);
    if (s.has("imu")) parse_imu(s["imu"], imu);
    if (s.has("uwb")) parse_uwb(s["uwb"], sc.uwb);
    if (s.has("body_T_lidar")) body_T_lidar = parse_extrinsic(s["body_T_lidar"]);
    if (s.has("uwb_antenna")) antenna = vector3(s["uwb_antenna"]);
  }
  sc.uwb.nlos_hold_s = sc.realism.uwb_nlos_hold_s;
  sc.uwb.nlos_hidden_fraction = sc.realism.uwb_nlos_hidden_fraction;

  const Field world = top["world"];
  world.allow({"ground", "objects", "scatter"});
  parse_ground(world["ground"], sc.terrain);
  const Terrain terrain(sc.terrain);

  const Field robots = top["robots"];
  if (!robots.is_sequence() || robots.size() == 0) robots.fail("expected a non-empty list of robots");
  std::vector<Trajectory> trajectories;
  for (std::size_t i = 0; i < robots.size(); ++i) {
    RobotSpec r = parse_robot(robots.at(i), i, lidar, imu, body_T_lidar, antenna, sc.gravity, terrain);
    apply_robot_realism(sc.realism, sc.world_seed, r);
    for (const auto& other : sc.robots)
      if (other.id == r.id) robots.at(i)["id"].fail("duplicate robot id " + std::to_string(r.id));
    try {
      trajectories.emplace_back(r.trajectory, &terrain);
      trajectories.back().state(trajectories.back().start_time());
    } catch (const std::exception& e) {
      robots.at(i)["waypoints"].fail(e.what());
    }
    sc.robots.push_back(std::move(r));
  }

  WorldBuilder builder{terrain, sc.primitives, sc.realism.foliage_mean_free_path};
  if (world.has("objects")) {
    const Field list = world["objects"];
    if (!list.is_sequence()) list.fail("expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) builder.object(list.at(i));
  }
  if (world.has("scatter")) {
    std::vector<std::vector<Eigen::Vector3d>> paths;
    for (const auto& t : trajectories) {
      paths.emplace_back();
      for (double s = t.start_time(); s <= t.end_time(); s += 0.25) paths.back().push_back(t.state(s).position);
    }
    Rng rng(sc.world_seed, 0x5343415454455231ull);  // "SCATTER1"
    const Field list = world["scatter"];
    if (!list.is_sequence()) list.fail("expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) builder.scatter(list.at(i), rng, paths);
  }

  const World check(terrain, sc.primitives);
  for (std::size_t i = 0; i < sc.robots.size(); ++i) check_path(robots.at(i), sc.robots[i], trajectories[i], check);
  sc.movers = place_movers(sc.realism, terrain, check, trajectories, sc.world_seed, sc.movers_wanted);
  return sc;
}

namespace {

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path.string() + ": cannot open scenario file");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// `base: FILE` (relative to this file): every top-level key this file lacks comes from FILE, so
// a scenario can drive other robots through another's world and sensors.
std::string with_base(const std::filesystem::path& path, const std::string& text, int depth = 0) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return text;  // parse_scenario names the syntax error with its line
  }
  if (!root.IsMap() || !root["base"]) return text;
  if (!root["base"].IsScalar()) throw ScenarioError(path.string() + ": key 'base': expected a file name");
  if (depth >= 8) throw ScenarioError(path.string() + ": key 'base': more than 8 bases deep (do they cycle?)");
  const std::filesystem::path base_path = path.parent_path() / root["base"].as<std::string>();
  YAML::Node base;
  try {
    base = YAML::Load(with_base(base_path, read_text(base_path), depth + 1));
  } catch (const YAML::Exception& e) {
    throw ScenarioError(base_path.string() + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!base.IsMap()) throw ScenarioError(base_path.string() + ": not a scenario");
  root.remove("base");
  for (const auto& entry : base)
    if (!root[entry.first.as<std::string>()]) root[entry.first.as<std::string>()] = entry.second;
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

}  // namespace

Scenario load_scenario(const std::filesystem::path& path, const std::optional<std::string>& realism) {
  std::string text = with_base(path, read_text(path));
  if (realism) {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception&) {
      root = YAML::Node();  // parse_scenario names the syntax error with its line
    }
    if (root.IsMap()) {
      root["realism"] = *realism;
      YAML::Emitter out;
      out << root;
      text = out.c_str();
    }
  }
  Scenario sc = parse_scenario(text, path.string());
  sc.file = path;
  return sc;
}

}  // namespace colrio::sim
