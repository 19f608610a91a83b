#include "colrio/backend/trajectory_book.hpp"

#include "colrio/codec/cloud_codec.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <stdexcept>
#include <string>

namespace colrio::backend {

namespace {

Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(a.linear()).slerp(w, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  T.translation() = (1.0 - w) * a.translation() + w * b.translation();
  return T;
}

}  // namespace

void Trajectory::append(std::uint32_t index, double stamp, const Eigen::Isometry3d& odom_T_body) {
  travelled.push_back(odom.empty() ? 0.0 : travelled.back() + (odom.back().inverse() * odom_T_body).translation().norm());
  position[index] = indices.size();
  add_sample(Sample(stamp, indices.size(), Eigen::Isometry3d::Identity()), /*replace=*/true);
  indices.push_back(index);
  stamps.push_back(stamp);
  odom.push_back(odom_T_body);
  coded_clouds.emplace_back();
}

Trajectory::Sample::Sample(double stamp, std::size_t position, const Eigen::Isometry3d& keyframe_T_body)
    : stamp(stamp), position(static_cast<std::uint32_t>(position)) {
  const Eigen::Quaternionf q(keyframe_T_body.linear().cast<float>());
  rotation = {q.x(), q.y(), q.z(), q.w()};
  const Eigen::Vector3f t = keyframe_T_body.translation().cast<float>();
  translation = {t.x(), t.y(), t.z()};
}

Eigen::Isometry3d Trajectory::Sample::keyframe_T_body() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(rotation[3], rotation[0], rotation[1], rotation[2]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(translation[0], translation[1], translation[2]);
  return T;
}

void Trajectory::add_sample(const Sample& sample, bool replace) {
  // Samples come nearly in time order (a range is a fraction of a second older than the newest
  // keyframe), so the search starts from the end.
  auto at = samples.end();
  while (at != samples.begin() && std::prev(at)->stamp >= sample.stamp) --at;
  if (at != samples.end() && at->stamp == sample.stamp) {
    if (replace) *at = sample;
    return;
  }
  samples.insert(at, sample);
}

void Trajectory::add_cloud(std::size_t i, const geometry::PointCloud& cloud, std::vector<std::uint8_t> coded) {
  if (!newest_cloud)
    if (const auto h = backend::height_above_ground(cloud, odom.at(i).linear())) height_above_ground = GroundHeight{i, *h};
  coded_clouds.at(i) = std::move(coded);
  newest_cloud = i;
}

geometry::PointCloud Trajectory::cloud(std::size_t i) const {
  if (!has_cloud(i))
    throw std::logic_error("trajectory of robot " + std::to_string(robot) + ": keyframe " +
                           std::to_string(indices.at(i)) + " has no cloud");
  return codec::decode_cloud(coded_clouds[i]);
}

Trajectory& TrajectoryBook::open(std::uint16_t robot, std::uint32_t session) {
  if (Trajectory* t = find(robot, session)) return *t;
  auto t = std::make_unique<Trajectory>();
  t->id = trajectories_.size();
  t->robot = robot;
  t->session = session;
  t->aligned = t->id == 0;
  t->height_group = t->id;
  ids_[{robot, session}] = t->id;
  trajectories_.push_back(std::move(t));
  return *trajectories_.back();
}

Trajectory* TrajectoryBook::find(std::uint16_t robot, std::uint32_t session) {
  const auto it = ids_.find({robot, session});
  return it == ids_.end() ? nullptr : trajectories_[it->second].get();
}

const Trajectory* TrajectoryBook::find(std::uint16_t robot, std::uint32_t session) const {
  const auto it = ids_.find({robot, session});
  return it == ids_.end() ? nullptr : trajectories_[it->second].get();
}

std::optional<Key> TrajectoryBook::key_of(std::uint16_t robot, std::uint32_t session, std::uint32_t index) const {
  const Trajectory* t = find(robot, session);
  if (!t || !t->position.count(index)) return std::nullopt;
  return make_key(t->id, index);
}

const Eigen::Isometry3d& TrajectoryBook::odom_pose(Key key) const {
  const Trajectory& t = of(key);
  return t.odom.at(t.position_of(key));
}

const Trajectory* TrajectoryBook::peer(const MapperRange& range) const {
  const Trajectory* peer = nullptr;
  for (const auto& t : trajectories_)
    if (t->robot == range.peer && !t->stamps.empty() && t->stamps.front() <= range.stamp) peer = t.get();
  return peer;
}

bool TrajectoryBook::add_sample(const MapperRange& range) {
  Trajectory* t = find(range.robot, range.session);
  if (!t) return false;
  const auto k = t->position.find(range.keyframe_index);
  if (k == t->position.end()) return false;
  t->add_sample(Trajectory::Sample(range.stamp, k->second, range.keyframe_T_body), /*replace=*/false);
  return true;
}

std::optional<Eigen::Isometry3d> body_at(const Trajectory& t, const PoseGraph& graph, double stamp, bool world,
                                         double max_gap_s) {
  const auto pose_of = [&](const Trajectory::Sample& s) {
    return (world ? graph.pose(t.key_at(s.position)) : t.odom[s.position]) * s.keyframe_T_body();
  };
  const auto hi = std::lower_bound(t.samples.begin(), t.samples.end(), stamp,
                                   [](const Trajectory::Sample& s, double x) { return s.stamp < x; });
  if (hi == t.samples.end()) return std::nullopt;
  if (hi->stamp == stamp) return pose_of(*hi);
  if (hi == t.samples.begin()) return std::nullopt;
  const auto lo = std::prev(hi);
  const double gap = hi->stamp - lo->stamp;
  if (gap > max_gap_s) return std::nullopt;
  return interpolate(pose_of(*lo), pose_of(*hi), (stamp - lo->stamp) / gap);
}

std::size_t nearest_keyframe(const std::vector<double>& stamps, double stamp) {
  const auto k = std::lower_bound(stamps.begin(), stamps.end(), stamp);
  if (k == stamps.end()) return stamps.size() - 1;
  if (k != stamps.begin() && stamp - *(k - 1) < *k - stamp) return static_cast<std::size_t>(k - stamps.begin()) - 1;
  return static_cast<std::size_t>(k - stamps.begin());
}

std::optional<double> height_above_ground(const geometry::PointCloud& cloud, const Eigen::Matrix3d& odom_R_body) {
  // The ground (or floor) is the lowest surface a LiDAR sees, at the cloud's 10th percentile of
  // height; objects and walls lie above it.
  std::vector<double> z;
  z.reserve(cloud.size());
  for (const Eigen::Vector3f& p : cloud.xyz) {
    const double up = (odom_R_body * p.cast<double>()).z();
    if (std::isfinite(up)) z.push_back(up);
  }
  if (z.size() < 100) return std::nullopt;
  const auto k = z.begin() + static_cast<std::ptrdiff_t>(z.size() / 10);
  std::nth_element(z.begin(), k, z.end());
  return -*k;
}

}  // namespace colrio::backend
