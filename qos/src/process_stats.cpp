#include "colrio/qos/process_stats.hpp"

#include <ctime>
#include <fstream>

#include <unistd.h>

namespace colrio::qos {

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

ProcessStats::ProcessStats()
    : start_(std::chrono::steady_clock::now()), last_wall_(start_), last_cpu_s_(process_cpu_seconds()) {}

float ProcessStats::cpu_percent() {
  const auto now = std::chrono::steady_clock::now();
  const double cpu = process_cpu_seconds();
  const double wall = std::chrono::duration<double>(now - last_wall_).count();
  const double percent = wall > 0.0 ? 100.0 * (cpu - last_cpu_s_) / wall : 0.0;
  last_wall_ = now;
  last_cpu_s_ = cpu;
  return static_cast<float>(percent);
}

std::uint64_t ProcessStats::rss_bytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

double ProcessStats::uptime_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

}  // namespace colrio::qos
