// colrio_bench vlp16: the VLP-16 packet decoder and scan assembly (core/bag/vlp16.hpp) on a bag
// of velodyne_msgs/VelodyneScan, checked point by point against a cloud another decoder made from
// the same packets (tier4/nebula's, ../shared/data/rosbag2/), and timed. With --udp: the live
// path, the bag's packets sent over loopback UDP to robot_node's Vlp16UdpSource, which must keep
// up with a VLP-16 in dual-return mode (1508 packets/s) without losing any.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <ctime>
#include <exception>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bench_command.hpp"
#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/messages.hpp"
#include "colrio/bag/vlp16.hpp"
#include "colrio/io/pcd_fields.hpp"
#include "sensors/vlp16_udp_source.hpp"

namespace {

using namespace colrio;
using namespace colrio::bench;  // Clock, ms_since, median

// Every VelodyneScan message of the bag's topic (the only such topic when `topic` is empty).
std::vector<bag::VelodyneScan> read_scans(const std::string& path, const std::string& topic) {
  const auto reader = bag::open_bag(path);
  const std::string type = "velodyne_msgs/msg/VelodyneScan";
  long index = topic.empty() ? -1 : reader->find_topic(topic);
  for (std::size_t t = 0; topic.empty() && t < reader->topics().size(); ++t) {
    if (reader->topics()[t].type == type) index = static_cast<long>(t);
  }
  if (index < 0 || reader->topics()[static_cast<std::size_t>(index)].type != type) {
    throw bag::BagError(path, "no " + type + " topic" + (topic.empty() ? "" : " '" + topic + "'"));
  }
  const bag::TopicInfo& info = reader->topics()[static_cast<std::size_t>(index)];
  reader->select({info.name});
  std::vector<bag::VelodyneScan> scans;
  bag::BagMessage m;
  while (reader->next(m)) {
    try {
      scans.push_back(bag::decode_velodyne_scan(info.serialization, m.data.data(), m.data.size()));
    } catch (const bag::MessageError& e) {
      throw bag::BagError(path, e.what(), info.name, m.index);
    }
  }
  return scans;
}

std::vector<bag::Vlp16Scan> assemble(const std::vector<bag::VelodyneScan>& messages,
                                     const bag::Vlp16Options& options, bag::Vlp16Stats* stats) {
  bag::Vlp16ScanAssembler assembler(options);
  std::vector<bag::Vlp16Scan> scans;
  for (const bag::VelodyneScan& m : messages) assembler.add(m, scans);
  assembler.finish(scans);
  if (stats) *stats = assembler.stats();
  return scans;
}

// The scan that ends at a cut in a packet of message `k` (nebula names its cloud after the message
// during which the cloud was completed).
const bag::Vlp16Scan& scan_ending_in(const std::vector<bag::Vlp16Scan>& scans,
                                     const bag::VelodyneScan& message, std::size_t k) {
  for (const bag::Vlp16Scan& scan : scans) {
    if (!scan.ends_at_cut) continue;
    for (const auto& p : message.packets) {
      if (p.stamp_ns == scan.packets.back().stamp_ns) return scan;
    }
  }
  throw std::runtime_error("no scan ends at a cut in message " + std::to_string(k));
}

using PointId = std::pair<std::int64_t, std::uint16_t>;  // packet stamp, slot
PointId identity(const bag::Vlp16Scan& scan, std::size_t i) {
  return {scan.packets[scan.packet[i]].stamp_ns, scan.slot[i]};
}

struct Comparison {
  std::size_t matched = 0, within_1mm = 0;
  double max_error_m = 0, max_time_error_s = 0;
};

// Reference point i is the return `ids` has at i (the reference decoder's order, which the
// NebulaReference model reproduces); it is compared with the same return in `scan`.
Comparison compare(const io::PcdFields& ref, const bag::Vlp16Scan& ids, const bag::Vlp16Scan& scan) {
  if (ids.cloud.size() != ref.points) {
    throw std::runtime_error("the nebula model's scan has " + std::to_string(ids.cloud.size()) +
                             " points, the reference " + std::to_string(ref.points) +
                             ": not the reference's scan or packets");
  }
  std::map<PointId, std::size_t> ours;
  for (std::size_t j = 0; j < scan.cloud.size(); ++j) ours[identity(scan, j)] = j;
  const auto &x = ref.column("x"), &y = ref.column("y"), &z = ref.column("z");
  const auto& time = ref.column("time_stamp");  // ns since the point's packet's first firing
  Comparison c;
  for (std::size_t i = 0; i < ref.points; ++i) {
    const auto found = ours.find(identity(ids, i));
    if (found == ours.end()) continue;
    const std::size_t j = found->second;
    const double error =
        (scan.cloud.xyz[j].cast<double>() - Eigen::Vector3d(x[i], y[i], z[i])).norm();
    const double in_packet = scan.cloud.time[j] - scan.packets[scan.packet[j]].time_s;
    c.max_error_m = std::max(c.max_error_m, error);
    c.max_time_error_s = std::max(c.max_time_error_s, std::abs(in_packet - 1e-9 * time[i]));
    c.within_1mm += error <= 1e-3;
    ++c.matched;
  }
  return c;
}

struct DecodeArgs {
  std::string bag, reference, topic, model = "nebula";
  int message = -1, repeat = 20;
};

nlohmann::json measure_decoding(const DecodeArgs& a) {
  const std::vector<bag::VelodyneScan> messages = read_scans(a.bag, a.topic);
  if (messages.empty()) throw std::runtime_error(a.bag + ": no VelodyneScan messages");
  const std::size_t k = a.message < 0 ? messages.size() - 1 : static_cast<std::size_t>(a.message);
  if (k >= messages.size()) throw std::runtime_error("--message beyond the bag's messages");
  bag::Vlp16Options options;
  options.min_range_m = 0.3;
  options.max_range_m = 300.0;
  options.fov_end_deg = 359.0;
  options.firing_model = bag::Vlp16FiringModel::NebulaReference;
  const auto ids_scans = assemble(messages, options, nullptr);
  if (a.model == "manual") options.firing_model = bag::Vlp16FiringModel::Manual;
  bag::Vlp16Stats stats;
  const auto scans = assemble(messages, options, &stats);
  const io::PcdFields ref = io::read_pcd_fields(a.reference);
  const bag::Vlp16Scan& scan = scan_ending_in(scans, messages[k], k);
  const Comparison c = compare(ref, scan_ending_in(ids_scans, messages[k], k), scan);

  std::vector<double> ms_per_packet;
  for (int r = 0; r < a.repeat; ++r) {
    const auto t0 = Clock::now();
    assemble(messages, options, nullptr);
    ms_per_packet.push_back(ms_since(t0) / static_cast<double>(stats.packets));
  }
  std::cerr << "vlp16: " << messages.size() << " messages, " << stats.packets << " packets, "
            << scans.size() << " scans; compared the one ending in message " << k << "\n";
  nlohmann::json out;
  out["model"] = a.model;
  out["points"] = scan.cloud.size();
  out["reference_points"] = ref.points;
  out["matched_points"] = c.matched;
  out["points_within_1mm"] = c.within_1mm;
  out["max_error_m"] = c.max_error_m;
  out["max_time_error_s"] = c.max_time_error_s;
  out["decode_ms_per_packet"] = median(ms_per_packet);
  out["packets"] = stats.packets;
  out["lost_packets"] = stats.lost;
  out["reordered_packets"] = stats.reordered;
  out["scans"] = scans.size();
  out["repeat"] = a.repeat;
  return out;
}

// ---- --udp: the live path. The recording's packets go over loopback UDP to robot_node's
// Vlp16UdpSource (socket, clock mapping, scan assembly), one thread sending, one receiving.

using Packet = bag::VelodyneScan::Packet;
constexpr std::int64_t kHourUs = 3600LL * 1000000LL;

std::uint32_t device_time_us(const Packet& p) {
  std::uint32_t t = 0;
  for (int k = 0; k < 4; ++k) t |= static_cast<std::uint32_t>(p.data[1200 + k]) << (8 * k);
  return t;
}

void set_device_time_us(Packet& p, std::uint32_t t) {
  for (int k = 0; k < 4; ++k) p.data[1200 + k] = static_cast<std::uint8_t>(t >> (8 * k));
}

// a - b on the device clock's hour circle, in (-half an hour, half an hour].
std::int64_t device_delta_us(std::uint32_t a, std::uint32_t b) {
  std::int64_t d = (static_cast<std::int64_t>(a) - b) % kHourUs;
  if (d < 0) d += kHourUs;
  return d > kHourUs / 2 ? d - kHourUs : d;
}

// The recording's packets repeated up to `count`. Each repetition's device times (and recorder
// stamps) move on by the recording's span plus one packet period, so that the stream runs on as
// one sensor's would: sent unchanged, the second pass would be late or duplicate packets to the
// assembler, not a sensor at work. Made one at a time, so that long runs need no memory.
struct SendList {
  std::vector<Packet> recording;
  std::int64_t span_us = 0;
  std::size_t count = 0;
  bag::Vlp16ReturnMode mode = bag::Vlp16ReturnMode::Strongest;

