#include "colrio/odometry/local_map.hpp"

#include "colrio/registration/covariance.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace colrio::odometry {

LocalMap::LocalMap(const LocalMapConfig& config) : config_(config), grid_(config.voxel_size) {}

void LocalMap::add_keyframe(std::uint64_t id, const geometry::PointCloud& cloud,
                            const Eigen::Isometry3d& world_T_lidar, registration::Gicp& gicp) {
  if (keyframes_.count(id) != 0) throw std::invalid_argument("local map: keyframe " + std::to_string(id) + " exists");
  Keyframe keyframe;
  grid_.filter(cloud, downsampled_);
  keyframe.points = downsampled_.xyz;
  if (downsampled_.has_intensity()) registration::normalise_intensity(downsampled_.intensity, keyframe.intensity, scratch_);
  keyframe.world_T_lidar = world_T_lidar;

  // Planes from the map the points join (denser than one sweep, whose rings bias a lone scan's
  // neighbourhoods), computed in the world and stored as normals in the keyframe's frame.
  const Eigen::Matrix3f R = world_T_lidar.linear().cast<float>();
  const Eigen::Vector3f t = world_T_lidar.translation().cast<float>();
  std::vector<Eigen::Vector3f> world(keyframe.points.size());
  for (std::size_t i = 0; i < world.size(); ++i) world[i] = R * keyframe.points[i] + t;
  support_ = target_.cloud().points;
  support_.insert(support_.end(), world.begin(), world.end());
  support_tree_.build(support_);
  registration::estimate_covariances(world, support_, support_tree_, config_.covariance_neighbours,
                                     gicp.thread_pool(), covariances_);
  keyframe.normals.resize(covariances_.size());
  for (std::size_t i = 0; i < covariances_.size(); ++i) {
    // I - C = (1 - eps) n n^T: its largest diagonal entry, at least (1 - eps) / 3, has the column
    // n n_j. For the identity (no plane) I - C is zero.
    const Eigen::Matrix3d M = Eigen::Matrix3d::Identity() - covariances_[i];
    int j = 0;
    const double largest = M.diagonal().maxCoeff(&j);
    keyframe.normals[i] = largest > 0.1
                              ? (R.transpose() * (M.col(j) / std::sqrt((1.0 - registration::kPlaneEpsilon) * largest))
                                                     .cast<float>()).eval()
                              : Eigen::Vector3f::Zero();  // the identity: no plane
  }
  keyframes_.emplace(id, std::move(keyframe));
}

bool LocalMap::update_pose(std::uint64_t id, const Eigen::Isometry3d& world_T_lidar) {
  const auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return false;
  it->second.world_T_lidar = world_T_lidar;
  return true;
}

std::optional<Eigen::Isometry3d> LocalMap::pose(std::uint64_t id) const {
  const auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return std::nullopt;
  return it->second.world_T_lidar;
}

std::size_t LocalMap::move_keyframes(std::uint64_t first, const Eigen::Isometry3d& shift) {
  std::size_t n = 0;
  for (auto it = keyframes_.lower_bound(first); it != keyframes_.end(); ++it, ++n)
    it->second.world_T_lidar = shift * it->second.world_T_lidar;
  return n;
}

