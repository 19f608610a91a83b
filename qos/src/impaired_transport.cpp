#include "colrio/qos/impaired_transport.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>

// ChainingTransport.h first: the locator headers cannot be included on their own in Fast DDS 2.9.
#include <fastdds/rtps/transport/ChainingTransport.h>
#include <fastdds/rtps/network/SenderResource.h>
#include <fastdds/rtps/transport/ChainingTransportDescriptor.h>
#include <fastdds/rtps/transport/TransportReceiverInterface.h>
#include <fastrtps/utils/IPLocator.h>

namespace colrio::qos {

// ---------------------------------------------------------------------------------------------
// Configuration and its compact form

namespace {

constexpr const char* kKeys = "loss, burst, delay, jitter, rate, queue, bucket, mtu, seed";

[[noreturn]] void fail(const std::string& spec, const std::string& key, const std::string& problem) {
  throw LinkImpairmentError("link impairment \"" + spec + "\": key '" + key + "': " + problem);
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string::npos) return "";
  return s.substr(first, s.find_last_not_of(" \t") - first + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const auto end = s.find(sep, start);
    parts.push_back(s.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) return parts;
    start = end + 1;
  }
}

// A finite number at the start of text; the rest (the unit) goes to `unit`.
bool leading_number(const std::string& text, double& value, std::string& unit) {
  if (text.empty() || std::isspace(static_cast<unsigned char>(text.front()))) return false;
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || !std::isfinite(value)) return false;
  unit = trim(std::string(end));
  return true;
}

double probability(const std::string& spec, const std::string& key, const std::string& text) {
  double value = 0.0;
  std::string rest;
  if (!leading_number(text, value, rest) || !rest.empty() || value < 0.0 || value > 1.0)
    fail(spec, key, "'" + text + "' is not a probability in [0, 1]");
  return value;
}

// `units` maps a unit to its factor; the error lists them.
double with_unit(const std::string& spec, const std::string& key, const std::string& text,
                 const std::vector<std::pair<std::string, double>>& units, const char* what) {
  double value = 0.0;
  std::string unit;
  std::string names;
  for (const auto& [name, factor] : units) names += (names.empty() ? "" : ", ") + name;
  if (!leading_number(text, value, unit))
    fail(spec, key, "'" + text + "' is not a " + what + " (a number and one of " + names + ")");
  if (value < 0.0) fail(spec, key, "'" + text + "' is negative");
  for (const auto& [name, factor] : units)
    if (unit == name) return value * factor;
  fail(spec, key, "'" + text + "' has " + (unit.empty() ? std::string("no unit") : "unit '" + unit + "'") +
                      " (expected one of " + names + ")");
}

std::chrono::microseconds duration(const std::string& spec, const std::string& key, const std::string& text) {
  const double us = with_unit(spec, key, text, {{"us", 1.0}, {"ms", 1e3}, {"s", 1e6}}, "duration");
  if (us > 3.6e9) fail(spec, key, "'" + text + "' is longer than an hour");
  return std::chrono::microseconds(static_cast<std::int64_t>(std::llround(us)));
}

// The shortest form that reads back as the same double ("0.2", not "0.20000000000000001").
std::string format_number(double value) {
  char buffer[32];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
    if (std::strtod(buffer, nullptr) == value) break;
  }
  return buffer;
}

std::string format_duration(std::chrono::microseconds d) {
  if (d.count() % 1000 == 0) return std::to_string(d.count() / 1000) + "ms";
  return std::to_string(d.count()) + "us";
}

}  // namespace

bool LinkImpairment::holds_datagrams() const {
  return delay.count() > 0 || jitter.count() > 0 || rate_Bps > 0.0;
}

double LinkImpairment::effective_bucket_bytes() const {
  if (bucket_bytes > 0) return static_cast<double>(bucket_bytes);
  return std::max(1500.0, rate_Bps * 0.020);  // one Ethernet frame, or 20 ms at the rate
}