  Packet packet(std::size_t i) const {
    Packet p = recording[i % recording.size()];
    const std::int64_t shift_us = static_cast<std::int64_t>(i / recording.size()) * span_us;
    set_device_time_us(p, static_cast<std::uint32_t>((device_time_us(p) + shift_us) % kHourUs));
    p.stamp_ns += shift_us * 1000;
    return p;
  }
};

SendList cycle_recording(const std::vector<bag::VelodyneScan>& messages, const std::string& bag_path,
                         std::size_t count) {
  SendList list;
  list.count = count;
  for (const bag::VelodyneScan& m : messages) {
    list.recording.insert(list.recording.end(), m.packets.begin(), m.packets.end());
  }
  if (list.recording.empty()) throw std::runtime_error(bag_path + ": no VLP-16 packets");
  for (std::size_t k = 0; k < list.recording.size(); ++k) {
    const Packet& p = list.recording[k];
    try {
      const bag::Vlp16PacketInfo info = bag::check_vlp16_packet(p.data.data(), p.data.size());
      if (k == 0) list.mode = info.return_mode;
    } catch (const bag::MessageError& e) {
      throw std::runtime_error(bag_path + ": VLP-16 packet " + std::to_string(k) + ": " + e.what());
    }
    if (k > 0) list.span_us += device_delta_us(device_time_us(p), device_time_us(list.recording[k - 1]));
  }
  const int sequences = list.mode == bag::Vlp16ReturnMode::Dual ? 12 : 24;
  list.span_us += std::llround(sequences * 55.296);
  return list;
}

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The thread's CPU time (exact) and its user/system split (getrusage's, apportioned by the
// scheduler's tick samples: rough over a fraction of a second).
struct ThreadTimes {
  double cpu_s = 0, user_s = 0, system_s = 0;
};

ThreadTimes thread_times() {
  rusage r{};
  getrusage(RUSAGE_THREAD, &r);
  const auto s = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
  };
  return {thread_cpu_s(), s(r.ru_utime), s(r.ru_stime)};
}

