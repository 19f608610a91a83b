// The link-impairment layer: its loss and rate models on their own, its flag syntax, its worker
// thread, and real DDS traffic through it (two participants in one process, intraprocess delivery
// off so that every sample crosses the UDP transport).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <thread>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastrtps/xmlparser/XMLProfileManager.h>

#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/msgs/NodeStatusPubSubTypes.h>
#include <colrio/qos/endpoint.hpp>
#include <colrio/qos/impaired_transport.hpp>
#include <colrio/qos/participant.hpp>

#include "../../dds_domain.hpp"

namespace fdds = eprosima::fastdds::dds;
using namespace colrio::qos;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {

LinkImpairment impairment(const std::string& spec) { return parse_link_impairment(spec); }

// Four standard deviations of a binomial fraction: generous enough never to flake, tight enough
// to catch a wrong model.
double binomial_tolerance(double p, double n) { return 4.0 * std::sqrt(p * (1.0 - p) / n); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Loss models

TEST(LinkLoss, IndependentLossRateWithinBinomialTolerance) {
  LossModel model(impairment("loss=0.2,seed=7"));
  const int n = 20000;
  int lost = 0;
  for (int i = 0; i < n; ++i) lost += model.drop() ? 1 : 0;
  EXPECT_NEAR(lost / double(n), 0.2, binomial_tolerance(0.2, n));
}

TEST(LinkLoss, SameSeedSameLossesOtherSeedOthers) {
  LossModel a(impairment("loss=0.3,seed=5")), b(impairment("loss=0.3,seed=5")), c(impairment("loss=0.3,seed=6"));
  int same_ab = 0, same_ac = 0;
  for (int i = 0; i < 1000; ++i) {
    const bool da = a.drop(), db = b.drop(), dc = c.drop();
    same_ab += da == db;
    same_ac += da == dc;
  }
  EXPECT_EQ(same_ab, 1000);
  EXPECT_LT(same_ac, 1000);
}

TEST(LinkLoss, GilbertElliottStationaryRateAndMeanBurstLength) {
  const double p = 0.05, r = 0.3;  // good->bad, bad->good; every datagram in the bad state lost
  LossModel model(impairment("burst=0.05:0.3,seed=3"));
  const int n = 200000;
  int lost = 0, bursts = 0;
  bool previous = false;
  for (int i = 0; i < n; ++i) {
    const bool drop = model.drop();
    lost += drop;
    bursts += drop && !previous;
    previous = drop;
  }
  // Stationary loss = p / (p + r). Successive datagrams are correlated (second eigenvalue
  // 1 - p - r of the chain), which widens the binomial spread by (1 + l) / (1 - l).
  const double expected = p / (p + r);
  const double l = 1.0 - p - r;
  EXPECT_NEAR(lost / double(n), expected, binomial_tolerance(expected, n) * std::sqrt((1 + l) / (1 - l)));
  EXPECT_NEAR(impairment("burst=0.05:0.3").stationary_loss(), expected, 1e-12);
  // Bursts are geometric with mean 1 / r and standard deviation sqrt(1 - r) / r.
  ASSERT_GT(bursts, 1000);
  EXPECT_NEAR(lost / double(bursts), 1.0 / r, 4.0 * std::sqrt(1.0 - r) / r / std::sqrt(double(bursts)));
}

TEST(LinkLoss, PartialLossInBothStatesAndIndependentLossCombine) {
  const auto config = impairment("loss=0.1,burst=0.02:0.2:0.7:0.01,seed=9");
  const double in_bad = 0.02 / 0.22;
  const double bursty = in_bad * 0.7 + (1 - in_bad) * 0.01;
  EXPECT_NEAR(config.stationary_loss(), 1 - 0.9 * (1 - bursty), 1e-12);
  LossModel model(config);
  const int n = 200000;
  int lost = 0;
  for (int i = 0; i < n; ++i) lost += model.drop();
  const double l = 1.0 - 0.02 - 0.2;
  EXPECT_NEAR(lost / double(n), config.stationary_loss(),
              binomial_tolerance(config.stationary_loss(), n) * std::sqrt((1 + l) / (1 - l)));
}

// A datagram larger than the radio frame is lost when any of its frames is: 12 kB at 1500 B is 8
// frames, so 5 % frame loss loses 1 - 0.95^8 = 34 % of those datagrams, and small ones stay at 5 %.
TEST(LinkLoss, LossAppliesPerRadioFrameOfTheMtu) {
  const auto config = impairment("loss=0.05,mtu=1500B,seed=3");
  EXPECT_EQ(config.frames(1), 1u);
  EXPECT_EQ(config.frames(1500), 1u);
  EXPECT_EQ(config.frames(1501), 2u);
  EXPECT_EQ(config.frames(12000), 8u);
  EXPECT_EQ(impairment("loss=0.05").frames(60000), 1u);
  ImpairedLink link(config);
  const int n = 20000;
  int big_lost = 0, small_lost = 0;
  for (int i = 0; i < n; ++i) {
    big_lost += link.decide(12000).fate == ImpairedLink::Fate::kDrop;
    small_lost += link.decide(200).fate == ImpairedLink::Fate::kDrop;
  }
  const double big = 1.0 - std::pow(0.95, 8);
  EXPECT_NEAR(big_lost / double(n), big, binomial_tolerance(big, n));
  EXPECT_NEAR(small_lost / double(n), 0.05, binomial_tolerance(0.05, n));
  EXPECT_EQ(link.counters().dropped_loss, static_cast<std::uint64_t>(big_lost + small_lost));
}

// ---------------------------------------------------------------------------------------------
// Token bucket

TEST(TokenBucket, NeverExceedsTheRateAndSaturatesAtIt) {
  const double rate = 100000.0, depth = 1500.0;
  TokenBucket bucket(rate, depth);
  std::mt19937 rng(4);
  const Clock::time_point t0{};
  // 2000 datagrams of 200..1400 B offered within 2 s: about seven times the rate.
  std::vector<Clock::time_point> arrival(2000), leave(2000);
  std::vector<double> size(2000);
  for (std::size_t i = 0; i < arrival.size(); ++i) {
    arrival[i] = t0 + std::chrono::microseconds(std::uniform_int_distribution<int>(0, 2000000)(rng));
    size[i] = std::uniform_int_distribution<int>(200, 1400)(rng);
  }
  std::sort(arrival.begin(), arrival.end());
  for (std::size_t i = 0; i < arrival.size(); ++i) leave[i] = bucket.depart(arrival[i], std::size_t(size[i]));

  auto seconds = [](Clock::duration d) { return std::chrono::duration<double>(d).count(); };
  for (std::size_t i = 0; i < leave.size(); ++i) {
    EXPECT_GE(leave[i], arrival[i]);
    if (i > 0) {
      EXPECT_GE(leave[i], leave[i - 1]) << "first in, first out";
    }
  }
  // Whatever leaves within any window [leave_i, leave_j] fits the bucket plus the rate times it.
  double worst_excess = -1e9;
  for (std::size_t i = 0; i < leave.size(); ++i) {
    double bytes = 0.0;
    for (std::size_t j = i; j < leave.size(); ++j) {
      bytes += size[j];
      worst_excess = std::max(worst_excess, bytes - depth - rate * seconds(leave[j] - leave[i]));
    }
  }
  EXPECT_LE(worst_excess, 1.0) << "bytes beyond the token bucket's bound";
  // Saturated, it sends at the rate.
  double total = 0.0;
  for (double s : size) total += s;
  EXPECT_NEAR((total - depth) / seconds(leave.back() - arrival.front()), rate, rate * 0.01);
}

TEST(TokenBucket, SparseTrafficIsNotDelayedAndBigDatagramsWaitTheirSize) {
  TokenBucket bucket(100000.0, 1500.0);
  const Clock::time_point t0{};
  // 1000 B every 20 ms is half the rate: nothing waits.
  for (int i = 0; i < 50; ++i) {
    const auto at = t0 + milliseconds(20 * i);
    EXPECT_EQ(bucket.depart(at, 1000), at) << i;
    EXPECT_EQ(bucket.queued_bytes(at), 0u);
  }
  // Datagrams far beyond the bucket depth still pass, each after its size at the rate.
  const auto start = t0 + milliseconds(5000);
  auto previous = bucket.depart(start, 64000);
  for (int i = 0; i < 5; ++i) {
    const auto next = bucket.depart(start, 64000);
    EXPECT_NEAR(std::chrono::duration<double>(next - previous).count(), 0.64, 1e-6);
    previous = next;
  }
  EXPECT_EQ(bucket.queued_bytes(start), 6u * 64000u);
  EXPECT_EQ(bucket.queued_bytes(previous), 0u);
}

TEST(ImpairedLink, RateCapQueueDropsWhatDoesNotFitAndCountsIt) {
  // 10 kB/s with a 1500 B bucket and a 5000 B queue; 20 datagrams of 1000 B at once: the bucket
  // lets one through, the queue holds five, the rest are dropped.
  ImpairedLink link(impairment("rate=10kB/s,queue=5000B"));
  const auto now = Clock::now();
  int held = 0, dropped = 0;
  for (int i = 0; i < 20; ++i) {
    const auto decision = link.decide(1000, now);
    if (decision.fate == ImpairedLink::Fate::kDrop) ++dropped;
    if (decision.fate == ImpairedLink::Fate::kHold) ++held;
  }
  EXPECT_EQ(held, 1 + 5000 / 1000);
  EXPECT_EQ(dropped, 20 - held);
  EXPECT_EQ(link.counters().dropped_queue, std::uint64_t(dropped));
  EXPECT_EQ(link.counters().dropped_loss, 0u);
}

// ---------------------------------------------------------------------------------------------
// The worker thread

namespace {
struct Transmitted {
  int index;
  Clock::time_point release, at;
};

// Offers `count` datagrams 0.1 ms apart and waits until the worker has sent them all.
std::vector<Transmitted> run_through(ImpairedLink& link, int count, std::vector<Clock::time_point>& offered) {
  std::mutex mutex;
  std::vector<Transmitted> out;
  for (int i = 0; i < count; ++i) {
    offered.push_back(Clock::now());
    const auto decision = link.decide(100, offered.back());
    EXPECT_EQ(decision.fate, ImpairedLink::Fate::kHold);
    link.hold(decision.release, 100, [&, i, release = decision.release] {
      std::lock_guard<std::mutex> lock(mutex);
      out.push_back({i, release, Clock::now()});
    });
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (int(out.size()) == count) break;
    }
    std::this_thread::sleep_for(milliseconds(5));
  }
  std::lock_guard<std::mutex> lock(mutex);
  return out;
}
}  // namespace

TEST(ImpairedLink, DelayWithoutJitterKeepsOrder) {
  ImpairedLink link(impairment("delay=30ms"));
  std::vector<Clock::time_point> offered;
  const auto out = run_through(link, 50, offered);
  ASSERT_EQ(out.size(), 50u);
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].index, int(k)) << "reordered without jitter";
    EXPECT_GE(out[k].at - offered[out[k].index], milliseconds(30));
  }
  EXPECT_EQ(link.counters().delayed, 50u);
  EXPECT_EQ(link.counters().sent, 50u);
}

