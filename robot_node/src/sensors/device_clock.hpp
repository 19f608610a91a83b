#pragma once
// A sensor's own clock mapped to the host's: device counter -> host time (ns, CLOCK_REALTIME).
//
// A sample's receive time is a poor stamp: the wire, the USB adapter's latency timer, the kernel
// and a reader busy elsewhere (whole batches read at once) delay it by a varying amount, from
// 0.1 ms to many ms. The delay is never negative, though, so for samples stamped by the device
// the smallest (receive - device) over a window is the offset between the clocks plus the
// smallest delay seen. The minimum over the last window_s seconds follows a slow drift between
// the two crystals (tens of ppm: 40 us over 2 s) and rejects the jitter; host = device + minimum.
// Stamps then keep the device's spacing exactly (while the minimum holds), whatever the delays.
// The smallest delay itself (wire and stack: 0.1 ms or so) remains as a bias.
//
// The counter (tick_ns per count, 0 .. wrap_ticks - 1 then 0 again) is unwrapped onto a
// continuous axis: each count is placed nearest to where the current estimate expects it, so a
// wrap continues and a gap shorter than half the wrap period loses nothing.
//
// A receive time far later than the estimate (more than max_delay_s) is either a stray (a sample
// held up, e.g. by a reader that stalled) or the device clock stepping back (a restart, a time
// synchronisation). Strays are mapped by the estimate, which they leave alone; jump_packets late
// samples in a row, each received at its own time (a stalled reader delivers many at one time:
// that is one arrival), say the clock stepped: the estimate starts again and the step is counted.
// A step forward needs no such test: it lowers (receive - device), which the minimum takes at once.
#include <cstdint>
#include <deque>
#include <utility>

namespace colrio::robot::sensors {

struct DeviceClockOptions {
  std::int64_t tick_ns = 1000;             ///< one count of the device's counter, in ns
  std::uint64_t wrap_ticks = 1ULL << 32;   ///< the counter runs 0 .. wrap_ticks - 1, then 0
  double window_s = 2.0;                   ///< the minimum is taken over this much receive time
  double max_delay_s = 0.5;                ///< later than the estimate by more: a stray or a step
  int jump_packets = 3;                    ///< late arrivals in a row that make a step
};

struct DeviceClockStats {
  std::uint64_t samples = 0;      ///< mapped since the start
  std::int64_t offset_ns = 0;     ///< host - device as currently estimated (0 before a sample)
  std::uint64_t clock_steps = 0;  ///< restarts of the estimate on a step back of the device clock
  std::uint64_t strays = 0;       ///< samples later than max_delay_s, mapped by the estimate
  bool settled = false;           ///< see DeviceClock::settled
};

/// Device counter -> host time, as the comment above describes. Not thread-safe.
class DeviceClock {
 public:
  /// Throws std::invalid_argument for a tick or wrap that is not positive (or whose period does
  /// not fit in int64 ns), a window or max_delay_s outside (0, 3600] s, jump_packets < 1.
  explicit DeviceClock(DeviceClockOptions options = {});

  /// Host time (ns) of the sample the device stamped `ticks` (taken modulo wrap_ticks) and the
  /// host received at `receive_ns` (at the latest: any later stamp only adds to its delay).
  std::int64_t map(std::uint64_t ticks, std::int64_t receive_ns);

  /// The window has been filled once since the start (or a step): the estimate has seen window_s
  /// of samples.
  bool settled() const;
  std::int64_t offset_ns() const { return window_.empty() ? 0 : window_.front().second; }
  std::uint64_t clock_steps() const { return stats_.clock_steps; }
  DeviceClockStats stats() const;
  const DeviceClockOptions& options() const { return options_; }

 private:
  std::int64_t unwrap(std::uint64_t ticks, std::int64_t receive_ns) const;
  void restart(std::int64_t receive_ns);

  DeviceClockOptions options_;
  std::int64_t window_ns_, max_delay_ns_;
  // (receive time, offset) with offsets increasing from front to back: the front is the minimum
  // over the window (the sliding-window minimum's monotone queue).
  std::deque<std::pair<std::int64_t, std::int64_t>> window_;
  std::int64_t since_ns_ = 0, newest_ns_ = 0;  // receive times: first since a restart, newest
  int late_run_ = 0;                           // consecutive late arrivals
  std::int64_t last_late_ns_ = 0;              // receive time of the last late sample
  DeviceClockStats stats_;
};

}  // namespace colrio::robot::sensors
