#include "keyframe_generator.hpp"

#include <cmath>
#include <random>

namespace colrio::robot {

namespace {
constexpr double kRadius = 10.0;        // metres
constexpr double kSpacing = 30.0;       // metres between circle centres
constexpr double kStep = 1.0;           // metres per keyframe
constexpr double kRangeSigma = 0.10;    // metres, UWB-like noise
}  // namespace

KeyframeGenerator::KeyframeGenerator(std::uint16_t robot_id, const GeneratorConfig& config)
    : robot_id_(robot_id), config_(config) {}

Eigen::Isometry3d KeyframeGenerator::world_T_body(std::uint16_t robot, std::uint32_t index) const {
  const double angle = index * kStep / kRadius + 0.7 * robot;  // robots start at different phases
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(kSpacing * robot + kRadius * std::cos(angle), kRadius * std::sin(angle), 0.0);
  T.linear() = Eigen::AngleAxisd(angle + M_PI / 2.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

GeneratedKeyframe KeyframeGenerator::make(std::uint32_t index) const {
  GeneratedKeyframe kf;
  kf.index = index;
  kf.stamp = index * kStep;  // 1 m/s
  const Eigen::Isometry3d world_T_odom = world_T_body(robot_id_, 0);
  kf.odom_T_body = world_T_odom.inverse() * world_T_body(robot_id_, index);
  kf.prev_T_body = index == 0 ? Eigen::Isometry3d::Identity()
                              : world_T_body(robot_id_, index - 1).inverse() * world_T_body(robot_id_, index);

  std::mt19937 rng(static_cast<std::uint32_t>(robot_id_) * 1000003u + index);
  std::uniform_real_distribution<float> azimuth(0.0f, 2.0f * static_cast<float>(M_PI));
  std::uniform_real_distribution<float> radius(8.0f, 12.0f), height(-1.0f, 3.0f), intensity(0.0f, 255.0f);
  kf.cloud.reserve(config_.points, true, false, false);
  for (std::uint32_t i = 0; i < config_.points; ++i) {
    const float a = azimuth(rng), r = radius(rng);
    kf.cloud.xyz.emplace_back(r * std::cos(a), r * std::sin(a), height(rng));
    kf.cloud.intensity.push_back(std::round(intensity(rng)));
  }

  std::normal_distribution<double> noise(0.0, kRangeSigma);
  const Eigen::Vector3d self = world_T_body(robot_id_, index).translation();
  for (std::uint16_t peer = 0; peer < config_.robots; ++peer) {
    if (peer == robot_id_) continue;
    const double d = (world_T_body(peer, index).translation() - self).norm() + noise(rng);
    kf.ranges.push_back({peer, static_cast<float>(std::max(0.0, d))});
  }
  return kf;
}

}  // namespace colrio::robot