double LinkImpairment::stationary_loss() const {
  double bursty_loss = 0.0;
  if (bursty) {
    const double total = p_good_to_bad + p_bad_to_good;
    const double in_bad = total > 0.0 ? p_good_to_bad / total : 0.0;
    bursty_loss = in_bad * bad_loss + (1.0 - in_bad) * good_loss;
  }
  return 1.0 - (1.0 - loss) * (1.0 - bursty_loss);
}

std::size_t LinkImpairment::frames(std::size_t bytes) const {
  return mtu == 0 ? 1 : std::max<std::size_t>(1, (bytes + mtu - 1) / mtu);
}

std::string LinkImpairment::to_string() const {
  std::vector<std::string> items;
  if (loss > 0.0) items.push_back("loss=" + format_number(loss));
  if (bursty)
    items.push_back("burst=" + format_number(p_good_to_bad) + ":" + format_number(p_bad_to_good) + ":" +
                    format_number(bad_loss) + ":" + format_number(good_loss));
  if (delay.count() > 0) items.push_back("delay=" + format_duration(delay));
  if (jitter.count() > 0) items.push_back("jitter=" + format_duration(jitter));
  if (rate_Bps > 0.0) items.push_back("rate=" + format_number(rate_Bps) + "B/s");
  if (bucket_bytes > 0) items.push_back("bucket=" + std::to_string(bucket_bytes) + "B");
  if (queue_bytes != LinkImpairment{}.queue_bytes) items.push_back("queue=" + std::to_string(queue_bytes) + "B");
  if (mtu > 0) items.push_back("mtu=" + std::to_string(mtu) + "B");
  if (seed != LinkImpairment{}.seed) items.push_back("seed=" + std::to_string(seed));
  if (items.empty()) return "none";
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : ",") + item;
  return out;
}

void LinkImpairment::validate() const {
  const std::string spec = to_string();
  auto check_probability = [&](const char* key, double p) {
    if (!(p >= 0.0 && p <= 1.0)) fail(spec, key, format_number(p) + " is not a probability in [0, 1]");
  };
  check_probability("loss", loss);
  if (bursty) {
    check_probability("burst", p_good_to_bad);
    check_probability("burst", p_bad_to_good);
    check_probability("burst", bad_loss);
    check_probability("burst", good_loss);
    if (p_bad_to_good <= 0.0) fail(spec, "burst", "p(bad->good) must be above 0 or the link never recovers");
  }
  if (delay.count() < 0) fail(spec, "delay", "must not be negative");
  if (jitter.count() < 0) fail(spec, "jitter", "must not be negative");
  if (!(std::isfinite(rate_Bps) && rate_Bps >= 0.0)) fail(spec, "rate", "must be a non-negative byte rate");
  // IPv4 requires every link to carry 68-byte datagrams unfragmented.
  if (mtu != 0 && mtu < 68) fail(spec, "mtu", std::to_string(mtu) + " bytes is below IPv4's minimum of 68");
}

