#pragma once
#include <cstdint>
#include <string>

#include <colrio/qos/participant.hpp>

namespace colrio::robot {

/// Synthetic keyframes for DDS experiments before a dataset is given: robots drive circles in a
/// shared world, clouds are full size (points x 16 bytes raw), ranges are true distances plus noise.
struct GeneratorConfig {
  std::uint32_t keyframes = 100;   ///< keyframes to publish, then the node idles
  std::uint32_t points = 16384;    ///< points per cloud (16384 raw points = 262 kB)
  double rate_hz = 10.0;           ///< keyframes per second of wall time
  std::uint16_t robots = 3;        ///< robot ids 0..robots-1 exist, for ranges to peers
};

/// A simulated dataset, a recorded bag or live ROS 2 topics (docs/DATASET.md): the robot runs its
/// LiDAR-inertial odometry on its own IMU and LiDAR streams and publishes the keyframes and UWB
/// ranges it produces. A bag, ROS 2 topics and live sensors need the setup file and the robot's
/// name in it.
struct DatasetSourceConfig {
  std::string dir;             ///< dataset directory (source dataset)
  std::string bag;             ///< rosbag2 directory, .db3, .mcap or ROS 1 .bag (source bag)
  std::string setup;           ///< the bag's dataset setup file (deploy/datasets/*.yaml)
  std::string robot_name;      ///< this robot's name in the setup (its bag namespace)
  std::string ros_namespace;   ///< source ros2: "/NAME" the robot's topics live under, empty: the setup's
  double rate_factor = 0.0;    ///< 0: as fast as the odometry runs and the server acknowledges keyframes; 1: real time; 2: twice as fast
  double duration = 0.0;       ///< seconds of data from the start, 0 = all
  double scan_voxel = 0.5;     ///< metres: registration and keyframe cloud resolution
  bool use_intensity = true;   ///< intensity-aided correspondences
  double cloud_step_m = 0.01;  ///< keyframe cloud quantisation step, metres; 0 = lossless
  bool send_descriptor = true; ///< Scan Context++ descriptor with every keyframe
};

/// A robot's own sensors, read by robot_node's drivers (live_sensors.hpp).
struct LiveSensorConfig {
  std::string lidar;  ///< vlp16-udp://ADDR[:PORT][?time=free_running|pps]
  std::string imu;    ///< xsens://DEVICE?baud=N
  std::string uwb;    ///< linktrack://DEVICE?baud=N, empty: no radio
};

struct RobotConfig {
  /// Live sources (ros2, sensors): their data comes when it comes, and is neither paced nor held
  /// back for the server's acknowledgements.
  bool live() const { return source == "ros2" || source == "sensors"; }
  std::uint16_t robot_id = 0;
  qos::ParticipantConfig dds;
  /// generator (synthetic keyframes), dataset, bag, ros2 (the robot's sensors as ROS 2 topics on
  /// this DDS domain, live: ros2_input.hpp) or sensors (read by robot_node's drivers, live:
  /// live_sensors.hpp)
  std::string source = "generator";
  LiveSensorConfig sensors;  ///< source sensors: the drivers' URIs
  GeneratorConfig generator;
  DatasetSourceConfig dataset;
  std::string out_dir;               ///< when set, corrections.csv and world.tum are written here
  double status_period_s = 1.0;
  /// Metres: a correction that moves the live world pose by more than this counts as a jump
  /// (world_pose_tracker.hpp). Well above what a correction moves a pose between two frames when
  /// the estimate is settled (millimetres), well below a re-alignment (metres).
  double jump_threshold_m = 0.1;
  /// Between LiDAR frames the world pose is also published carried forward by the IMU, at most
  /// this many times a second (at every IMU sample when the IMU is slower): a controller's rate,
  /// not the LiDAR's 10 Hz. 0: at LiDAR frames only.
  double world_pose_imu_rate_hz = 200.0;
  /// The server's estimates go back into the odometry (LidarInertialOdometry::apply_correction),
  /// so that its loops and ranges take out the robot's own drift as it drives. Off by default: it
  /// took the drift out of the robot that drifted most on the whole campus mission (odometry ATE
  /// 0.056 -> 0.026 m), but made the odometry 10 % worse on every uav10 drone and the tunnel's
  /// swarm ATE 0.077 -> 0.108 m (docs/BENCHMARKS.md). false: the odometry runs on its own, and
  /// corrections only place the world pose.
  bool feedback = false;
};

/// Reads a robot YAML file (see deploy/config/robot.yaml); throws qos::ConfigError.
RobotConfig load_robot_config(const std::string& path);

/// Checks values that flags may also have set; throws qos::ConfigError.
void check_robot_config(const RobotConfig& config);

}  // namespace colrio::robot