// What the receiver should make of the list: the same packets given straight to an assembler
// (the recording's own losses included), and the CPU time that takes without a socket.
struct DirectAssembly {
  bag::Vlp16Stats stats;
  std::size_t scans = 0, points = 0;
  double cpu_us_per_packet = 0;
};

DirectAssembly assemble_directly(const SendList& list, const bag::Vlp16Options& options, int repeat) {
  DirectAssembly direct;
  std::vector<double> us_per_packet;
  for (int r = 0; r < repeat; ++r) {
    const double t0 = thread_cpu_s();
    bag::Vlp16ScanAssembler assembler(options);
    std::vector<bag::Vlp16Scan> scans;
    std::size_t points = 0;
    const auto take = [&] {  // and let go, as the receiver does: holding them all would page-fault
      for (const bag::Vlp16Scan& s : scans) points += s.cloud.size();
      direct.scans += r == 0 ? scans.size() : 0;
      scans.clear();
    };
    for (std::size_t i = 0; i < list.count; ++i) {
      const Packet p = list.packet(i);
      assembler.add_packet(p.data.data(), p.data.size(), p.stamp_ns, scans);
      take();
    }
    assembler.finish(scans);
    take();
    us_per_packet.push_back(1e6 * (thread_cpu_s() - t0) / static_cast<double>(list.count));
    direct.stats = assembler.stats();
    direct.points = points;
  }
  direct.cpu_us_per_packet = median(us_per_packet);
  return direct;
}

