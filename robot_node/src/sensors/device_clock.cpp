#include "sensors/device_clock.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace colrio::robot::sensors {
namespace {

std::int64_t to_ns(double seconds) { return std::llround(seconds * 1e9); }

// x mod m in [0, m), for any sign of x (m > 0).
std::int64_t modulo(std::int64_t x, std::int64_t m) {
  const std::int64_t r = x % m;
  return r < 0 ? r + m : r;
}

// Floor division (d > 0): receive - offset is positive for any real clock, but stay right anyway.
std::int64_t floor_div(std::int64_t x, std::int64_t d) {
  const std::int64_t q = x / d;
  return (x % d != 0 && x < 0) ? q - 1 : q;
}

void check_options(const DeviceClockOptions& o) {
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  // A quarter of int64 for the wrap period: unwrapped counts several periods on stay in range.
  if (o.tick_ns <= 0 || o.wrap_ticks < 2 ||
      o.wrap_ticks > static_cast<std::uint64_t>(kMax / 4 / o.tick_ns)) {
    throw std::invalid_argument("DeviceClockOptions: need tick_ns > 0 and wrap_ticks >= 2 with a period that fits in int64 ns");
  }
  if (!(o.window_s > 0.0 && o.window_s <= 3600.0)) {
    throw std::invalid_argument("DeviceClockOptions: window_s must lie in (0, 3600]");
  }
  if (!(o.max_delay_s > 0.0 && o.max_delay_s <= 3600.0) || o.jump_packets < 1) {
    throw std::invalid_argument("DeviceClockOptions: need max_delay_s in (0, 3600] and jump_packets >= 1");
  }
}

}  // namespace

DeviceClock::DeviceClock(DeviceClockOptions options)
    : options_(options), window_ns_(0), max_delay_ns_(0) {
  check_options(options_);
  window_ns_ = to_ns(options_.window_s);
  max_delay_ns_ = to_ns(options_.max_delay_s);
}

bool DeviceClock::settled() const { return !window_.empty() && newest_ns_ - since_ns_ >= window_ns_; }

DeviceClockStats DeviceClock::stats() const {
  DeviceClockStats s = stats_;
  s.offset_ns = offset_ns();
  s.settled = settled();
  return s;
}

// The count on the continuous axis nearest to where the estimate expects it (the receive time
// less the offset); the bare count before the first sample.
std::int64_t DeviceClock::unwrap(std::uint64_t ticks, std::int64_t receive_ns) const {
  const auto wrap = static_cast<std::int64_t>(options_.wrap_ticks);
  const auto count = static_cast<std::int64_t>(ticks % options_.wrap_ticks);
  if (window_.empty()) return count;
  const std::int64_t expected = floor_div(receive_ns - window_.front().second, options_.tick_ns);
  std::int64_t delta = modulo(count - modulo(expected, wrap), wrap);
  if (delta >= wrap - wrap / 2) delta -= wrap;  // into [-wrap/2, wrap/2)
  return expected + delta;
}

std::int64_t DeviceClock::map(std::uint64_t ticks, std::int64_t receive_ns) {
  const std::int64_t device_ns = unwrap(ticks, receive_ns) * options_.tick_ns;
  const std::int64_t offset = receive_ns - device_ns;
  ++stats_.samples;
  if (window_.empty()) {
    restart(receive_ns);
  } else if (offset > window_.front().second + max_delay_ns_) {
    if (late_run_ == 0 || receive_ns != last_late_ns_) ++late_run_;  // one arrival, one count
    last_late_ns_ = receive_ns;
    if (late_run_ < options_.jump_packets) {  // a stray, so far: mapped by the estimate
      ++stats_.strays;
      return device_ns + window_.front().second;
    }
    restart(receive_ns);  // not strays: the device clock stepped back
    ++stats_.clock_steps;
  } else {
    late_run_ = 0;
  }
  newest_ns_ = receive_ns;
  while (!window_.empty() && window_.front().first < receive_ns - window_ns_) window_.pop_front();
  while (!window_.empty() && window_.back().second >= offset) window_.pop_back();
  window_.emplace_back(receive_ns, offset);
  return device_ns + window_.front().second;
}

void DeviceClock::restart(std::int64_t receive_ns) {
  window_.clear();
  since_ns_ = newest_ns_ = receive_ns;
  late_run_ = 0;
}

}  // namespace colrio::robot::sensors