TEST(ImpairedLink, JitterSpreadsTheDelayAndMayReorder) {
  ImpairedLink link(impairment("delay=20ms,jitter=10ms,seed=2"));
  std::vector<Clock::time_point> offered;
  const auto out = run_through(link, 200, offered);
  ASSERT_EQ(out.size(), 200u);
  Clock::duration shortest = Clock::duration::max(), longest = Clock::duration::zero();
  int overtaken = 0;
  for (std::size_t k = 0; k < out.size(); ++k) {
    const auto planned = out[k].release - offered[out[k].index];
    shortest = std::min(shortest, planned);
    longest = std::max(longest, planned);
    EXPECT_GE(planned, milliseconds(10) - std::chrono::microseconds(1));
    EXPECT_LE(planned, milliseconds(30) + std::chrono::microseconds(1));
    EXPECT_GE(out[k].at, out[k].release);
    if (k > 0) {
      EXPECT_GE(out[k].release, out[k - 1].release) << "sent in release order";
      overtaken += out[k].index < out[k - 1].index;
    }
  }
  EXPECT_GT(longest - shortest, milliseconds(15)) << "jitter of +-10 ms barely used";
  EXPECT_GT(overtaken, 0) << "datagrams 0.1 ms apart with +-10 ms jitter must reorder";
}