class LoopbackSender {
 public:
  explicit LoopbackSender(std::uint16_t port) : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    if (fd_ < 0) throw std::runtime_error(std::string("sender socket: ") + std::strerror(errno));
    to_.sin_family = AF_INET;
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to_.sin_port = htons(port);
  }
  ~LoopbackSender() { ::close(fd_); }
  LoopbackSender(const LoopbackSender&) = delete;
  LoopbackSender& operator=(const LoopbackSender&) = delete;

  void send(const Packet& p) const {
    const auto* to = reinterpret_cast<const sockaddr*>(&to_);
    const ssize_t n = ::sendto(fd_, p.data.data(), p.data.size(), 0, to, sizeof to_);
    if (n != static_cast<ssize_t>(p.data.size())) {
      throw std::runtime_error("sendto 127.0.0.1:" + std::to_string(ntohs(to_.sin_port)) + ": " +
                               (n < 0 ? std::strerror(errno) : "short write"));
    }
  }

 private:
  int fd_;
  sockaddr_in to_{};
};

// Packet i leaves at start + i / rate (all at once for rate 0); one that is due already goes at
// once, so the sleeps' overshoot does not lower the mean rate. Returns the seconds it took.
double send_paced(const LoopbackSender& sender, const SendList& list, double rate_pps, Clock::time_point start) {
  for (std::size_t i = 0; i < list.count; ++i) {
    if (rate_pps > 0) {
      const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(static_cast<double>(i) / rate_pps));
      if (Clock::now() < due) std::this_thread::sleep_until(due);
    }
    sender.send(list.packet(i));
  }
  return 1e-3 * ms_since(start);
}

struct UdpRun {
  double send_s = 0;     // first packet sent to last
  double receive_s = 0;  // first packet sent to the last one taken from the socket
  ThreadTimes receiver;  // the receiving thread's CPU time, start to drained
  std::size_t scans = 0, points = 0;
  robot::sensors::Vlp16UdpStats stats;
};

// The receiving thread: scans out of the source until everything is sent and the socket empty.
// It waits as robot_node does (live_sensors.cpp: 100 ms a call), but from when the last packet
// is due in 1 ms calls (poll's resolution) and, once all is sent, with no wait at all: loopback
// queues a datagram within sendto, so an empty read then means the last packet has been taken,
// and `drained` is when, to within 1 ms.
void receive_all(robot::sensors::Vlp16UdpSource& source, const std::atomic<bool>& all_sent,
                 Clock::time_point last_due, UdpRun& run, Clock::time_point& drained) {
  using std::chrono::milliseconds;
  const ThreadTimes t0 = thread_times();
  for (;;) {
    const bool last = all_sent.load();
    const auto to_last = std::chrono::ceil<milliseconds>(last_due - Clock::now());
    const auto timeout = last ? milliseconds(0) : std::clamp(to_last, milliseconds(1), milliseconds(100));
    if (std::optional<bag::Vlp16Scan> scan = source.next_scan(timeout)) {
      ++run.scans;
      run.points += scan->cloud.size();
    } else if (last) {
      break;
    }
  }
  drained = Clock::now();
  std::vector<bag::Vlp16Scan> rest;
  source.finish(rest);
  run.scans += rest.size();
  for (const bag::Vlp16Scan& s : rest) run.points += s.cloud.size();
  const ThreadTimes t1 = thread_times();
  run.receiver = {t1.cpu_s - t0.cpu_s, t1.user_s - t0.user_s, t1.system_s - t0.system_s};
  run.stats = source.stats();
}

