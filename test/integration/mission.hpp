#pragma once
// A short simulated mission for integration tests: a ugv3_campus slice simulated by colrio_sim,
// and central_server with robot_node processes on it over DDS in a fresh domain.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "process.hpp"

namespace colrio::test {

/// The first `seconds` of ugv3_campus simulated into dir/ugv3_campus; empty on failure (the log
/// is dir/sim.log).
std::string simulate_campus(const std::string& dir, double seconds);

/// Waits for done.json of robots 0..robots-1 under dir/robotN; the keyframes they sent, or -1.
long wait_for_robots(const std::string& dir, int robots);

/// Lines of the server's keyframe journal dir/server/keyframes.csv (one per keyframe taken).
long journal_lines(const std::string& dir);

/// A server's keyframes.csv as it stands.
struct Journal {
  std::map<int, std::vector<long>> indices;     ///< robot -> indices in arrival order
  std::map<int, std::map<long, int>> sessions;  ///< robot -> session -> count
  std::size_t lines = 0;
};
/// Reads the journal at path while it is being written: a last line without its newline is not
/// complete yet and is left for the next read.
Journal read_journal(const std::string& path);

/// Stamp and position of every pose of a TUM file, in file order (empty when it is missing).
struct TumPosition {
  double t, x, y, z;
};
std::vector<TumPosition> read_tum_positions(const std::string& path);

/// central_server (out dir/server) and `robots` robot_node processes (out dir/robotN) on the
/// dataset, in a fresh domain; `server_extra` and `robot_extra` are appended to their arguments.
struct Swarm {
  std::unique_ptr<Process> server;
  std::vector<std::unique_ptr<Process>> robots;

  Swarm(const std::string& dir, const std::string& dataset, int robots, const std::vector<std::string>& server_extra = {},
        const std::vector<std::string>& robot_extra = {});

  /// SIGTERM to the server, then to the robots; empty when each exited with 0, else what failed
  /// with its log.
  std::string stop(const std::string& dir);
  /// SIGKILL to the server, and the same server started again, logging to `log_path`; false when
  /// the killed one did not end.
  bool restart_server(const std::string& log_path);

 private:
  std::vector<std::string> server_args_;
  std::string server_log_;
};

}  // namespace colrio::test
