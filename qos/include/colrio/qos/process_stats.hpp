#pragma once
// CPU and memory of this process, for NodeStatus (Linux /proc).
#include <chrono>
#include <cstdint>

namespace colrio::qos {

/// CPU time of this process (all its threads) since it started, in seconds.
double process_cpu_seconds();

class ProcessStats {
 public:
  ProcessStats();
  /// CPU use in percent of one core since the previous call (or construction).
  float cpu_percent();
  /// Resident set size in bytes.
  static std::uint64_t rss_bytes();
  /// Seconds since construction.
  double uptime_s() const;

 private:
  std::chrono::steady_clock::time_point start_, last_wall_;
  double last_cpu_s_ = 0.0;
};

}  // namespace colrio::qos