struct UdpArgs {
  double rate_pps = 1508;
  std::size_t packets = 15080;
  int port = 0, rcvbuf = robot::sensors::Vlp16UdpOptions{}.receive_buffer_bytes, repeat = 5;
};

UdpRun run_udp_once(const SendList& list, const UdpArgs& a, int& granted_rcvbuf) {
  robot::sensors::Vlp16UdpOptions options;
  options.bind = {INADDR_LOOPBACK, static_cast<std::uint16_t>(a.port)};
  options.receive_buffer_bytes = a.rcvbuf;
  robot::sensors::Vlp16UdpSource source(options);
  granted_rcvbuf = source.socket().receive_buffer_bytes();
  const LoopbackSender sender(source.socket().local().port);
  UdpRun run;
  std::atomic<bool> all_sent{false};
  Clock::time_point drained;
  std::exception_ptr receive_error;
  const auto start = Clock::now() + std::chrono::milliseconds(10);  // the receiver waiting by then
  const auto last_due = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                    a.rate_pps > 0 ? static_cast<double>(list.count - 1) / a.rate_pps : 0.0));
  std::thread receiver([&] {
    try {
      receive_all(source, all_sent, last_due, run, drained);
    } catch (...) {
      receive_error = std::current_exception();
    }
  });
  std::exception_ptr send_error;
  std::this_thread::sleep_until(start);
  try {
    run.send_s = send_paced(sender, list, a.rate_pps, start);
  } catch (...) {
    send_error = std::current_exception();
  }
  all_sent = true;
  receiver.join();
  if (send_error) std::rethrow_exception(send_error);
  if (receive_error) std::rethrow_exception(receive_error);
  run.receive_s = std::chrono::duration<double>(drained - start).count();
  return run;
}

template <class F>
std::vector<double> each(const std::vector<UdpRun>& runs, F f) {
  std::vector<double> v;
  for (const UdpRun& r : runs) v.push_back(static_cast<double>(f(r)));
  return v;
}

// Packets the source's assembler counts missing beyond those the recording itself lacks.
std::int64_t lost_over_udp(const UdpRun& run, const DirectAssembly& direct) {
  return static_cast<std::int64_t>(run.stats.scans.lost) - static_cast<std::int64_t>(direct.stats.lost);
}