LinkImpairment parse_link_impairment(const std::string& spec) {
  LinkImpairment out;
  const std::string text = trim(spec);
  if (text.empty() || text == "none") return out;
  std::set<std::string> seen;
  for (const std::string& raw : split(text, ',')) {
    const std::string item = trim(raw);
    const auto equals = item.find('=');
    if (item.empty()) fail(spec, "", "empty item (expected key=value pairs separated by commas)");
    if (equals == std::string::npos) fail(spec, item, "has no value (expected key=value)");
    const std::string key = trim(item.substr(0, equals));
    const std::string value = trim(item.substr(equals + 1));
    if (value.empty()) fail(spec, key, "has an empty value");
    if (!seen.insert(key).second) fail(spec, key, "is given twice");

    if (key == "loss") {
      out.loss = probability(spec, key, value);
    } else if (key == "burst") {
      const auto fields = split(value, ':');
      if (fields.size() < 2 || fields.size() > 4)
        fail(spec, key, "'" + value + "' is not P:R[:H[:K]] (p(good->bad), p(bad->good), loss in bad, loss in good)");
      out.bursty = true;
      out.p_good_to_bad = probability(spec, key, trim(fields[0]));
      out.p_bad_to_good = probability(spec, key, trim(fields[1]));
      if (fields.size() > 2) out.bad_loss = probability(spec, key, trim(fields[2]));
      if (fields.size() > 3) out.good_loss = probability(spec, key, trim(fields[3]));
      if (out.p_bad_to_good <= 0.0) fail(spec, key, "p(bad->good) must be above 0 or the link never recovers");
    } else if (key == "delay") {
      out.delay = duration(spec, key, value);
    } else if (key == "jitter") {
      out.jitter = duration(spec, key, value);
    } else if (key == "rate") {
      out.rate_Bps = with_unit(spec, key, value,
                               {{"B/s", 1.0}, {"kB/s", 1e3}, {"MB/s", 1e6}, {"bit/s", 1.0 / 8.0},
                                {"kbit/s", 1e3 / 8.0}, {"Mbit/s", 1e6 / 8.0}},
                               "byte rate");
    } else if (key == "queue" || key == "bucket" || key == "mtu") {
      const double bytes = with_unit(spec, key, value, {{"B", 1.0}, {"kB", 1e3}, {"MB", 1e6}}, "size");
      if (bytes > 1e10) fail(spec, key, "'" + value + "' is larger than 10 GB");
      const auto n = static_cast<std::size_t>(std::llround(bytes));
      if (key == "mtu") {
        if (n < 68) fail(spec, key, "'" + value + "' is below IPv4's minimum of 68 bytes");
        out.mtu = n;
      } else {
        (key == "queue" ? out.queue_bytes : out.bucket_bytes) = n;
      }
    } else if (key == "seed") {
      char* end = nullptr;
      errno = 0;
      const unsigned long long seed = std::strtoull(value.c_str(), &end, 10);
      if (value.front() == '-' || value.front() == '+' || *end != '\0' || errno == ERANGE)
        fail(spec, key, "'" + value + "' is not an unsigned integer");
      out.seed = seed;
    } else {
      fail(spec, key, std::string("unknown key (expected ") + kKeys + ")");
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Loss and rate models

LossModel::LossModel(const LinkImpairment& config)
    : loss_(config.loss),
      p_good_to_bad_(config.p_good_to_bad),
      p_bad_to_good_(config.p_bad_to_good),
      bad_loss_(config.bad_loss),
      good_loss_(config.good_loss),
      bursty_(config.bursty),
      rng_(config.seed) {}

double LossModel::uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }

bool LossModel::drop(std::size_t frames) {
  bool lost = false;
  for (std::size_t f = 0; f < frames; ++f) {
    // Three draws per frame whatever happens, so one setting never shifts another's sequence.
    const double independent = uniform(), in_state = uniform(), move = uniform();
    lost = (independent < loss_) || lost;
    if (bursty_) {
      lost = (in_state < (bad_ ? bad_loss_ : good_loss_)) || lost;
      bad_ = bad_ ? !(move < p_bad_to_good_) : (move < p_good_to_bad_);
    }
  }
  return lost;
}

TokenBucket::TokenBucket(double bytes_per_second, double bucket_bytes)
    : rate_(bytes_per_second), depth_(bucket_bytes) {}

// Tokens are known at the last departure. A datagram starts when it arrives and the one before it
// has left, and leaves once the bucket holds its size; one larger than the bucket waits until its
// whole size has accumulated, which keeps the long-run rate at the cap.
TokenBucket::Clock::time_point TokenBucket::departure(Clock::time_point arrival, std::size_t bytes) const {
  if (!started_) return arrival + wait_for(depth_, bytes);
  const Clock::time_point start = std::max(arrival, last_);
  return start + wait_for(tokens_at(start), bytes);
}

TokenBucket::Clock::time_point TokenBucket::depart(Clock::time_point arrival, std::size_t bytes) {
  if (!started_) {
    started_ = true;
    tokens_ = depth_;
    last_ = arrival;
  }
  const Clock::time_point start = std::max(arrival, last_);
  const double tokens = tokens_at(start);
  const Clock::time_point leave = start + wait_for(tokens, bytes);
  tokens_ = std::max(0.0, tokens - static_cast<double>(bytes));
  last_ = leave;
  waiting_.emplace_back(leave, bytes);
  waiting_bytes_ += bytes;
  return leave;
}

double TokenBucket::tokens_at(Clock::time_point t) const {
  return std::min(depth_, tokens_ + rate_ * std::chrono::duration<double>(t - last_).count());
}

TokenBucket::Clock::duration TokenBucket::wait_for(double tokens, std::size_t bytes) const {
  const double missing = static_cast<double>(bytes) - tokens;
  if (missing <= 0.0) return Clock::duration::zero();
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(missing / rate_));
}

std::size_t TokenBucket::queued_bytes(Clock::time_point now) {
  while (!waiting_.empty() && waiting_.front().first <= now) {
    waiting_bytes_ -= waiting_.front().second;
    waiting_.pop_front();
  }
  return waiting_bytes_;
}

// ---------------------------------------------------------------------------------------------
// The link: decisions, held datagrams and the worker thread

// Earliest release on top of the heap; equal release times in arrival order.
bool ImpairedLink::released_later(const Held& a, const Held& b) {
  return a.release != b.release ? a.release > b.release : a.order > b.order;
}

namespace {
const LinkImpairment& validated(const LinkImpairment& config) {
  config.validate();
  return config;
}
}  // namespace

ImpairedLink::ImpairedLink(const LinkImpairment& config)
    : config_(validated(config)),
      loss_(config),
      bucket_(config.rate_Bps, config.effective_bucket_bytes()),
      jitter_rng_(config.seed ^ 0x9e3779b97f4a7c15ULL) {
  if (config_.holds_datagrams()) worker_ = std::thread([this] { run(); });
}

ImpairedLink::~ImpairedLink() { stop(); }

ImpairedLink::Decision ImpairedLink::decide(std::size_t bytes, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (stopped_ || !config_.holds_datagrams()) {
    if (!stopped_ && loss_.drop(config_.frames(bytes))) {
      ++counters_.dropped_loss;
      return {Fate::kDrop, now};
    }
    return {Fate::kSendNow, now};
  }
  if (loss_.drop(config_.frames(bytes))) {
    ++counters_.dropped_loss;
    return {Fate::kDrop, now};
  }
  Clock::time_point release = now;
  if (config_.rate_Bps > 0.0) {
    if (bucket_.queued_bytes(now) + bytes > config_.queue_bytes) {
      // Drop only what would have to wait: a datagram the bucket lets through needs no queue.
      if (bucket_.departure(now, bytes) > now) {
        ++counters_.dropped_queue;
        return {Fate::kDrop, now};
      }
    }
    release = bucket_.depart(now, bytes);
  }
  auto delay = std::chrono::duration_cast<Clock::duration>(config_.delay);
  if (config_.jitter.count() > 0) {
    const double u = static_cast<double>(jitter_rng_() >> 11) * 0x1.0p-53;  // [0, 1)
    delay += std::chrono::duration_cast<Clock::duration>(config_.jitter * (2.0 * u - 1.0));
    delay = std::max(delay, Clock::duration::zero());
  }
  // Every datagram goes through the worker, even one due now, so none overtakes a held one.
  return {Fate::kHold, release + delay};
}

void ImpairedLink::hold(Clock::time_point release, std::size_t bytes, Transmit transmit) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopped_) {
      ++counters_.discarded_at_stop;
      return;
    }
    if (release > Clock::now()) ++counters_.delayed;
    heap_.push_back({release, next_order_++, bytes, std::move(transmit)});
    std::push_heap(heap_.begin(), heap_.end(), released_later);
  }
  wake_.notify_one();
}

