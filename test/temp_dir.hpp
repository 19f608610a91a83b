#pragma once
// Fresh directories under the system's temp directory (TMPDIR, else /tmp) for tests. mkdtemp makes
// each name unique, so tests that run in parallel (ctest -j) never share one.
#include <stdlib.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>

namespace colrio::test {

/// A new directory named `prefix` and six random characters. It stays after the test, so that
/// what a failed mission left can be read.
inline std::string make_temp_dir(const std::string& prefix) {
  std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "XXXXXX")).string();
  if (!::mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed for " + pattern);
  return pattern;
}

/// A new directory for one test, removed with it.
class TempDir {
 public:
  /// `prefix`: the directory's name before mkdtemp's six random characters.
  explicit TempDir(const std::string& prefix) : path_(make_temp_dir(prefix + "_")) {}
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  const std::filesystem::path path_;
};

}  // namespace colrio::test