// Loss: datagrams sent but never received (exact), lost_over_udp (which misses the packets of a
// gap longer than the assembler's max_gap_s: it ends the scan instead), and the kernel's drop
// count (as last reported, with the next datagram). CPU time is per packet received.
nlohmann::json summarize(const std::vector<UdpRun>& runs, const SendList& list, const DirectAssembly& direct) {
  const double n = static_cast<double>(list.count);
  const auto lost = [&](const UdpRun& r) { return lost_over_udp(r, direct); };
  const auto unreceived = [&](const UdpRun& r) {
    return static_cast<std::int64_t>(list.count) - static_cast<std::int64_t>(r.stats.datagrams);
  };
  const auto gaps = [&](const UdpRun& r) {
    return static_cast<std::int64_t>(r.stats.scans.gaps) - static_cast<std::int64_t>(direct.stats.gaps);
  };
  const auto us_per_packet = [](const UdpRun& r, double s) {
    return 1e6 * s / static_cast<double>(r.stats.data_packets);
  };
  const auto cpu = [&](const UdpRun& r) { return us_per_packet(r, r.receiver.cpu_s); };
  const auto user = [&](const UdpRun& r) { return us_per_packet(r, r.receiver.user_s); };
  const auto system = [&](const UdpRun& r) { return us_per_packet(r, r.receiver.system_s); };
  nlohmann::json out;
  out["send_rate_pps"] = median(each(runs, [&](const UdpRun& r) { return n / r.send_s; }));
  out["receive_rate_pps"] = median(each(runs, [](const UdpRun& r) { return r.stats.data_packets / r.receive_s; }));
  out["drain_ms"] = median(each(runs, [](const UdpRun& r) { return 1e3 * (r.receive_s - r.send_s); }));
  out["received_packets"] = median(each(runs, [](const UdpRun& r) { return r.stats.data_packets; }));
  out["unreceived_packets"] = median(each(runs, unreceived));
  out["unreceived_max"] = quantile(each(runs, unreceived), 1.0);
  out["assembler_lost_packets"] = median(each(runs, lost));
  out["assembler_lost_max"] = quantile(each(runs, lost), 1.0);
  out["assembler_gaps_max"] = quantile(each(runs, gaps), 1.0);
  out["kernel_drops_max"] = quantile(each(runs, [](const UdpRun& r) { return r.stats.kernel_drops; }), 1.0);
  out["lossless_runs"] = std::count_if(runs.begin(), runs.end(), [&](const UdpRun& r) {
    return lost(r) == 0 && unreceived(r) == 0 && r.stats.kernel_drops == 0;
  });
  out["runs_as_assembled_directly"] = std::count_if(runs.begin(), runs.end(), [&](const UdpRun& r) {
    return r.scans == direct.scans && r.points == direct.points;
  });
  out["receive_cpu_us_per_packet"] = median(each(runs, cpu));
  out["receive_user_us_per_packet"] = median(each(runs, user));
  out["receive_system_us_per_packet"] = median(each(runs, system));
  out["assemble_cpu_us_per_packet"] = direct.cpu_us_per_packet;
  out["scans"] = median(each(runs, [](const UdpRun& r) { return r.scans; }));
  out["scans_direct"] = direct.scans;
  out["points_direct"] = direct.points;
  out["assembler_lost_direct"] = direct.stats.lost;  // the recording's own, as sent
  return out;
}

nlohmann::json measure_udp(const std::string& bag_path, const std::string& topic, const UdpArgs& a) {
  const SendList list = cycle_recording(read_scans(bag_path, topic), bag_path, a.packets);
  const DirectAssembly direct = assemble_directly(list, robot::sensors::Vlp16UdpOptions{}.scan, a.repeat);
  std::vector<UdpRun> runs;
  int granted_rcvbuf = 0;
  for (int r = 0; r < a.repeat; ++r) {
    runs.push_back(run_udp_once(list, a, granted_rcvbuf));
    const UdpRun& run = runs.back();
    std::cerr << "vlp16 --udp run " << r + 1 << ": " << run.stats.data_packets << " of " << list.count
              << " packets in " << run.send_s << " s, assembler lost " << lost_over_udp(run, direct)
              << ", kernel drops " << run.stats.kernel_drops << ", receiver CPU " << run.receiver.cpu_s << " s\n";
  }
  nlohmann::json out = summarize(runs, list, direct);
  out["mode"] = "udp";
  out["return_mode"] = list.mode == bag::Vlp16ReturnMode::Dual ? "dual" : "single";
  out["recording_packets"] = list.recording.size();
  out["packets"] = list.count;
  out["rate_pps"] = a.rate_pps;
  out["rcvbuf_bytes"] = granted_rcvbuf;
  out["repeat"] = a.repeat;
  return out;
}

