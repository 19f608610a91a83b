#pragma once
// What a user runs first on their own recording (`colrio_bag check BAG --setup FILE`): does the
// bag hold what the setup file says, in a form the odometry can use? Per robot of the setup it
// reads the LiDAR, IMU and UWB topics once and states each problem in one line: a missing topic,
// clouds without per-point time, a time unit that does not fit the sweep, point times going
// backwards along a ring, IMU rate and gravity at
// rest against the setup, gaps and stamps going backwards, a sensor clock ahead of the recorder's,
// implausible extrinsics, ranges from a node the setup does not know.
#include <filesystem>
#include <string>
#include <vector>

#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/dataset_setup.hpp"

namespace colrio::bag {

/// Thresholds of the check, each a plain statement of what is wrong beyond it.
struct CheckLimits {
  double rate_tolerance = 0.2;        ///< IMU or LiDAR rate off the setup's by more than this fraction
  double gravity_tolerance = 0.15;    ///< m/s^2: |accel| at rest against the setup's gravity
  double rest_gyro = 0.02;            ///< rad/s: a second's mean rotation rate below this, and
  double rest_accel_rms = 0.3;        ///< m/s^2: its accelerations this close to their mean: at rest
  double imu_gap_periods = 5.0;       ///< an IMU interval this many nominal periods long is a gap
  double lidar_gap_periods = 1.5;     ///< a sweep interval this many periods long is a lost sweep
  double clock_skew_s = 0.02;         ///< s: a sample received this long before it was measured
  double max_extrinsic_m = 3.0;       ///< a LiDAR farther from the IMU than this is a unit or frame error
};

struct CheckReport {
  std::vector<std::string> problems;  ///< one line each; empty: nothing found
  std::vector<std::string> facts;     ///< what was measured (rates, time unit, counts), one line each
};

/// Reads the whole bag once (or its first `max_seconds`, 0 = all). Throws BagError for a bag
/// that cannot be read; a message that does not decode is a problem line, not an exception.
CheckReport check_bag(BagReader& bag, const DatasetSetup& setup, const CheckLimits& limits = {},
                      double max_seconds = 0.0);

}  // namespace colrio::bag
