#pragma once
// colrio_bench sub-commands register themselves here. Each one parses its own arguments, prints
// exactly one JSON object on stdout (progress and logs go to stderr) and returns an exit code.
#include <exception>
#include <algorithm>
#include <chrono>
#include <ctime>
#include <functional>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace colrio::bench {

using Clock = std::chrono::steady_clock;

/// Milliseconds of wall time since t0.
/// CPU time of the whole process (all threads, a solver's helper threads included), in seconds:
/// on a machine shared with other jobs far less inflated than wall time, and for one thread what
/// the wall time would be when idle.
inline double process_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// Nearest-rank quantile (q in [0, 1]); 0 for no samples.
inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

/// Median, the mean of the two middle samples for an even count; 0 for no samples.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}


using Command = std::function<int(int argc, char** argv)>;

struct CommandInfo {
  std::string summary;
  Command run;
};

std::map<std::string, CommandInfo>& commands();

/// The end of every sub-command, after its flags are parsed: runs `measure` and prints the JSON
/// object it returns as one line on stdout (exit code 0), or, if it throws, "colrio_bench NAME:
/// what" on stderr and nothing on stdout (exit code 1).
inline int run_and_print(const std::string& name, const std::function<nlohmann::json()>& measure) {
  try {
    const nlohmann::json out = measure();
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "colrio_bench " << name << ": " << e.what() << std::endl;
    return 1;
  }
}

struct Registrar {
  Registrar(const std::string& name, const std::string& summary, Command run) {
    commands()[name] = {summary, std::move(run)};
  }
};

}  // namespace colrio::bench

#define COLRIO_BENCH_CONCAT_(a, b) a##b
#define COLRIO_BENCH_CONCAT(a, b) COLRIO_BENCH_CONCAT_(a, b)
/// COLRIO_BENCH_COMMAND("gicp", "one line of help", run_gicp) at namespace scope in a .cpp.
#define COLRIO_BENCH_COMMAND(name, summary, fn) \
  static ::colrio::bench::Registrar COLRIO_BENCH_CONCAT(colrio_bench_registrar_, __LINE__)(name, summary, fn)