TEST(ImpairedLink, StopDiscardsHeldDatagramsThenPassesEverything) {
  ImpairedLink link(impairment("loss=0.5,delay=10s"));
  int transmitted = 0, kept = 0;
  for (int i = 0; i < 40; ++i) {
    const auto decision = link.decide(100);
    if (decision.fate != ImpairedLink::Fate::kHold) continue;
    ++kept;
    link.hold(decision.release, 100, [&] { ++transmitted; });
  }
  link.stop();
  EXPECT_EQ(transmitted, 0);
  EXPECT_EQ(link.counters().discarded_at_stop, std::uint64_t(kept));
  for (int i = 0; i < 20; ++i) EXPECT_EQ(link.decide(100).fate, ImpairedLink::Fate::kSendNow);
}

// ---------------------------------------------------------------------------------------------
// The flag syntax

TEST(LinkImpairmentParse, TheDocumentedExample) {
  const auto c = impairment("loss=0.2,burst=0.05:0.3,delay=20ms,jitter=5ms,rate=200kB/s,seed=7");
  EXPECT_DOUBLE_EQ(c.loss, 0.2);
  EXPECT_TRUE(c.bursty);
  EXPECT_DOUBLE_EQ(c.p_good_to_bad, 0.05);
  EXPECT_DOUBLE_EQ(c.p_bad_to_good, 0.3);
  EXPECT_DOUBLE_EQ(c.bad_loss, 1.0);
  EXPECT_DOUBLE_EQ(c.good_loss, 0.0);
  EXPECT_EQ(c.delay, milliseconds(20));
  EXPECT_EQ(c.jitter, milliseconds(5));
  EXPECT_DOUBLE_EQ(c.rate_Bps, 200000.0);
  EXPECT_EQ(c.seed, 7u);
  EXPECT_TRUE(c.holds_datagrams());
}