void ImpairedLink::count_sent(std::size_t bytes) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++counters_.sent;
  counters_.bytes_sent += bytes;
}

void ImpairedLink::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopped_) {
    if (heap_.empty()) {
      wake_.wait(lock);
      continue;
    }
    if (Clock::now() < heap_.front().release) {
      wake_.wait_until(lock, heap_.front().release);
      continue;
    }
    std::pop_heap(heap_.begin(), heap_.end(), released_later);
    Held next = std::move(heap_.back());
    heap_.pop_back();
    ++counters_.sent;
    counters_.bytes_sent += next.bytes;
    lock.unlock();  // never send under the lock: decide() runs on the DDS threads
    next.transmit();
    lock.lock();
  }
}

void ImpairedLink::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!stopped_) {
      stopped_ = true;
      counters_.discarded_at_stop += heap_.size();
      heap_.clear();
    }
  }
  wake_.notify_all();
  if (worker_.joinable() && worker_.get_id() != std::this_thread::get_id()) worker_.join();
}

LinkCounters ImpairedLink::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

// ---------------------------------------------------------------------------------------------
// The Fast DDS transport

namespace {

namespace rtps = eprosima::fastdds::rtps;
namespace frtps = eprosima::fastrtps::rtps;

// Destinations copied out of Fast DDS's iterators, which live only as long as the send call.
class LocatorVectorIterator final : public rtps::LocatorsIterator {
 public:
  explicit LocatorVectorIterator(std::vector<rtps::Locator>::const_iterator it) : it_(it) {}
  LocatorsIterator& operator++() override {
    ++it_;
    return *this;
  }
  bool operator==(const LocatorsIterator& other) const override {
    return it_ == static_cast<const LocatorVectorIterator&>(other).it_;
  }
  bool operator!=(const LocatorsIterator& other) const override { return !(*this == other); }
  const rtps::Locator& operator*() const override { return *it_; }

