#pragma once
// What a real robot and a real world add to the ideal simulation: a LiDAR clock that runs ahead of
// the IMU's, an extrinsic calibration that is slightly off, IMU scale and axis errors, people and
// vehicles moving about, tree crowns that let rays through, ground that gives under the wheels,
// radio detours that hold for seconds and some that look like line of sight.
// Each is off (zero) by default, so a scenario that does not ask for them gives the same bytes as
// before; `realism: hard` (hard_realism()) turns them all on at values typical of field robots.
namespace colrio::sim {

struct MoverDensity {
  double pedestrians_per_ha = 0.0;  ///< walkers (0.5 x 0.5 x 1.75 m boxes, 0.8-1.6 m/s) per hectare
  double vehicles_per_ha = 0.0;     ///< cars (4.5 x 1.8 x 1.5 m boxes, 2-6 m/s) per hectare
  /// m: the region they move in is the box around the robots' paths grown by this much (within
  /// the ground); a mover's path keeps at least `clearance` from every ground robot's path.
  double margin = 15.0;
  double clearance = 1.5;
};

struct Realism {
  /// s: each LiDAR sweep starts this long after the stamp it carries (a LiDAR clock offset from
  /// the IMU's that no one calibrated out).
  double lidar_time_offset = 0.0;
  /// The body_T_lidar the dataset states is off the true one by this translation (m) and rotation
  /// (deg), in a direction and about an axis drawn per robot from the world seed.
  double extrinsic_error_m = 0.0;
  double extrinsic_error_deg = 0.0;
  /// One sigma of each IMU axis' scale-factor error (dimensionless) and of each pair of axes'
  /// misalignment (deg), gyroscope and accelerometer alike, drawn per robot from the world seed.
  double imu_scale_error = 0.0;
  double imu_misalignment_deg = 0.0;
  MoverDensity movers;
  /// m: 0 = tree crowns are solid; otherwise a ray inside a crown travels an exponential distance
  /// with this mean before it returns (Beer-Lambert), and passes through when the crown is thinner.
  double foliage_mean_free_path = 0.0;
  /// Ground vehicles at cruise speed roll and pitch by up to about this much (deg) and bounce
  /// vertically by about `ground_heave_m`, as sums of sines of 2-10 Hz (soil, grass and gravel
  /// that give under the wheels); both scale with speed and vanish at rest.
  double ground_tilt_deg = 0.0;
  double ground_heave_m = 0.0;
  /// s: a pair's blocked stretch keeps one excess delay this long (real detours hold for seconds,
  /// MURP: docs/BENCHMARKS.md), instead of a new one per range (UwbConfig::nlos_hold_s).
  double uwb_nlos_hold_s = 0.0;
  /// Fraction of blocked stretches whose radio reports a line-of-sight signal gap
  /// (UwbConfig::nlos_hidden_fraction).
  double uwb_nlos_hidden_fraction = 0.0;
};

/// The preset `realism: hard`.
inline Realism hard_realism() {
  Realism r;
  r.lidar_time_offset = 0.005;
  r.extrinsic_error_m = 0.01;
  r.extrinsic_error_deg = 0.3;
  r.imu_scale_error = 0.003;
  r.imu_misalignment_deg = 0.1;
  r.movers.pedestrians_per_ha = 5.0;
  r.movers.vehicles_per_ha = 1.0;
  r.foliage_mean_free_path = 2.0;
  r.ground_tilt_deg = 0.3;
  r.ground_heave_m = 0.005;
  r.uwb_nlos_hold_s = 2.0;
  r.uwb_nlos_hidden_fraction = 0.2;
  return r;
}

}  // namespace colrio::sim
