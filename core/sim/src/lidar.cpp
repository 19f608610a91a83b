#include "colrio/sim/lidar.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colrio::sim {

LidarSimulator::LidarSimulator(const LidarConfig& config, const Eigen::Isometry3d& body_T_lidar)
    : config_(config), body_T_lidar_(body_T_lidar) {
  const auto& in = config.info;
  if (in.rings < 1 || in.rings > 256 || in.columns < 1) throw std::invalid_argument("lidar: bad rings or columns");
  if (!(in.rate_hz > 0.0) || !(in.max_range > in.min_range) || in.min_range < 0.0)
    throw std::invalid_argument("lidar: bad rate or range limits");
  if (config.firing_interval * in.rings * in.columns * in.rate_hz > 1.0)
    throw std::invalid_argument("lidar: the lasers of one column do not fit in the column period");
  directions_.resize(static_cast<std::size_t>(in.rings) * in.columns);
  for (int c = 0; c < in.columns; ++c) {
    const double azimuth = -2.0 * M_PI * c / in.columns;
    for (int r = 0; r < in.rings; ++r) {
      const double elevation =
          (in.rings == 1 ? in.min_elevation_deg
                         : in.min_elevation_deg + (in.max_elevation_deg - in.min_elevation_deg) * r / (in.rings - 1)) *
          M_PI / 180.0;
      directions_[static_cast<std::size_t>(c) * in.rings + r] =
          Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                          std::sin(elevation));
    }
  }
}

namespace {
// Follows a ray through porous primitives: each one it enters returns it after an exponential
// depth (mean free path), or lets it out the far side to go on. Distances in the result are
// from `o`, as for any hit.
std::optional<Hit> through_foliage(const World& world, std::optional<Hit> hit, const Eigen::Vector3d& o,
                                   const Eigen::Vector3d& d, double t_max, Rng& rng) {
  constexpr double kStep = 1e-4;  // m past the far side, so the next cast does not start inside
  double base = 0.0;  // where the current cast started, along the ray
  while (hit && hit->primitive >= 0) {
    const double mean_free_path = world.primitives()[hit->primitive].mean_free_path;
    if (mean_free_path <= 0.0) break;
    const double entry = base + hit->t;
    const double depth = -mean_free_path * std::log(1.0 - rng.uniform());
    const double chord = world.exit_distance(hit->primitive, o + entry * d, d);
    if (depth < chord) {
      hit->t += depth;
      hit->normal = -d;  // leaves face every way: the return is as bright as head-on
      break;
    }
    base = entry + chord + kStep;
    if (base >= t_max) return std::nullopt;
    hit = world.cast(o + base * d, d, t_max - base);
  }
  if (hit) hit->t += base;
  return hit;
}
}  // namespace

void LidarSimulator::render(const World& world, const Trajectory& trajectory, double stamp, Rng& rng,
                            io::LidarFrame& frame, const Movers* movers) const {
  const auto& in = config_.info;
  const double column_period = period() / in.columns;
  frame.stamp = stamp;
  frame.duration = period();
  auto& cloud = frame.cloud;
  cloud.clear();
  cloud.reserve(directions_.size());
  const Eigen::Matrix3d R_bl = body_T_lidar_.linear();
  const Eigen::Vector3d t_bl = body_T_lidar_.translation();
  // Coherence: neighbouring columns of a ring mostly hit the same thing, tested first.
  std::vector<int> previous_hit(in.rings, Hit::kNothing);
  std::vector<Primitive> near_movers;
  // Movers whose path comes within range of the sensor anywhere along this sweep (it moves a few
  // tens of centimetres in it); only these are posed at each column's time.
  std::vector<std::size_t> candidates;
  if (movers) {
    const Eigen::Vector3d start = trajectory.state(stamp).position, end = trajectory.state(stamp + period()).position;
    movers->along_paths_near(0.5 * (start + end), in.max_range + 0.5 * (end - start).norm() + t_bl.norm(), candidates);
  }

  for (int c = 0; c < in.columns; ++c) {
    const double t_column = c * column_period;
    const MotionState s = trajectory.state(stamp + t_column);
    const Eigen::Matrix3d R_wb = s.orientation.toRotationMatrix();
    const Eigen::Vector3d& w = s.angular_velocity;
    // LiDAR origin and its velocity in the world; within one column (at most tens of
    // microseconds) the first-order motion model is exact to well below a micrometre.
    const Eigen::Vector3d origin = s.position + R_wb * t_bl;
    const Eigen::Vector3d origin_velocity = s.velocity + R_wb * w.cross(t_bl);
    if (!candidates.empty()) movers->near(origin, in.max_range, s.t, candidates, near_movers);
    for (int r = 0; r < in.rings; ++r) {
      const double dt = r * config_.firing_interval;
      const Eigen::Vector3d& d_lidar = direction(r, c);
      const Eigen::Vector3d d_body = R_bl * d_lidar;
      const Eigen::Vector3d d_world = (R_wb * (d_body + dt * w.cross(d_body))).normalized();
      const Eigen::Vector3d o_world = origin + dt * origin_velocity;
      std::optional<Hit> hit = world.cast(o_world, d_world, in.max_range, previous_hit[r]);
      previous_hit[r] = hit ? hit->primitive : Hit::kNothing;
      hit = through_foliage(world, hit, o_world, d_world, in.max_range, rng);
      if (!near_movers.empty()) {
        Hit nearest;
        nearest.t = hit ? hit->t : in.max_range;
        if (nearest_mover_hit(near_movers, o_world, d_world, nearest)) hit = nearest;
      }
      if (!hit) continue;
      if (hit->t < in.min_range || rng.uniform() < in.dropout) continue;
      const double range = hit->t + in.range_noise * rng.normal();
      if (range < in.min_range || range > in.max_range) continue;
      const double n_intensity = rng.normal();
      const double incidence = std::fabs(hit->normal.dot(d_world));
      const double falloff = 1.0 / (1.0 + std::pow(hit->t / config_.intensity_falloff, 2));
      const double intensity =
          std::clamp(255.0 * hit->reflectance * incidence * falloff + config_.intensity_noise * n_intensity, 0.0, 255.0);
      cloud.xyz.push_back((range * d_lidar).cast<float>());
      cloud.intensity.push_back(static_cast<float>(std::round(intensity)));
      cloud.time.push_back(static_cast<float>(t_column + dt));
      cloud.ring.push_back(static_cast<std::uint16_t>(r));
    }
  }
}

}  // namespace colrio::sim