 private:
  std::vector<rtps::Locator>::const_iterator it_;
};

bool send_to(frtps::SenderResource* low, const frtps::octet* data, std::uint32_t size,
             const std::vector<rtps::Locator>& destinations, std::chrono::steady_clock::time_point timeout) {
  LocatorVectorIterator first(destinations.begin()), last(destinations.end());
  return low->send(data, size, &first, &last, timeout);
}

class ImpairedTransportDescriptor final : public rtps::ChainingTransportDescriptor {
 public:
  ImpairedTransportDescriptor(std::shared_ptr<rtps::TransportDescriptorInterface> low_level,
                              std::shared_ptr<ImpairedLink> link_in)
      : ChainingTransportDescriptor(std::move(low_level)), link(std::move(link_in)) {}
  rtps::TransportInterface* create_transport() const override;

  std::shared_ptr<ImpairedLink> link;
};

class ImpairedTransport final : public rtps::ChainingTransport {
 public:
  explicit ImpairedTransport(const ImpairedTransportDescriptor& descriptor)
      : ChainingTransport(descriptor), configuration_(descriptor), link_(descriptor.link) {}

  // The participant destroys its send resources before its transports; shutdown() (called first,
  // from RTPSParticipantImpl::disable) has stopped the worker by then. This is the fallback.
  ~ImpairedTransport() override {
    if (initialised_) link_->stop();
  }

  bool init(const frtps::PropertyPolicy* properties) override {
    initialised_ = ChainingTransport::init(properties);
    return initialised_;
  }

  rtps::TransportDescriptorInterface* get_configuration() override { return &configuration_; }

  // ChainingTransport does not forward shutdown() to the transport below; this does.
  void shutdown() override {
    link_->stop();
    low_level_transport_->shutdown();
  }

  // Opening a channel registers the locator in UDPv4's statistics, which its sends update: the
  // worker's sends and these must not overlap (Fast DDS serialises its own under a participant lock).
  bool OpenOutputChannel(rtps::SendResourceList& list, const frtps::Locator_t& locator) override {
    std::lock_guard<std::mutex> lock(send_mutex_);
    return ChainingTransport::OpenOutputChannel(list, locator);
  }

