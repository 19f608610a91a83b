#pragma once
// Fits the keyframe clouds into what the link delivers (UplinkControl's budget) by sending
// coarser clouds.
//
// A keyframe's cloud is most of its bytes, and its size falls with the square of the voxel edge
// (points on surfaces). The controller keeps running means of the cloud bytes per keyframe,
// scaled back to the base voxel, and of the time between keyframes; after each keyframe it picks
// the smallest voxel whose predicted rate fits the budget. Times are the wall clock's: the budget
// is the link's, and a dataset replayed faster than real time needs coarser clouds on it. Within
// the budget it sends the base cloud unchanged.
#include <cstddef>

namespace colrio::robot {

struct CloudRateOptions {
  double base_voxel = 0.5;   ///< metres: the cloud as the odometry keeps it
  double max_voxel = 2.0;    ///< metres: coarser clouds no longer verify loops
  double smoothing = 0.1;    ///< weight of the newest keyframe in the running means
};

class CloudRateControl {
 public:
  explicit CloudRateControl(CloudRateOptions options = {});

  /// Voxel edge in metres for the next keyframe's cloud: base_voxel when within budget.
  double voxel() const { return voxel_; }
  /// A keyframe's cloud of `cloud_bytes` (sent at voxel()) at wall time `t` in seconds, and the
  /// bytes per second the clouds may use from now on (infinity: no limit).
  void sent(double t, std::size_t cloud_bytes, double budget_bytes_per_s);

 private:
  CloudRateOptions options_;
  double voxel_;
  bool started_ = false;      // a keyframe has been seen
  double last_t_ = 0.0;
  double interval_s_ = 0.0;   // running mean of the time between keyframes
  double cloud_bytes_ = 0.0;  // running mean of the cloud bytes at base_voxel
};

}  // namespace colrio::robot
