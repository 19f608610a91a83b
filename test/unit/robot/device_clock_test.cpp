// DeviceClock on a simulated serial sensor: a device counter that drifts against the host's
// clock, bytes delayed on their way by random non-negative amounts, and a reader that is busy
// now and then, so that several samples are read at once and get one read time.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <set>
#include <vector>

#include "sensors/device_clock.hpp"

namespace colrio::robot::sensors {
namespace {

constexpr std::int64_t kHost0 = 1'766'000'000'000'000'000;  // December 2025, ns
constexpr std::int64_t kMs = 1'000'000;

// The delays of the simulated link: 0.1 ms at least (wire and stack), plus an exponential excess
// of 1 ms mean, 5 ms at most. The reader waits for bytes, and after 3 reads in 10 it is busy
// elsewhere for 0 to 15 ms, when up to 6 samples pile up and are read at once.
constexpr std::int64_t kMinDelayNs = 100'000, kMaxDelayNs = 5 * kMs, kBusyNs = 15 * kMs;
constexpr double kMeanExcessNs = 1e6, kBusyChance = 0.3;

struct Sample {
  std::int64_t truth = 0, read = 0, mapped = 0;
  std::uint64_t steps = 0;  // clock_steps() after it was mapped
  bool settled = false;     // settled() after it was mapped
};

struct Simulation {
  std::int64_t period_ns = 2'500'000;  // a 400 Hz IMU
  double drift = 0.0;                  // the device's period is period_ns * (1 + drift) of host time
  std::size_t samples = 8000;
  std::function<std::uint64_t(std::size_t)> ticks;  // the device's count for sample k
  std::size_t stall_at = ~std::size_t{0};           // the reader stalls when this sample arrives
  std::int64_t stall_ns = 0;
};

std::vector<Sample> simulate(DeviceClock& clock, const Simulation& s, unsigned seed) {
  std::mt19937 random(seed);
  std::exponential_distribution<double> excess(1.0 / kMeanExcessNs);
  std::uniform_int_distribution<std::int64_t> busy(0, kBusyNs);
  std::bernoulli_distribution goes_busy(kBusyChance);
  std::vector<Sample> out(s.samples);
  std::vector<std::int64_t> arrival(s.samples);
  for (std::size_t k = 0; k < s.samples; ++k) {
    out[k].truth = kHost0 + std::llround(static_cast<double>(k) * static_cast<double>(s.period_ns) * (1.0 + s.drift));
    const std::int64_t delay = std::min<std::int64_t>(kMinDelayNs + std::llround(excess(random)), kMaxDelayNs);
    arrival[k] = std::max(k == 0 ? 0 : arrival[k - 1], out[k].truth + delay);  // a serial line keeps order
  }
  std::int64_t free_at = 0;
  bool stalled = false;
  for (std::size_t next = 0; next < s.samples;) {
    if (!stalled && next >= s.stall_at) {
      free_at = std::max(free_at, arrival[next]) + s.stall_ns;
      stalled = true;
    }
    const std::int64_t read = std::max(free_at, arrival[next]);
    for (; next < s.samples && arrival[next] <= read; ++next) {
      out[next].read = read;
      out[next].mapped = clock.map(s.ticks(next), read);
      out[next].steps = clock.clock_steps();
      out[next].settled = clock.settled();
    }
    free_at = read + (goes_busy(random) ? busy(random) : 0);
  }
  return out;
}

// How far a settled estimate may be off: the smallest delay stays in it, the drift moves the true
// offset over the window while the minimum holds an older value, and the smallest of the window's
// exponential excesses (some 500 reads right at arrival: ~2 us) is allowed 50 us.
std::int64_t error_bound_ns(const DeviceClockOptions& o, double drift) {
  return kMinDelayNs + std::llround(std::abs(drift) * o.window_s * 1e9) + 50'000;
}

DeviceClockOptions xsens_like() {
  DeviceClockOptions o;
  o.tick_ns = 100'000;  // SampleTimeFine: 1e-4 s
  o.wrap_ticks = 1ULL << 32;
  return o;
}

struct Errors {
  std::int64_t max_abs = 0, max_read_time = 0;
  std::size_t checked = 0;
};

Errors errors_when_settled(const std::vector<Sample>& run, std::size_t from, std::size_t to) {
  Errors e;
  for (std::size_t k = from; k < to; ++k) {
    e.max_read_time = std::max(e.max_read_time, run[k].read - run[k].truth);
    if (!run[k].settled) continue;
    e.max_abs = std::max(e.max_abs, std::abs(run[k].mapped - run[k].truth));
    ++e.checked;
  }
  return e;
}

TEST(DeviceClock, BatchedDelayedSamplesMapToTheirTrueTimesWithTheirOwnSpacing) {
  for (const double drift : {50e-6, -50e-6}) {
    DeviceClock clock(xsens_like());
    Simulation s;
    s.drift = drift;
    const std::uint64_t start = 123'456'789, step = 25;  // 2.5 ms in 1e-4 s counts
    s.ticks = [&](std::size_t k) { return start + step * k; };
    const std::vector<Sample> run = simulate(clock, s, 7);
    const Errors e = errors_when_settled(run, 0, run.size());
    const std::int64_t bound = error_bound_ns(clock.options(), drift);
    std::printf("drift %+.0f ppm: max stamp error %.3f ms over %zu settled samples (read times: up to %.3f ms late)\n",
                drift * 1e6, 1e-6 * static_cast<double>(e.max_abs), e.checked,
                1e-6 * static_cast<double>(e.max_read_time));
    EXPECT_GT(e.checked, run.size() * 3 / 4);
    EXPECT_LE(e.max_abs, bound);
    EXPECT_GT(e.max_read_time, 10 * bound);  // what read-time stamps would have had
    // Spacing: the device's own (2.5 ms exactly) except where the minimum moved, by little.
    std::size_t exact = 0, batched = 0;
    for (std::size_t k = 1; k < run.size(); ++k) {
      const std::int64_t spacing = run[k].mapped - run[k - 1].mapped;
      exact += spacing == static_cast<std::int64_t>(step) * 100'000 ? 1 : 0;
      batched += run[k].read == run[k - 1].read ? 1 : 0;
      if (run[k - 1].settled) {
        EXPECT_LE(std::abs(spacing - s.period_ns), bound) << k;
      }
    }
    EXPECT_GT(batched, run.size() / 4);  // the reader did read many at once
    EXPECT_GT(exact, run.size() * 9 / 10);
    EXPECT_EQ(clock.clock_steps(), 0u);
    EXPECT_TRUE(clock.settled());
    EXPECT_EQ(clock.stats().samples, run.size());
  }
}

TEST(DeviceClock, ACounterWrapContinues) {
  // SampleTimeFine 5 s before it wraps at 2^32, and a counter that wraps every 0.4 s.
  for (const std::uint64_t wrap : {std::uint64_t{1} << 32, std::uint64_t{4000}}) {
    DeviceClockOptions o = xsens_like();
    o.wrap_ticks = wrap;
    DeviceClock clock(o);
    Simulation s;
    s.drift = 50e-6;
    const std::uint64_t start = wrap - 50'000 % wrap;
    s.ticks = [&](std::size_t k) { return (start + 25 * k) % wrap; };
    const std::vector<Sample> run = simulate(clock, s, 11);
    const Errors e = errors_when_settled(run, 0, run.size());
    EXPECT_LE(e.max_abs, error_bound_ns(o, s.drift)) << "wrap " << wrap;
    EXPECT_GT(e.checked, run.size() * 3 / 4);
    for (std::size_t k = 1; k < run.size(); ++k) {
      if (run[k - 1].settled) {
        ASSERT_GT(run[k].mapped, run[k - 1].mapped) << "wrap " << wrap << ", sample " << k;
      }
    }
    EXPECT_EQ(clock.clock_steps(), 0u);
  }
}

TEST(DeviceClock, AClockStepBackRestartsTheEstimate) {
  DeviceClock clock(xsens_like());
  Simulation s;
  s.drift = -50e-6;
  const std::size_t restart_at = 4000;  // after 10 s the device restarts and counts from 0
  s.ticks = [&](std::size_t k) { return k < restart_at ? 5'000'000 + 25 * k : 25 * (k - restart_at); };
  const std::vector<Sample> run = simulate(clock, s, 13);
  const std::int64_t bound = error_bound_ns(clock.options(), s.drift);
  EXPECT_EQ(clock.clock_steps(), 1u);
  EXPECT_LE(errors_when_settled(run, 0, restart_at).max_abs, bound);
  // Until the step is seen, samples are taken for strays and mapped by the old estimate: early by
  // the step, in jump_packets - 1 arrivals (reads) in all.
  const std::int64_t step_ns = 5'000'000LL * 100'000 + 25LL * restart_at * 100'000;
  std::size_t k = restart_at;
  std::set<std::int64_t> stray_reads;
  for (; k < run.size() && run[k].steps == 0; ++k) {
    EXPECT_LE(std::abs(run[k].mapped - run[k].truth + step_ns), bound) << k;
    stray_reads.insert(run[k].read);
  }
  EXPECT_EQ(stray_reads.size(), static_cast<std::size_t>(clock.options().jump_packets - 1));
  ASSERT_LT(k, run.size());
  EXPECT_FALSE(run[k].settled);  // the estimate starts again...
  const Errors after = errors_when_settled(run, k, run.size());
  EXPECT_GT(after.checked, (run.size() - k) / 2);  // ...and settles
  EXPECT_LE(after.max_abs, bound);
}

TEST(DeviceClock, AStalledReaderIsNoClockStep) {
  // The reader stalls for 0.8 s (more than max_delay_s): 320 samples come in one read, all late.
  DeviceClock clock(xsens_like());
  Simulation s;
  s.ticks = [](std::size_t k) { return 25 * k; };
  s.stall_at = 4000;
  s.stall_ns = 800 * kMs;
  const std::vector<Sample> run = simulate(clock, s, 17);
  EXPECT_EQ(clock.clock_steps(), 0u);
  EXPECT_GT(clock.stats().strays, 100u);
  const Errors e = errors_when_settled(run, 0, run.size());
  EXPECT_GT(e.max_read_time, 700 * kMs);
  EXPECT_LE(e.max_abs, error_bound_ns(clock.options(), s.drift));  // the stalled ones too
}

TEST(DeviceClock, AStepForwardIsTakenAtOnce) {
  DeviceClock clock(xsens_like());
  std::int64_t host = kHost0;
  for (std::uint64_t k = 0; k < 100; ++k, host += 10 * kMs) clock.map(100 * k, host + kMs);
  const std::int64_t offset = clock.offset_ns();
  EXPECT_EQ(offset, kHost0 + kMs);
  // The device clock jumps 2 s ahead (a time synchronisation): the next sample sets the offset.
  EXPECT_EQ(clock.map(100 * 100 + 20'000, host + kMs), host + kMs);
  EXPECT_EQ(clock.offset_ns(), offset - 2'000'000'000);
  EXPECT_EQ(clock.clock_steps(), 0u);
}

TEST(DeviceClock, RefusesBadOptions) {
  const auto refused = [](auto change) {
    DeviceClockOptions o;
    change(o);
    try {
      DeviceClock clock(o);
    } catch (const std::invalid_argument&) {
      return true;
    }
    return false;
  };
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.tick_ns = 0; }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.wrap_ticks = 1; }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.tick_ns = 1'000'000'000; o.wrap_ticks = 1ULL << 62; }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.window_s = 0; }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.window_s = std::nan(""); }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.max_delay_s = -1; }));
  EXPECT_TRUE(refused([](DeviceClockOptions& o) { o.jump_packets = 0; }));
  EXPECT_FALSE(refused([](DeviceClockOptions&) {}));
}

}  // namespace
}  // namespace colrio::robot::sensors
