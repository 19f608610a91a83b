#include "colrio/sim/uwb.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "colrio/sim/random.hpp"

namespace colrio::sim {
namespace {
constexpr std::uint64_t kBiasStream = 0x55574231;   // "UWB1"
constexpr std::uint64_t kNoiseStream = 0x55574232;  // "UWB2"
}  // namespace

UwbSimulator::UwbSimulator(const UwbConfig& config, const World& world, std::vector<UwbRadio> radios,
                           std::uint64_t seed, const Movers* movers)
    : config_(config), world_(world), radios_(std::move(radios)), seed_(seed), movers_(movers) {
  if (!(config.info.rate_hz > 0.0)) throw std::invalid_argument("uwb: rate must be positive");
}

void UwbSimulator::run(double t0, double t1, const std::function<void(const UwbMeasurement&)>& sink) const {
  struct Pair {
    std::size_t a, b;
    double bias;
    Rng rng;
    // The blocked stretch under way: its excess, whether it looks like line of sight, since when.
    bool blocked = false, hidden = false;
    double excess = 0.0, since = 0.0;
  };
  std::vector<Pair> pairs;
  for (std::size_t a = 0; a < radios_.size(); ++a)
    for (std::size_t b = a + 1; b < radios_.size(); ++b) {
      const std::uint64_t key = (std::uint64_t{radios_[a].robot_id} << 32) | radios_[b].robot_id;
      Rng bias_rng(seed_, kBiasStream, key);
      pairs.push_back({a, b, bias_rng.uniform(-config_.pair_bias, config_.pair_bias), Rng(seed_, kNoiseStream, key)});
    }
  if (pairs.empty()) return;
  // TDMA: the cycle of 1/rate seconds is split into one slot per pair.
  const double cycle = 1.0 / config_.info.rate_hz;
  const double slot = cycle / static_cast<double>(pairs.size());
  const auto first_cycle = static_cast<long long>(std::ceil(t0 / cycle - 1e-9));
  for (long long k = first_cycle;; ++k) {
    if (k * cycle >= t1) break;
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const double t = k * cycle + p * slot;
      if (t < t0 || t >= t1) continue;
      Pair& pair = pairs[p];
      const UwbRadio& ra = radios_[pair.a];
      const UwbRadio& rb = radios_[pair.b];
      const MotionState sa = ra.trajectory->state(t), sb = rb.trajectory->state(t);
      const Eigen::Vector3d pa = sa.position + sa.orientation * ra.antenna;
      const Eigen::Vector3d pb = sb.position + sb.orientation * rb.antenna;
      const double distance = (pa - pb).norm();
      // Fixed draws per slot keep the noise of one pair independent of the others' geometry.
      const double u_drop = pair.rng.uniform(), u_nlos = pair.rng.uniform();
      const double n_range = pair.rng.normal(), n_gap = pair.rng.normal();
      // Drawn only when asked for, so that the other draws stay as they were without it.
      const double u_hidden = config_.nlos_hidden_fraction > 0.0 ? pair.rng.uniform() : 1.0;
      if (distance > config_.info.max_range || u_drop < config_.dropout) continue;
      const bool los = !world_.blocked(pa, pb) && !(movers_ && movers_->blocked(pa, pb, t));
      if (!los && (!pair.blocked || t - pair.since >= config_.nlos_hold_s)) {
        pair.excess = config_.nlos_bias_min + (config_.nlos_bias_max - config_.nlos_bias_min) * u_nlos;
        pair.hidden = u_hidden < config_.nlos_hidden_fraction;
        pair.since = t;
      }
      pair.blocked = !los;
      UwbMeasurement m;
      m.measurer = (k % 2 == 0) ? pair.a : pair.b;
      m.range.t = t;
      m.range.peer = radios_[m.measurer == pair.a ? pair.b : pair.a].robot_id;
      m.range.true_los = los;
      if (los) {
        m.range.range = distance + pair.bias + config_.info.noise * n_range;
      } else {
        m.range.range = distance + pair.bias + pair.excess + config_.nlos_noise * n_range;
      }
      if (config_.signal_reported) {
        const bool looks_los = los || pair.hidden;
        const double gap =
            (looks_los ? config_.los_rssi_gap_db : config_.nlos_rssi_gap_db) - config_.rssi_gap_noise_db * n_gap;
        io::UwbSignal signal;
        signal.rx_rssi_db = static_cast<float>(config_.rssi_at_1m_dbm - 20.0 * std::log10(std::max(distance, 1.0)));
        signal.fp_rssi_db = signal.rx_rssi_db - static_cast<float>(std::max(gap, 0.0));
        m.range.signal = signal;
      }
      m.range.range = std::max(m.range.range, 0.0);
      sink(m);
    }
  }
}

}  // namespace colrio::sim
