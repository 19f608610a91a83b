#pragma once
// Serialized bytes and samples sent and received per topic, counted by the typed endpoints and
// published in NodeStatus. Counters are created on first use and live as long as the Traffic.
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace colrio::qos {

struct TopicCounter {
  std::atomic<std::uint64_t> bytes_sent{0}, samples_sent{0};
  std::atomic<std::uint64_t> bytes_received{0}, samples_received{0};

  void sent(std::uint64_t bytes) {
    bytes_sent += bytes;
    ++samples_sent;
  }
  void received(std::uint64_t bytes) {
    bytes_received += bytes;
    ++samples_received;
  }
};

struct TopicTrafficSnapshot {
  std::string topic;
  std::uint64_t bytes_sent = 0, samples_sent = 0, bytes_received = 0, samples_received = 0;
};

class Traffic {
 public:
  /// The counter for a topic (stable address).
  TopicCounter& topic(const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& slot = counters_[name];
    if (!slot) slot = std::make_unique<TopicCounter>();
    return *slot;
  }

  std::vector<TopicTrafficSnapshot> snapshot() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<TopicTrafficSnapshot> out;
    for (const auto& [name, c] : counters_)
      out.push_back({name, c->bytes_sent.load(), c->samples_sent.load(), c->bytes_received.load(),
                     c->samples_received.load()});
    return out;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::unique_ptr<TopicCounter>> counters_;
};

}  // namespace colrio::qos
