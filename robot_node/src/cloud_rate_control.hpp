#pragma once
// Fits the keyframe stream into the robot's uplink (its radio's rate) by sending coarser clouds.
//
// A keyframe's cloud is most of its bytes, and its size falls with the square of the voxel edge
// (points on surfaces). The controller keeps running means of the bytes per keyframe, with the
// cloud's share scaled back to the base voxel, and of the mission time between keyframes; before
// each keyframe it picks the smallest voxel whose predicted rate, times the wire overhead (RTPS
// headers and repairs: bytes on the wire per payload byte), fills at most `fill` of the uplink.
// Rates are per second of mission time, so a dataset replayed faster than real time is measured
// as if it ran in real time. Within the uplink it sends the base cloud unchanged. The keyframe
// flow controller is not the place for this: at a budget near the stream's rate Fast DDS 2.9
// interleaves the waiting samples' fragments and finishes almost none (docs/QOS.md).
#include <cstddef>

namespace colrio::robot {

struct CloudRateOptions {
  double budget_bytes_per_s = 0.0;  ///< the uplink, bytes per second; 0: unknown, no control
  double base_voxel = 0.5;          ///< metres: the cloud as the odometry keeps it
  double max_voxel = 2.0;           ///< metres: coarser clouds no longer verify loops
  double fill = 0.8;                ///< share of the budget the stream may use (bursts, status, acks)
  double smoothing = 0.1;           ///< weight of the newest keyframe in the running means
};

class CloudRateControl {
 public:
  explicit CloudRateControl(CloudRateOptions options = {});

  /// Voxel edge in metres for the next keyframe's cloud: base_voxel when within budget.
  double voxel() const { return voxel_; }
  /// A keyframe written at mission time `t`: its cloud bytes (sent at voxel()), the rest of its
  /// bytes, and the wire overhead measured so far (>= 1; values below are taken as 1).
  void sent(double t, std::size_t cloud_bytes, std::size_t other_bytes, double overhead);

 private:
  CloudRateOptions options_;
  double voxel_;
  bool started_ = false;      // a keyframe has been seen
  double last_t_ = 0.0;
  double interval_s_ = 0.0;   // running mean of the time between keyframes
  double cloud_bytes_ = 0.0;  // running mean of the cloud bytes at base_voxel
  double other_bytes_ = 0.0;
};

}  // namespace colrio::robot