TEST(LinkImpairmentParse, UnitsNoneAndRoundTrip) {
  EXPECT_FALSE(impairment("").holds_datagrams());
  EXPECT_EQ(impairment("none").stationary_loss(), 0.0);
  EXPECT_EQ(impairment(" none ").to_string(), "none");
  EXPECT_DOUBLE_EQ(impairment("rate=256kbit/s").rate_Bps, 32000.0);
  EXPECT_DOUBLE_EQ(impairment("rate=1Mbit/s").rate_Bps, 125000.0);
  EXPECT_DOUBLE_EQ(impairment("rate=1.5MB/s").rate_Bps, 1.5e6);
  EXPECT_DOUBLE_EQ(impairment("rate=800bit/s").rate_Bps, 100.0);
  EXPECT_EQ(impairment("delay=0.2s").delay, milliseconds(200));
  EXPECT_EQ(impairment("delay=750us").delay, std::chrono::microseconds(750));
  EXPECT_EQ(impairment("queue=64kB").queue_bytes, 64000u);
  EXPECT_EQ(impairment("bucket=2MB").bucket_bytes, 2000000u);
  EXPECT_DOUBLE_EQ(impairment("rate=100kB/s").effective_bucket_bytes(), 2000.0);  // 20 ms
  EXPECT_DOUBLE_EQ(impairment("rate=10kB/s").effective_bucket_bytes(), 1500.0);   // one frame
  EXPECT_EQ(impairment("mtu=1.5kB").mtu, 1500u);
  EXPECT_EQ(impairment("mtu=1500B").to_string(), "mtu=1500B");
  const auto c = impairment(" loss = 0.05 , burst=0.1:0.5:0.9:0.01, delay=750us, rate=3kbit/s, queue=9kB, seed=42");
  EXPECT_DOUBLE_EQ(c.loss, 0.05);
  EXPECT_DOUBLE_EQ(c.bad_loss, 0.9);
  EXPECT_DOUBLE_EQ(c.good_loss, 0.01);
  const auto again = impairment(c.to_string());
  EXPECT_EQ(again.to_string(), c.to_string());
  EXPECT_DOUBLE_EQ(again.rate_Bps, c.rate_Bps);
  EXPECT_EQ(again.delay, c.delay);
  EXPECT_EQ(again.queue_bytes, c.queue_bytes);
  EXPECT_EQ(again.seed, 42u);
}

