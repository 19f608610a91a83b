#pragma once
// Link impairment inside the DDS stack. This kernel has no netem, so lossy, slow radio links are
// made here: every datagram a participant sends over UDPv4 passes through seeded loss (independent
// and Gilbert-Elliott bursts), a token-bucket rate cap with a bounded queue, and added delay with
// jitter, in that order (as a radio: lost in the air, queued at the interface, then in flight).
// The Fast DDS part (a ChainingTransport over UDPv4) stays in the .cpp; this header is plain C++.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace eprosima::fastdds::rtps {
struct TransportDescriptorInterface;
}  // namespace eprosima::fastdds::rtps

namespace colrio::qos {

/// A bad impairment string or setting; the message names the key and the value.
struct LinkImpairmentError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// How one participant's outgoing datagrams are impaired. The default impairs nothing.
struct LinkImpairment {
  double loss = 0.0;              ///< independent (Bernoulli) loss probability per datagram
  bool bursty = false;            ///< Gilbert-Elliott loss as well (a datagram is lost if either drops it)
  double p_good_to_bad = 0.0;     ///< per datagram, from the good state
  double p_bad_to_good = 1.0;     ///< per datagram, from the bad state: bursts last 1 / p_bad_to_good
  double bad_loss = 1.0;          ///< loss probability in the bad state
  double good_loss = 0.0;         ///< loss probability in the good state
  std::chrono::microseconds delay{0};   ///< added to every datagram that is sent
  std::chrono::microseconds jitter{0};  ///< delay is uniform in delay +- jitter (never below 0)
  double rate_Bps = 0.0;          ///< token-bucket rate in bytes per second, 0 = unlimited
  std::size_t bucket_bytes = 0;   ///< token-bucket depth, 0 = max(1500 B, 20 ms at the rate)
  std::size_t queue_bytes = 256000;  ///< bytes waiting for the rate cap; datagrams beyond are dropped
  std::uint64_t seed = 1;         ///< loss and jitter are a function of the seed and the datagram order
  /// Radio frame size: a datagram of n bytes crosses the air as ceil(n / mtu) frames (IP
  /// fragments) and is lost when any of them is, so the loss models apply per frame. 0 = one frame
  /// per datagram whatever its size (loopback, or a link that fragments nothing).
  std::size_t mtu = 0;

  /// Datagrams are held and sent later by a worker thread (delay, jitter or a rate cap is set).
  bool holds_datagrams() const;
  /// Token-bucket depth in use (bucket_bytes or its default).
  double effective_bucket_bytes() const;
  /// Long-run fraction of frames lost by both loss models together (of datagrams, without mtu).
  double stationary_loss() const;
  /// Frames a datagram of `bytes` takes on the air (1 without mtu).
  std::size_t frames(std::size_t bytes) const;
  /// The compact form, accepted by parse_link_impairment.
  std::string to_string() const;
  /// Throws LinkImpairmentError naming the first setting out of range.
  void validate() const;
};

/// Parses the compact form used by the --link flag: comma-separated key=value pairs, e.g.
/// "loss=0.2,burst=0.05:0.3,delay=20ms,jitter=5ms,rate=200kB/s,seed=7". "" or "none" impairs
/// nothing. Throws LinkImpairmentError naming the bad key or value. Keys:
///   loss=P                  independent loss probability, 0..1
///   burst=P:R[:H[:K]]       Gilbert-Elliott: p(good->bad), p(bad->good), loss in bad (default 1),
///                           loss in good (default 0); netem's gemodel order
///   delay=T, jitter=T       T with a unit: us, ms or s
///   rate=R                  B/s, kB/s, MB/s, bit/s, kbit/s or Mbit/s (k = 1000)
///   queue=N, bucket=N       bytes: B, kB or MB
///   mtu=N                   bytes (B or kB): loss per radio frame of that size, see LinkImpairment::mtu
///   seed=N                  unsigned integer
LinkImpairment parse_link_impairment(const std::string& spec);

/// One line of help for command-line flags.
inline constexpr const char* kLinkImpairmentHelp =
    "impair outgoing UDP datagrams: key=value list of loss=P, burst=P:R[:H[:K]] (Gilbert-Elliott), "
    "delay=20ms, jitter=5ms, rate=200kB/s (or kbit/s, Mbit/s), queue=256kB, bucket=16kB, mtu=1500B (loss per "
    "radio frame), seed=N";

/// Per-frame loss: an independent Bernoulli draw and a two-state Gilbert-Elliott chain, both from
/// one seeded generator that draws the same amount per frame whatever the outcome.
class LossModel {
 public:
  explicit LossModel(const LinkImpairment& config);
  /// True when the next datagram, sent as `frames` frames, is lost: when any frame is. For each
  /// frame the chain decides in its current state, then moves.
  bool drop(std::size_t frames = 1);
  bool bad_state() const { return bad_; }