  bool send(frtps::SenderResource* low, const frtps::octet* buffer, std::uint32_t size,
            frtps::LocatorsIterator* begin, frtps::LocatorsIterator* end,
            const std::chrono::steady_clock::time_point& timeout) override {
    std::vector<rtps::Locator> destinations;
    for (auto& it = *begin; it != *end; ++it) destinations.push_back(*it);
    // Fast DDS offers every datagram to every send resource; the ones that would send nothing
    // must not count as datagrams nor draw from the loss models.
    if (!transmits(low, destinations)) return forward(low, buffer, size, destinations, timeout);

    const auto decision = link_->decide(size);
    switch (decision.fate) {
      case ImpairedLink::Fate::kDrop:
        return true;  // lost on the way: the sender cannot tell
      case ImpairedLink::Fate::kSendNow: {
        const bool sent = forward(low, buffer, size, destinations, timeout);
        link_->count_sent(size);
        return sent;
      }
      case ImpairedLink::Fate::kHold:
        break;
    }
    // The worker runs this before the transport goes (shutdown() stops it) or never.
    link_->hold(decision.release, size,
                [this, low, bytes = std::vector<frtps::octet>(buffer, buffer + size),
                 destinations = std::move(destinations)] {
                  forward(low, bytes.data(), static_cast<std::uint32_t>(bytes.size()), destinations,
                          std::chrono::steady_clock::now() + std::chrono::milliseconds(100));
                });
    return true;
  }

  void receive(rtps::TransportReceiverInterface* next, const frtps::octet* buffer, std::uint32_t size,
               const frtps::Locator_t& local, const frtps::Locator_t& remote) override {
    next->OnDataReceived(buffer, size, local, remote);
  }

 private:
  bool forward(frtps::SenderResource* low, const frtps::octet* data, std::uint32_t size,
               const std::vector<rtps::Locator>& destinations, std::chrono::steady_clock::time_point timeout) {
    std::lock_guard<std::mutex> lock(send_mutex_);
    return send_to(low, data, size, destinations, timeout);
  }

  // UDPv4 (no interface whitelist, as in colrio_profiles.xml) opens one socket bound to the any
  // address that sends everything, plus one per other interface that sends multicast only.
  bool transmits(frtps::SenderResource* low, const std::vector<rtps::Locator>& destinations) {
    bool multicast_only = false;
    {
      std::lock_guard<std::mutex> lock(resources_mutex_);
      auto [it, fresh] = multicast_only_.try_emplace(low, false);
      if (fresh) {
        frtps::LocatorList_t bound;
        low->add_locators_to_list(bound);
        it->second = !bound.empty() && !frtps::IPLocator::isAny(*bound.begin());
      }
      multicast_only = it->second;
    }
    return std::any_of(destinations.begin(), destinations.end(), [&](const rtps::Locator& locator) {
      return IsLocatorSupported(locator) && (!multicast_only || frtps::IPLocator::isMulticast(locator));
    });
  }

  ImpairedTransportDescriptor configuration_;
  std::shared_ptr<ImpairedLink> link_;
  bool initialised_ = false;
  std::mutex send_mutex_;       // one send into UDPv4 at a time, and none while a channel opens
  std::mutex resources_mutex_;  // guards multicast_only_
  std::map<const frtps::SenderResource*, bool> multicast_only_;
};

rtps::TransportInterface* ImpairedTransportDescriptor::create_transport() const {
  return new ImpairedTransport(*this);
}

}  // namespace

std::shared_ptr<rtps::TransportDescriptorInterface> impaired_transport(
    std::shared_ptr<rtps::TransportDescriptorInterface> low_level, std::shared_ptr<ImpairedLink> link) {
  if (!low_level || !link) throw LinkImpairmentError("impaired_transport needs a transport descriptor and a link");
  return std::make_shared<ImpairedTransportDescriptor>(std::move(low_level), std::move(link));
}

}  // namespace colrio::qos