TEST(LinkImpairmentParse, BadInputNamesTheKeyAndValue) {
  struct Case {
    std::string spec, key, detail;
  };
  const std::vector<Case> cases = {
      {"loss=1.5", "'loss'", "1.5"},
      {"loss=abc", "'loss'", "abc"},
      {"los=0.1", "'los'", "unknown key"},
      {"loss", "'loss'", "no value"},
      {"loss=", "'loss'", "empty value"},
      {"loss=0.1,loss=0.2", "'loss'", "twice"},
      {"loss=0.1,,delay=1ms", "''", "empty item"},
      {"delay=20", "'delay'", "no unit"},
      {"delay=20parsecs", "'delay'", "parsecs"},
      {"jitter=-1ms", "'jitter'", "negative"},
      {"rate=fast", "'rate'", "fast"},
      {"rate=200kB", "'rate'", "kB/s"},
      {"queue=10 apples", "'queue'", "apples"},
      {"burst=0.1", "'burst'", "P:R"},
      {"burst=0.1:0", "'burst'", "never recovers"},
      {"burst=0.1:0.2:3", "'burst'", "3"},
      {"seed=-3", "'seed'", "-3"},
      {"seed=7x", "'seed'", "7x"},
      {"mtu=20B", "'mtu'", "minimum of 68"},
      {"mtu=1500", "'mtu'", "no unit"},
  };
  for (const auto& c : cases) {
    try {
      parse_link_impairment(c.spec);
      ADD_FAILURE() << c.spec << ": no error";
    } catch (const LinkImpairmentError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("key " + c.key), std::string::npos) << c.spec << " -> " << what;
      EXPECT_NE(what.find(c.detail), std::string::npos) << c.spec << " -> " << what;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Real DDS through the layer

namespace {

int random_domain() { return colrio::test::reserve_dds_domain(); }  // as the integration tests

// Two participants of one process would otherwise hand samples over in memory, past the transport.
void intraprocess_off() {
  eprosima::fastrtps::LibrarySettingsAttributes settings;
  settings.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
  eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(settings);
}

fdds::DomainParticipant* participant(const std::string& name, int domain, std::optional<LinkImpairment> link,
                                     double keyframe_rate_kBps = 0.0) {
  intraprocess_off();
  ParticipantConfig config;
  config.name = name;
  config.domain_id = domain;
  config.impairment = std::move(link);
  config.keyframe_rate_kBps = keyframe_rate_kBps;
  return create_participant(config);
}

template <class Writer, class Reader>
bool wait_matched(Writer* writer, Reader* reader, Clock::time_point deadline) {
  fdds::PublicationMatchedStatus pub;
  fdds::SubscriptionMatchedStatus sub;
  while (Clock::now() < deadline) {
    writer->get_publication_matched_status(pub);
    reader->get_subscription_matched_status(sub);
    if (pub.current_count > 0 && sub.current_count > 0) return true;
    std::this_thread::sleep_for(milliseconds(20));
  }
  return false;
}

// A writer participant with `link` and a clean reader participant, one topic between them.
template <class PubSubType>
struct Link {
  /// keyframe_rate_kBps > 0: the writer goes through the keyframe flow controller at that budget,
  /// as robot_node's keyframe writer does.
  Link(const std::string& topic, std::optional<LinkImpairment> link, const char* writer_profile,
       const char* reader_profile, bool reader_keep_all, double keyframe_rate_kBps = 0.0)
      : domain(random_domain()),
        sender(participant("impaired_sender", domain, std::move(link), keyframe_rate_kBps)),
        receiver(participant("clean_receiver", domain, std::nullopt)) {
    auto* publisher = sender->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    auto* subscriber = receiver->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    auto wqos = writer_qos(publisher, writer_profile);
    auto rqos = reader_qos(subscriber, reader_profile);
    wqos.data_sharing().off();  // shared memory would bypass the transport too
    rqos.data_sharing().off();
    if (reader_keep_all) {
      // Without resource limits too: the status profile keeps one sample per node, and a reader
      // on a loaded machine refused the next sample while the test had not yet taken the last.
      rqos.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
      rqos.resource_limits() = fdds::ResourceLimitsQosPolicy();
    }
    if (keyframe_rate_kBps > 0.0) wqos.publish_mode().flow_controller_name = kKeyframeFlowController;
    writer = publisher->create_datawriter(find_or_create_topic<PubSubType>(sender, topic), wqos);
    reader = subscriber->create_datareader(find_or_create_topic<PubSubType>(receiver, topic), rqos);
  }
  ~Link() {
    destroy_participant(sender);
    destroy_participant(receiver);
  }
  int domain;
  fdds::DomainParticipant* sender;
  fdds::DomainParticipant* receiver;
  fdds::DataWriter* writer = nullptr;
  fdds::DataReader* reader = nullptr;
};

}  // namespace

namespace {

struct Delivery {
  double seconds = 0.0;          // from the first write to the last sample taken
  LinkCounters counters;         // of the writer's link, over the writes
  std::size_t bytes_written = 0;  // serialized
};

// Writes `count` keyframes with `cloud_bytes` each through `spec` on the keyframe profiles (the
// topic on which every sample must arrive) and checks that every one arrives, once, in order.
// Paced at 1 ms, so most samples travel in datagrams of their own and many must be repaired
// (unpaced, the asynchronous writer packs many samples into each datagram). The range profiles
// are not used: they keep Fast DDS's default 3 s heartbeat, so a lost last datagram waits up to
// 3 s for its repair, more when repairs are lost too (seen here: 6 s), a point for QoS tuning.
// Through the flow-controlled keyframe writer, as robot_node sends them, at `budget_kBps`.
void deliver_every_keyframe(const std::string& spec, std::uint32_t count, std::size_t cloud_bytes, double budget_kBps,
                            Delivery& out) {
  const auto start = Clock::now();
  Link<colrio::msgs::KeyframeCloudPubSubType> link("colrio/test/impaired_keyframe", impairment(spec),
                                                   profile::kKeyframeCloudWriter, profile::kKeyframeCloudReader, false,
                                                   budget_kBps);
  ASSERT_NE(link.writer, nullptr);
  ASSERT_NE(link.reader, nullptr);
  ASSERT_EQ(link.reader->get_qos().history().kind, fdds::KEEP_ALL_HISTORY_QOS);
  ASSERT_EQ(link.reader->get_qos().reliability().kind, fdds::RELIABLE_RELIABILITY_QOS);
  ASSERT_TRUE(wait_matched(link.writer, link.reader, start + std::chrono::seconds(4))) << "no discovery through " << spec;
  EXPECT_EQ(participant_link(link.receiver), nullptr) << "the clean participant is not impaired";

  const auto before = participant_link(link.sender)->counters();
  const auto first_write = Clock::now();
  for (std::uint32_t i = 0; i < count; ++i) {
    colrio::msgs::KeyframeCloud keyframe;
    keyframe.robot_id(1);
    keyframe.index(i);
    keyframe.cloud().resize(cloud_bytes, static_cast<std::uint8_t>(i));
    out.bytes_written += serialized_size<colrio::msgs::KeyframeCloudPubSubType>(keyframe);
    ASSERT_TRUE(link.writer->write(&keyframe)) << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::vector<std::uint32_t> received;
  const auto deadline = start + std::chrono::milliseconds(20000);  // generous: CI machines are shared
  while (received.size() < count && Clock::now() < deadline) {
    link.reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(0, 100000000));
    colrio::msgs::KeyframeCloud keyframe;
    fdds::SampleInfo info;
    while (link.reader->take_next_sample(&keyframe, &info) == ReturnCode_t::RETCODE_OK)
      if (info.valid_data) received.push_back(keyframe.index());
  }
  out.seconds = std::chrono::duration<double>(Clock::now() - first_write).count();
  ASSERT_EQ(received.size(), count) << spec << ": samples missing after " << out.seconds << " s";
  for (std::uint32_t i = 0; i < count; ++i) ASSERT_EQ(received[i], i) << spec << ": out of order";

  const auto after = participant_link(link.sender)->counters();
  out.counters.sent = after.sent - before.sent;
  out.counters.bytes_sent = after.bytes_sent - before.bytes_sent;
  out.counters.dropped_loss = after.dropped_loss - before.dropped_loss;
  out.counters.dropped_queue = after.dropped_queue - before.dropped_queue;
  out.counters.delayed = after.delayed - before.delayed;
}

}  // namespace

TEST(ImpairedDds, ReliableKeepAllDeliversEverySampleInOrderThrough20PercentLoss) {
  Delivery delivery;
  deliver_every_keyframe("loss=0.2,seed=11", 200, 2000, 1000.0, delivery);
  if (HasFatalFailure()) return;
  const auto& c = delivery.counters;
  const double offered = double(c.sent + c.dropped_loss);
  EXPECT_GE(offered, 100.0) << "samples were not spread over datagrams";
  EXPECT_NEAR(c.dropped_loss / offered, 0.2, binomial_tolerance(0.2, offered));
}

TEST(ImpairedDds, ReliableDeliversEverySampleThroughBurstyLoss) {
  // Gilbert-Elliott with 20% stationary loss in bursts of 1 / 0.3 = 3.3 datagrams on average.
  const auto spec = "burst=0.075:0.3,seed=13";
  ASSERT_NEAR(impairment(spec).stationary_loss(), 0.2, 1e-12);
  Delivery delivery;
  deliver_every_keyframe(spec, 200, 2000, 1000.0, delivery);
  if (HasFatalFailure()) return;
  const double offered = double(delivery.counters.sent + delivery.counters.dropped_loss);
  const double l = 1.0 - 0.075 - 0.3;
  EXPECT_NEAR(delivery.counters.dropped_loss / offered, 0.2,
              binomial_tolerance(0.2, offered) * std::sqrt((1 + l) / (1 - l)));
}

TEST(ImpairedDds, ReliableThroughARateCapTakesAtLeastTheBytesOverTheRate) {
  // 100 keyframes of about 4 kB through 200 kB/s (and 5% loss, 10 ms +- 5 ms): about 2 s. The
  // writer's budget is above the cap, as the shipped 60 kB/s is above a 40 kB/s radio's: paced
  // writes keep the repairs from flooding the cap's queue (unpaced, the burst of 400 kB overflows
  // it and the repairs never catch up; docs/QOS.md).
  const double rate = 200000.0;
  Delivery delivery;
  deliver_every_keyframe("rate=200kB/s,loss=0.05,delay=10ms,jitter=5ms,seed=14", 100, 4000, 300.0, delivery);
  if (HasFatalFailure()) return;
  const auto& c = delivery.counters;
  EXPECT_GE(double(c.bytes_sent), double(delivery.bytes_written)) << "every sample crossed the link";
  // The bucket (20 ms at the rate) may go at once; everything else at the rate at most.
  EXPECT_GE(delivery.seconds, (double(delivery.bytes_written) - 0.020 * rate) / rate);
  EXPECT_GT(c.delayed, 0u);
}

TEST(ImpairedDds, BestEffortLosesAPlausibleFractionThrough20PercentLoss) {
  const auto start = Clock::now();
  // The status profiles (BEST_EFFORT), with a KEEP_ALL reader so that only the link loses samples.
  Link<colrio::msgs::NodeStatusPubSubType> link("colrio/test/impaired_status", impairment("loss=0.2,seed=12"),
                                                profile::kStatusWriter, profile::kStatusReader, true);
  ASSERT_NE(link.writer, nullptr);
  ASSERT_NE(link.reader, nullptr);
  ASSERT_EQ(link.writer->get_qos().reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  ASSERT_TRUE(wait_matched(link.writer, link.reader, start + std::chrono::seconds(4)));

  const int count = 500;
  int received = 0;
  auto drain = [&] {
    colrio::msgs::NodeStatus status;
    fdds::SampleInfo info;
    while (link.reader->take_next_sample(&status, &info) == ReturnCode_t::RETCODE_OK) received += info.valid_data;
  };
  const auto before = participant_link(link.sender)->counters();
  for (int i = 0; i < count; ++i) {
    colrio::msgs::NodeStatus status;
    status.node_id(1);
    status.session_id(std::uint32_t(i));
    ASSERT_TRUE(link.writer->write(&status));
    std::this_thread::sleep_for(std::chrono::microseconds(500));  // no pile-up in socket buffers
    drain();
  }
  std::this_thread::sleep_for(milliseconds(300));
  drain();
  const auto after = participant_link(link.sender)->counters();

  const double lost = 1.0 - received / double(count);
  EXPECT_NEAR(lost, 0.2, binomial_tolerance(0.2, count)) << received << " of " << count << " received";
  // Every lost sample is a dropped datagram (discovery traffic may account for more).
  EXPECT_GE(after.dropped_loss - before.dropped_loss, std::uint64_t(count - received));
}

TEST(ImpairedDds, DelayedDatagramsArriveLateAndShutdownWhileHoldingIsClean) {
  const auto start = Clock::now();
  auto link = std::make_unique<Link<colrio::msgs::NodeStatusPubSubType>>(
      "colrio/test/delayed_status", impairment("delay=80ms"), profile::kStatusWriter, profile::kStatusReader, true);
  ASSERT_TRUE(wait_matched(link->writer, link->reader, start + std::chrono::seconds(4)));
  // One sample: it cannot arrive before the delay.
  colrio::msgs::NodeStatus status;
  status.node_id(2);
  const auto sent = Clock::now();
  ASSERT_TRUE(link->writer->write(&status));
  ASSERT_TRUE(link->reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(2, 0)));
  EXPECT_GE(Clock::now() - sent, milliseconds(80));
  // A burst, then the participants go at once with datagrams still held by the worker.
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(link->writer->write(&status));
  auto held = participant_link(link->sender);
  link.reset();
  const auto counters = held->counters();
  EXPECT_GT(counters.discarded_at_stop, 0u);
  EXPECT_GT(counters.delayed, 0u);
  EXPECT_EQ(held->decide(100).fate, ImpairedLink::Fate::kSendNow) << "stopped with its participant";
}

TEST(ImpairedDds, ImpairmentNeedsUdpOnly) {
  ParticipantConfig config;
  config.domain_id = random_domain();
  config.transport = "shm_udp";
  config.impairment = impairment("loss=0.1");
  EXPECT_THROW(create_participant(config), QosError);
  config.transport = "udp";
  config.impairment->loss = 2.0;  // not through the parser: the link validates too
  EXPECT_THROW(create_participant(config), QosError);
}