int run_vlp16(int argc, char** argv) {
  CLI::App app{"VLP-16 packets -> scans: agreement with a reference cloud and decoding speed, or "
               "(--udp) the live receiver's throughput over loopback UDP"};
  app.option_defaults()->always_capture_default();
  app.footer(
      "Prints one JSON object. Without --udp: points (our scan), reference_points, matched_points "
      "(same packet and slot), max_error_m (3D), max_time_error_s (time since the packet's first "
      "firing, the reference's time_stamp), decode_ms_per_packet (median over --repeat decodings "
      "of every packet, scan assembly included); the reference's configuration is used: ranges "
      "0.3-300 m, azimuths 0-359 deg, cut at 0 deg.\n"
      "With --udp: the bag's packets (repeated to --packets, device times moved on each pass) sent "
      "to 127.0.0.1 at --rate and received by robot_node's Vlp16UdpSource in another thread, "
      "--repeat times; medians of send_rate_pps, receive_rate_pps, drain_ms (last sent to last "
      "taken), receive_cpu_us_per_packet (the receiving thread: socket, clock, decoding, "
      "assembly), unreceived_packets (sent, never read) and assembler_lost_packets (missing by "
      "the device clock beyond the recording's own); the worst run's unreceived, assembler lost, "
      "gaps and kernel drops; lossless_runs; runs_as_assembled_directly (scans and points as the "
      "same packets give without a socket); assemble_cpu_us_per_packet: that assembly's CPU time.");
  DecodeArgs d;
  UdpArgs u;
  bool udp = false;
  int repeat = 0;
  app.add_option("--bag", d.bag, "bag with velodyne_msgs/VelodyneScan")->required();
  app.add_option("--topic", d.topic, "VelodyneScan topic (default: the only one)");
  CLI::Option* udp_flag = app.add_flag("--udp", udp, "measure the live UDP receiver instead");
  app.add_option("--reference", d.reference, "reference PCD (x y z time_stamp); required without --udp")
      ->check(CLI::ExistingFile)
      ->excludes(udp_flag);
  app.add_option("--message", d.message,
                 "0-based VelodyneScan message in which the reference's scan ends (-1: the last)")
      ->excludes(udp_flag);
  app.add_option("--model", d.model,
                 "firing model: nebula (the reference decoder's) or manual (the VLP-16 manual's)")
      ->check(CLI::IsMember({"nebula", "manual"}))
      ->excludes(udp_flag);
  app.add_option("--repeat", repeat, "timed decodings of all packets (0: 20), or --udp runs (0: 5)")
      ->check(CLI::Range(0, 10000));
  app.add_option("--rate", u.rate_pps, "--udp: packets per second sent (0: as fast as possible)")
      ->check(CLI::Range(0.0, 1e7))
      ->needs(udp_flag);
  app.add_option("--packets", u.packets, "--udp: packets sent per run, the recording repeated")
      ->check(CLI::Range(std::size_t{1}, std::size_t{100'000'000}))
      ->needs(udp_flag);
  app.add_option("--port", u.port, "--udp: receiving port on 127.0.0.1 (0: ephemeral)")
      ->check(CLI::Range(0, 65535))
      ->needs(udp_flag);
  app.add_option("--rcvbuf", u.rcvbuf, "--udp: receive buffer asked for, bytes (the source's default)")
      ->check(CLI::Range(4096, 1 << 30))
      ->needs(udp_flag);
  CLI11_PARSE(app, argc, argv);
  if (!udp && d.reference.empty()) return app.exit(CLI::RequiredError("--reference"));
  if (udp) {
    if (repeat > 0) u.repeat = repeat;
    return bench::run_and_print("vlp16", [&] { return measure_udp(d.bag, d.topic, u); });
  }
  if (repeat > 0) d.repeat = repeat;
  return bench::run_and_print("vlp16", [&] { return measure_decoding(d); });
}
}  // namespace

COLRIO_BENCH_COMMAND("vlp16",
                     "VLP-16 packet decoding vs a reference cloud, and speed (--bag DIR "
                     "--reference PCD)",
                     run_vlp16);