void LocalMap::rebuild(std::uint64_t newest) {
  const auto newest_it = keyframes_.find(newest);
  if (newest_it == keyframes_.end())
    throw std::invalid_argument("local map: rebuild around unknown keyframe " + std::to_string(newest));
  const Eigen::Vector3d centre = newest_it->second.world_T_lidar.translation();

  // The recent keyframes first (ids increase with time), then the nearest of the older ones.
  std::vector<std::pair<std::uint64_t, Keyframe*>> selected;
  auto it = std::make_reverse_iterator(std::next(newest_it));
  for (; it != keyframes_.rend() && selected.size() < config_.recent_keyframes; ++it)
    selected.emplace_back(it->first, &it->second);
  std::vector<std::pair<double, std::pair<std::uint64_t, Keyframe*>>> near;
  for (; it != keyframes_.rend(); ++it) {
    const double d = (it->second.world_T_lidar.translation() - centre).norm();
    if (d <= config_.radius) near.push_back({d, {it->first, &it->second}});
  }
  std::sort(near.begin(), near.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [d, k] : near) {
    if (selected.size() >= config_.max_keyframes) break;
    selected.push_back(k);
  }
  merged_ = selected.size();
  ++rebuilds_;
  {
    std::vector<std::uint64_t> ids;
    for (const auto& [id, k] : selected) ids.push_back(id);
    std::sort(ids.rbegin(), ids.rend());
    trail_start_ = newest;
    for (std::size_t i = 1; i < ids.size() && ids[i] + 1 == trail_start_; ++i) trail_start_ = ids[i];
  }
  for (auto& [id, k] : selected) {
    if (!k->resident) bring_back(id, *k);
    k->last_merged = rebuilds_;
  }

  // Newest first, so each voxel keeps the point of the keyframe that best matches the next scan.
  registration::GicpCloud& out = target_.mutable_cloud();
  out.points.clear();
  out.covariances.clear();
  out.intensity.clear();
  target_keyframes_.clear();
  bool with_intensity = true;
  for (const auto& [id, k] : selected) with_intensity = with_intensity && !k->intensity.empty();
  std::unordered_set<std::uint64_t> occupied;
  occupied.reserve(selected.size() * 4096);
  const double inv = 1.0 / config_.voxel_size;
  for (const auto& [id, k] : selected) {
    const Eigen::Matrix3d R = k->world_T_lidar.linear();
    const Eigen::Matrix3f Rf = R.cast<float>();
    const Eigen::Vector3f t = k->world_T_lidar.translation().cast<float>();
    for (std::size_t i = 0; i < k->points.size(); ++i) {
      const Eigen::Vector3f p = Rf * k->points[i] + t;
      // 21 bits per axis: +-1 million voxels around the origin, far beyond any mission.
      const auto cell = [&](float v) { return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v * inv)) + (1 << 20)) & 0x1fffff; };
      const std::uint64_t key = cell(p.x()) | cell(p.y()) << 21 | cell(p.z()) << 42;
      if (!occupied.insert(key).second) continue;
      out.points.push_back(p);
      target_keyframes_.push_back(id);
      const Eigen::Vector3d n = R * k->normals[i].cast<double>();  // zero: no plane, the identity
      out.covariances.push_back(Eigen::Matrix3d::Identity() - (1.0 - registration::kPlaneEpsilon) * n * n.transpose());
      if (with_intensity) out.intensity.push_back(k->intensity[i]);
    }
  }
  target_.rebuild_tree();

  if (config_.resident_rebuilds == 0) return;
  for (auto& [id, k] : keyframes_)
    if (k.resident && k.last_merged + config_.resident_rebuilds < rebuilds_ && k.last_merged > 0) move_to_disk(k);
}

void LocalMap::move_to_disk(Keyframe& k) {
  if (!k.written) {
    if (!disk_ && !disk_failed_) {
      disk_.reset(std::tmpfile());  // removed by the system when closed, or when the process ends
      disk_failed_ = !disk_;
    }
    if (!disk_) return;
    k.count = k.points.size();
    k.with_intensity = !k.intensity.empty();
    bool ok = std::fseek(disk_.get(), 0, SEEK_END) == 0 && (k.offset = std::ftell(disk_.get())) >= 0;
    ok = ok && std::fwrite(k.points.data(), sizeof(Eigen::Vector3f), k.count, disk_.get()) == k.count;
    ok = ok && std::fwrite(k.normals.data(), sizeof(Eigen::Vector3f), k.count, disk_.get()) == k.count;
    if (k.with_intensity) ok = ok && std::fwrite(k.intensity.data(), sizeof(float), k.count, disk_.get()) == k.count;
    ok = ok && std::fflush(disk_.get()) == 0;
    if (!ok) return;  // a full disk: the keyframe stays in memory
    k.written = true;
  }
  std::vector<Eigen::Vector3f>().swap(k.points);
  std::vector<Eigen::Vector3f>().swap(k.normals);
  std::vector<float>().swap(k.intensity);
  k.resident = false;
  ++on_disk_;
}

void LocalMap::bring_back(std::uint64_t id, Keyframe& k) {
  k.points.resize(k.count);
  k.normals.resize(k.count);
  k.intensity.resize(k.with_intensity ? k.count : 0);
  bool ok = std::fseek(disk_.get(), k.offset, SEEK_SET) == 0;
  ok = ok && std::fread(k.points.data(), sizeof(Eigen::Vector3f), k.count, disk_.get()) == k.count;
  ok = ok && std::fread(k.normals.data(), sizeof(Eigen::Vector3f), k.count, disk_.get()) == k.count;
  if (k.with_intensity) ok = ok && std::fread(k.intensity.data(), sizeof(float), k.count, disk_.get()) == k.count;
  if (!ok) throw std::runtime_error("local map: cannot read keyframe " + std::to_string(id) + " back from its file");
  k.resident = true;
  --on_disk_;
  ++reloaded_;
}

}  // namespace colrio::odometry
