#pragma once
// UWB ranging between every pair of radios (Nooploop LinkTrack class). Each pair ranges at
// rate_hz in its own time slot, the two radios taking turns as the measuring node. A range whose
// antenna-to-antenna segment is blocked by the world or a mover is non-line-of-sight: it gets a positive
// bias and more noise, and the radio reports a weaker first path against the whole signal
// (io::UwbSignal), unless it is set to report no signal at all.
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "colrio/io/dataset.hpp"
#include "colrio/sim/movers.hpp"
#include "colrio/sim/trajectory.hpp"
#include "colrio/sim/world.hpp"

namespace colrio::sim {

struct UwbConfig {
  io::UwbInfo info;               ///< rate per pair, LOS noise sigma, maximum range
  double pair_bias = 0.10;        ///< m: each pair's constant bias is uniform in [-pair_bias, pair_bias]
  double dropout = 0.03;          ///< probability a range is lost
  double nlos_bias_min = 0.3;     ///< m, NLOS excess delay drawn uniformly in [min, max]
  double nlos_bias_max = 2.0;
  double nlos_noise = 0.3;        ///< m, one sigma
  bool signal_reported = true;    ///< false: a radio that reports no signal fields
  /// Received power at 1 m (a DW1000 at its default transmit power: about -60 dBm); it falls as
  /// free space does, 20 dB per decade, to about -90 dBm at 30 m.
  double rssi_at_1m_dbm = -60.0;
  /// Mean gap rx_rssi - fp_rssi in line of sight and when blocked, and its one sigma, dB. DW1000
  /// guidance puts line of sight under about 6 dB and blocked paths over 10 dB.
  double los_rssi_gap_db = 3.75;
  double nlos_rssi_gap_db = 16.25;
  double rssi_gap_noise_db = 2.0;
  /// s: a blocked stretch of a pair keeps its excess delay (the same detour path) this long before
  /// a new one is drawn; 0 = a new excess for every range. Set by Realism::uwb_nlos_hold_s.
  double nlos_hold_s = 0.0;
  /// Fraction of blocked stretches whose signal gap looks like line of sight (body shadowing, a
  /// strong reflection that arrives first), drawn with each excess. Set by
  /// Realism::uwb_nlos_hidden_fraction.
  double nlos_hidden_fraction = 0.0;
};

struct UwbRadio {
  std::uint32_t robot_id;
  const Trajectory* trajectory;
  Eigen::Vector3d antenna;  ///< body frame
};

/// One simulated range with the robot (index into the radios) that measured it.
struct UwbMeasurement {
  std::size_t measurer;
  io::UwbRange range;
};

class UwbSimulator {
 public:
  /// `movers` (may be null) must outlive the simulator.
  UwbSimulator(const UwbConfig& config, const World& world, std::vector<UwbRadio> radios, std::uint64_t seed,
               const Movers* movers = nullptr);
  /// Every range with a stamp in [t0, t1), in time order.
  void run(double t0, double t1, const std::function<void(const UwbMeasurement&)>& sink) const;

 private:
  UwbConfig config_;
  const World& world_;
  std::vector<UwbRadio> radios_;
  std::uint64_t seed_;
  const Movers* movers_;
};

}  // namespace colrio::sim
