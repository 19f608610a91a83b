#pragma once
// Checks every sample before the server uses it. A rejected sample is logged with the robot, the
// index and the reason, and counted per reason in the server's status; it never stops the server.
#include <cstdint>
#include <optional>
#include <string>

#include <colrio/geometry/point_cloud.hpp>
#include <colrio/msgs/Keyframe.h>
#include <colrio/msgs/RangeBatch.h>

namespace colrio::server {

enum class Rejection {
  kSchemaVersion,        ///< sample written by an incompatible schema
  kRobotId,              ///< robot id outside 0..max_robots-1 (or the reserved server id)
  kNonFinite,            ///< NaN or infinity in a stamp, pose, covariance, gravity or range
  kBadPose,              ///< quaternion not of unit norm
  kBadCovariance,        ///< covariance not symmetric with a positive diagonal
  kBadGravity,           ///< gravity direction not a unit vector
  kUnknownCodec,         ///< cloud codec id that this server cannot decode
  kCloudSize,            ///< blob shorter or longer than its header, or counts that disagree
  kCloudCorrupt,         ///< blob header or checksum invalid
  kCloudTooLarge,        ///< more points or bytes than the configured limit
  kDescriptorSize,       ///< descriptor byte count differs from rows x cols
  kDuplicate,            ///< keyframe, cloud or batch index already received for this session
  kNoKeyframe,           ///< a cloud whose keyframe was refused, or that never came while the robot went on
  kOutOfOrder,           ///< index lower than one already received for this session
  kUnknownPeer,          ///< range to a node id outside the robot id range, or to itself
  kBadRange,             ///< negative distance
  kIdentity,             ///< robot id other than the one whose partition the writer publishes in
  kSessionConflict,      ///< a second session of a robot id while another session of it is live
  kCount
};

const char* to_string(Rejection reason);

struct Problem {
  Rejection reason;
  std::string detail;
};

struct ValidationLimits {
  std::uint16_t max_robots = 64;
  std::uint32_t max_cloud_points = 1u << 20;
  std::uint32_t max_cloud_bytes = 32u << 20;
  std::uint32_t max_descriptor_bytes = 64u << 10;
  std::uint32_t max_ranges_per_batch = 100000;
};

/// Stateless checks of one keyframe's pose part (order and duplicates are the ledger's job).
std::optional<Problem> validate(const msgs::Keyframe& keyframe, const ValidationLimits& limits);
/// Stateless checks of one keyframe's cloud. Decodes the blob to verify it; the decoded cloud goes
/// to `cloud` when given, so it is decoded only once.
std::optional<Problem> validate(const msgs::KeyframeCloud& cloud_part, const ValidationLimits& limits,
                                geometry::PointCloud* cloud = nullptr);

std::optional<Problem> validate(const msgs::RangeBatch& batch, const ValidationLimits& limits);

}  // namespace colrio::server
