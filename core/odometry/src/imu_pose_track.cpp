#include "colrio/odometry/imu_pose_track.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace colrio::odometry {

ImuPoseTrack::ImuPoseTrack(const imu::ImuState& start, const std::vector<io::ImuSample>& samples, double end_time,
                           const imu::PreintegrationConfig& config) {
  if (!std::isfinite(start.t) || !std::isfinite(end_time) || !(end_time > start.t)) {
    std::ostringstream msg;
    msg << "imu pose track: end time " << end_time << " is not after start time " << start.t;
    throw std::invalid_argument(msg.str());
  }
  // The usable samples: finite and strictly increasing in time.
  std::vector<io::ImuSample> clean;
  clean.reserve(samples.size());
  for (const auto& s : samples) {
    const bool finite = std::isfinite(s.t) && s.gyro.allFinite() && s.accel.allFinite();
    if (!finite || (!clean.empty() && !(s.t > clean.back().t))) {
      ++skipped_;
      continue;
    }
    clean.push_back(s);
  }
  if (clean.empty() || clean.front().t > start.t || clean.back().t < end_time) {
    std::ostringstream msg;
    msg << "imu pose track: samples ";
    if (clean.empty()) msg << "(none usable)";
    else msg << "[" << clean.front().t << ", " << clean.back().t << "]";
    msg << " do not cover [" << start.t << ", " << end_time << "]";
    throw imu::ImuError(msg.str());
  }

  // First sample after the start; the start itself is an interpolated sample.
  std::size_t k = static_cast<std::size_t>(
      std::upper_bound(clean.begin(), clean.end(), start.t, [](double t, const io::ImuSample& s) { return t < s.t; }) -
      clean.begin());
  imu::ImuPreintegrator pre(config, start.bias_g, start.bias_a);
  (void)pre.add(imu::interpolate(clean[k - 1], clean[k], start.t));  // k >= 1 and k < size by the coverage check
  times_.push_back(start.t);
  rotations_.emplace_back(start.R);
  positions_.push_back(start.p);
  for (; k < clean.size(); ++k) {
    const bool last = clean[k].t >= end_time;
    const io::ImuSample s = last ? imu::interpolate(clean[k - 1], clean[k], end_time) : clean[k];
    // Times strictly increase from the start sample on, so every add integrates (or throws on a gap).
    if (pre.add(s) != imu::ImuStatus::Integrated) throw std::logic_error("imu pose track: sample not integrated");
    end_state_ = pre.predict(start);
    times_.push_back(s.t);
    rotations_.emplace_back(end_state_.R);
    rotations_.back().normalize();
    positions_.push_back(end_state_.p);
    if (last) break;
  }
}

Eigen::Isometry3d ImuPoseTrack::pose(double t) const {
  const double tol = 1e-9;
  if (!(t >= begin() - tol && t <= end() + tol)) {
    std::ostringstream msg;
    msg << "imu pose track: t = " << t << " outside [" << begin() << ", " << end() << "]";
    throw std::out_of_range(msg.str());
  }
  t = std::clamp(t, begin(), end());
  // Node k is the last one at or before t.
  std::size_t k = static_cast<std::size_t>(std::upper_bound(times_.begin(), times_.end(), t) - times_.begin());
  k = std::min(std::max<std::size_t>(k, 1), times_.size() - 1) - 1;
  const double w = (t - times_[k]) / (times_[k + 1] - times_[k]);  // 0 at node k, 1 at node k+1
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotations_[k].slerp(w, rotations_[k + 1]).toRotationMatrix();
  T.translation() = (1.0 - w) * positions_[k] + w * positions_[k + 1];
  return T;
}

}  // namespace colrio::odometry
