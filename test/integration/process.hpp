#pragma once
// Child processes for integration tests: started with their output in a log file, signalled,
// waited for with a timeout, and killed when the test ends whatever happened.
#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include <sys/types.h>

#include "../temp_dir.hpp"

namespace colrio::test {

class Process {
 public:
  Process(const std::vector<std::string>& argv, const std::string& log_path);
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  void signal(int sig) const;
  /// Waits for the process to exit; false on timeout. exit_code is set when it exited normally.
  bool wait(std::chrono::milliseconds timeout, int* exit_code = nullptr);
  bool running();
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
};

/// Polls predicate every 50 ms until it holds or timeout passes.
bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout);

std::string read_file(const std::string& path);

/// A DDS domain id in 10..229 that no concurrently running test holds (reserve_dds_domain).
int random_domain();

}  // namespace colrio::test
