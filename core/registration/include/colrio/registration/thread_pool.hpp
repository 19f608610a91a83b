#pragma once
// A persistent pool of worker threads for the registration's parallel loops: threads are created
// once, so a per-iteration parallel pass costs a wake-up, not a thread start. The calling thread
// works too, so a pool of N threads starts N - 1 workers.
//
// parallel_reduce splits [0, n) into chunks whose boundaries do not depend on the thread count
// and combines the chunk results in chunk order, so the result is bit-identical for 1 and N threads.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace colrio::registration {

class ThreadPool {
 public:
  explicit ThreadPool(int num_threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls task(chunk) for every chunk in [0, num_chunks), spread over the threads; returns when
  /// all are done. Not reentrant: one run at a time per pool.
  void run(int num_chunks, const std::function<void(int chunk)>& task);

 private:
  void work();
  void drain();

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* task_ = nullptr;
  int num_chunks_ = 0;
  std::atomic<int> next_chunk_{0};
  int busy_ = 0;                  // workers still inside the current run
  unsigned long generation_ = 0;  // incremented per run, wakes the workers
  bool stop_ = false;
};

/// Chunk size used by parallel_reduce and parallel_for: large enough to amortise the scheduling,
/// small enough to balance two threads on clouds of a few thousand points.
inline constexpr std::size_t kChunkSize = 256;

/// Reduces body(acc, i) over i in [0, n) into per-chunk accumulators (copies of `identity`), then
/// combines them in chunk order with combine(total, chunk_acc). `partials` is reused storage.
template <typename Acc, typename Body, typename Combine>
Acc parallel_reduce(ThreadPool& pool, std::size_t n, const Acc& identity, std::vector<Acc>& partials,
                    const Body& body, const Combine& combine) {
  const int chunks = static_cast<int>((n + kChunkSize - 1) / kChunkSize);
  partials.assign(static_cast<std::size_t>(chunks), identity);
  pool.run(chunks, [&](int c) {
    Acc& acc = partials[static_cast<std::size_t>(c)];
    const std::size_t end = std::min(n, (static_cast<std::size_t>(c) + 1) * kChunkSize);
    for (std::size_t i = static_cast<std::size_t>(c) * kChunkSize; i < end; ++i) body(acc, i);
  });
  Acc total = identity;
  for (const Acc& p : partials) combine(total, p);
  return total;
}

/// Calls body(i) for i in [0, n) in parallel.
template <typename Body>
void parallel_for(ThreadPool& pool, std::size_t n, const Body& body) {
  const int chunks = static_cast<int>((n + kChunkSize - 1) / kChunkSize);
  pool.run(chunks, [&](int c) {
    const std::size_t end = std::min(n, (static_cast<std::size_t>(c) + 1) * kChunkSize);
    for (std::size_t i = static_cast<std::size_t>(c) * kChunkSize; i < end; ++i) body(i);
  });
}

}  // namespace colrio::registration