 private:
  double uniform();  // [0, 1) from the top 53 bits: the same sequence on every standard library
  double loss_, p_good_to_bad_, p_bad_to_good_, bad_loss_, good_loss_;
  bool bursty_;
  std::mt19937_64 rng_;
  bool bad_ = false;
};

/// A token bucket in front of a FIFO queue, computed in virtual time: for each datagram, when it
/// leaves. Datagrams up to the bucket depth leave at once when tokens allow; larger ones wait
/// until the bucket has refilled their size, so the long-run rate never exceeds the cap.
class TokenBucket {
 public:
  using Clock = std::chrono::steady_clock;
  TokenBucket(double bytes_per_second, double bucket_bytes);
  /// When a datagram of `bytes` arriving at `arrival` would leave, after every one before it.
  Clock::time_point departure(Clock::time_point arrival, std::size_t bytes) const;
  /// Accepts that datagram: returns its departure and queues it until then.
  Clock::time_point depart(Clock::time_point arrival, std::size_t bytes);
  /// Bytes accepted that have not left by `now` (what the bounded queue holds).
  std::size_t queued_bytes(Clock::time_point now);

 private:
  double tokens_at(Clock::time_point t) const;  // t at or after last_
  Clock::duration wait_for(double tokens, std::size_t bytes) const;

  double rate_, depth_;
  double tokens_ = 0.0;       // tokens at last_
  Clock::time_point last_{};  // departure of the last datagram
  bool started_ = false;
  std::deque<std::pair<Clock::time_point, std::size_t>> waiting_;
  std::size_t waiting_bytes_ = 0;
};

/// Counters of one impaired link. Datagrams to several destinations in one send count once.
struct LinkCounters {
  std::uint64_t sent = 0;               ///< datagrams handed to the UDP transport
  std::uint64_t bytes_sent = 0;
  std::uint64_t dropped_loss = 0;       ///< lost by the loss models
  std::uint64_t dropped_queue = 0;      ///< did not fit in the rate cap's queue
  std::uint64_t delayed = 0;            ///< held back (delay, jitter or rate cap) before sending
  std::uint64_t discarded_at_stop = 0;  ///< still held when the link stopped
};

/// The impairment of one participant: decides each datagram's fate and runs a worker thread that
/// sends held datagrams at their release time, earliest first (equal times in arrival order).
/// Without jitter datagrams keep their order; with jitter a datagram may overtake an earlier one,
/// as on a real multi-path link (netem reorders the same way). Thread-safe.
class ImpairedLink {
 public:
  using Clock = std::chrono::steady_clock;
  using Transmit = std::function<void()>;
  enum class Fate { kDrop, kSendNow, kHold };
  struct Decision {
    Fate fate;
    Clock::time_point release;  ///< for kHold
  };

  explicit ImpairedLink(const LinkImpairment& config);  ///< validates; throws LinkImpairmentError
  ~ImpairedLink();
  ImpairedLink(const ImpairedLink&) = delete;
  ImpairedLink& operator=(const ImpairedLink&) = delete;

  /// Loss, then the rate cap's queue, then delay: the fate of one datagram of `bytes`. After
  /// stop(), every datagram is kSendNow.
  Decision decide(std::size_t bytes, Clock::time_point now = Clock::now());
  /// Runs `transmit` on the worker thread at `release` (or discards it if the link has stopped).
  void hold(Clock::time_point release, std::size_t bytes, Transmit transmit);
  /// Records a datagram sent straight away by the caller.
  void count_sent(std::size_t bytes);
  /// Stops and joins the worker, discarding what it holds. Must happen before the transport's
  /// send resources are destroyed (the held datagrams point at them). Idempotent.
  void stop();

  LinkCounters counters() const;
  const LinkImpairment& config() const { return config_; }

 private:
  struct Held {
    Clock::time_point release;
    std::uint64_t order;
    std::size_t bytes;
    Transmit transmit;
  };
  static bool released_later(const Held& a, const Held& b);  // heap order
  void run();

  const LinkImpairment config_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  LossModel loss_;
  TokenBucket bucket_;
  std::mt19937_64 jitter_rng_;
  std::vector<Held> heap_;  // min-heap on (release, order)
  std::uint64_t next_order_ = 0;
  bool stopped_ = false;
  LinkCounters counters_;
  std::thread worker_;
};

/// A Fast DDS transport descriptor that impairs everything `low_level` (a UDPv4 descriptor) sends
/// through `link`; received datagrams pass untouched. Create one link per participant.
std::shared_ptr<eprosima::fastdds::rtps::TransportDescriptorInterface> impaired_transport(
    std::shared_ptr<eprosima::fastdds::rtps::TransportDescriptorInterface> low_level,
    std::shared_ptr<ImpairedLink> link);

}  // namespace colrio::qos
