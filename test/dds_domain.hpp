#pragma once
// A DDS domain for one test process that no other test process on this host holds: tests run in
// parallel (ctest -j) and two of them in one domain would see each other's samples. Each domain
// of the range has a lock file; the first free one from a random start is locked with flock and
// kept until the process exits (the kernel releases it then, also after a crash).
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <random>
#include <stdexcept>
#include <string>

namespace colrio::test {

/// A domain in 10..229, held by this process for its lifetime.
inline int reserve_dds_domain() {
  constexpr int kFirst = 10, kCount = 220;
  std::random_device device;
  std::mt19937 rng(device() ^ static_cast<unsigned>(::getpid()));
  const int start = static_cast<int>(rng() % kCount);
  for (int i = 0; i < kCount; ++i) {
    const int domain = kFirst + (start + i) % kCount;
    const std::string path = "/tmp/colrio-dds-domain-" + std::to_string(domain) + ".lock";
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) return domain;  // fd stays open: the lock is ours
    ::close(fd);
  }
  throw std::runtime_error("no free DDS domain in 10..229 on this host (lock files /tmp/colrio-dds-domain-*.lock)");
}

}  // namespace colrio::test
