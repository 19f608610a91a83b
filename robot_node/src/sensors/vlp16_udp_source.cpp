#include "sensors/vlp16_udp_source.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "colrio/bag/bag_error.hpp"
#include "sensors/sensor_uri.hpp"

namespace colrio::robot::sensors {
namespace {

constexpr std::int64_t kHourUs = 3600LL * 1000000LL, kHourNs = kHourUs * 1000;
constexpr double kSequenceUs = 55.296;  // one firing sequence of the 16 lasers

// From a packet's first firing to the end of its last sequence: the earliest it can be sent.
std::int64_t packet_span_ns(bag::Vlp16ReturnMode mode) {
  const int sequences = mode == bag::Vlp16ReturnMode::Dual ? 12 : 24;
  return std::llround(sequences * kSequenceUs * 1e3);
}

std::int64_t to_ns(double seconds) { return std::llround(seconds * 1e9); }

void check_options(const Vlp16ClockOptions& o) {
  if (!(o.window_s > 0.0 && o.window_s <= 3600.0)) {
    throw std::invalid_argument("Vlp16ClockOptions: window_s must lie in (0, 3600]");
  }
  if (!(o.transport_latency_s >= 0.0 && o.transport_latency_s < 1.0)) {
    throw std::invalid_argument("Vlp16ClockOptions: transport_latency_s must lie in [0, 1)");
  }
  if (!(o.max_delay_s > 0.0 && o.max_delay_s <= 3600.0) || o.jump_packets < 1) {
    throw std::invalid_argument("Vlp16ClockOptions: need max_delay_s in (0, 3600] and jump_packets >= 1");
  }
}

// Device times in microseconds past the hour: a counter of 1 us ticks that wraps at the hour.
DeviceClockOptions device_clock_options(const Vlp16ClockOptions& o) {
  check_options(o);
  DeviceClockOptions d;
  d.tick_ns = 1000;
  d.wrap_ticks = static_cast<std::uint64_t>(kHourUs);
  d.window_s = o.window_s;
  d.max_delay_s = o.max_delay_s;
  d.jump_packets = o.jump_packets;
  return d;
}

}  // namespace

Vlp16Clock::Vlp16Clock(Vlp16ClockOptions options) : options_(options), clock_(device_clock_options(options_)) {}

bool Vlp16Clock::settled() const { return options_.mode == Vlp16TimeMode::pps || clock_.settled(); }

std::int64_t Vlp16Clock::map(std::uint32_t device_time_us, bag::Vlp16ReturnMode mode,
                             std::int64_t receive_ns) {
  if (options_.mode == Vlp16TimeMode::pps) return map_pps(device_time_us, receive_ns);
  // The packet left the sensor no earlier than its last sequence's end (plus the link's latency).
  const std::int64_t sent_by_ns = receive_ns - packet_span_ns(mode) - to_ns(options_.transport_latency_s);
  return clock_.map(device_time_us, sent_by_ns);
}

std::int64_t Vlp16Clock::map_pps(std::uint32_t device_time_us, std::int64_t receive_ns) const {
  // Floor division: receive_ns is positive for any real clock, but keep it right regardless.
  std::int64_t hour = receive_ns / kHourNs;
  if (receive_ns % kHourNs < 0) --hour;
  std::int64_t t = hour * kHourNs + static_cast<std::int64_t>(device_time_us) * 1000;
  if (t - receive_ns > kHourNs / 2) t -= kHourNs;
  if (receive_ns - t > kHourNs / 2) t += kHourNs;
  return t;
}

Vlp16UdpOptions parse_vlp16_udp_uri(const std::string& text) {
  const SensorUri uri = parse_sensor_uri(text, {"time", "rcvbuf"});
  if (uri.scheme != "vlp16-udp") {
    throw SensorUriError("sensor source '" + text + "': scheme '" + uri.scheme + "' is not vlp16-udp");
  }
  Vlp16UdpOptions options;
  try {
    const bool port_given = uri.address.find(':') != std::string::npos;
    options.bind = parse_ipv4_endpoint(port_given ? uri.address : uri.address + ":2368");
  } catch (const std::invalid_argument& e) {
    throw SensorUriError("sensor source '" + text + "': " + e.what());
  }
  const auto time = uri.params.find("time");
  if (time != uri.params.end()) {
    if (time->second != "free_running" && time->second != "pps") {
      throw SensorUriError("sensor source '" + text + "': time=" + time->second + " is not free_running or pps");
    }
    options.clock.mode = time->second == "pps" ? Vlp16TimeMode::pps : Vlp16TimeMode::free_running;
  }
  options.receive_buffer_bytes =
      static_cast<int>(integer_param(uri, "rcvbuf", options.receive_buffer_bytes, 4096, 1L << 30));
  return options;
}

Vlp16UdpSource::Vlp16UdpSource(const Vlp16UdpOptions& options)
    : socket_(options.bind, options.receive_buffer_bytes),
      assembler_(options.scan),
      clock_(options.clock),
      max_gap_s_(options.scan.max_gap_s),
      last_packet_(std::chrono::steady_clock::now()) {}

std::optional<bag::Vlp16Scan> Vlp16UdpSource::next_scan(std::chrono::nanoseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + std::min<std::chrono::nanoseconds>(timeout, std::chrono::hours(24));
  while (ready_.empty()) {
    const auto left = std::max(deadline - std::chrono::steady_clock::now(),
                               std::chrono::steady_clock::duration::zero());
    const std::optional<Datagram> datagram = socket_.receive(buffer_, sizeof buffer_, left);
    if (!datagram) {
      flush_if_quiet();
      if (ready_.empty()) return std::nullopt;
      break;
    }
    take(*datagram);
  }
  bag::Vlp16Scan scan = std::move(ready_.front());
  ready_.pop_front();
  return scan;
}

void Vlp16UdpSource::take(const Datagram& datagram) {
  ++stats_.datagrams;
  if (datagram.bytes != bag::kVlp16PacketBytes) {
    ++stats_.wrong_size;
    return;
  }
  try {
    // Checked before the clock sees it: a corrupt device time must not move the estimate.
    const bag::Vlp16PacketInfo info = bag::check_vlp16_packet(buffer_, datagram.bytes);
    const std::int64_t stamp_ns = clock_.map(info.device_time_us, info.return_mode, datagram.host_time_ns);
    assembler_.add_packet(buffer_, datagram.bytes, stamp_ns, done_);
  } catch (const bag::MessageError& e) {
    ++stats_.decode_errors;
    last_decode_error_ = std::string("from ") + to_string(datagram.from) + ": " + e.what();
    return;
  }
  ++stats_.data_packets;
  holding_ = true;
  last_packet_ = std::chrono::steady_clock::now();
  for (bag::Vlp16Scan& scan : done_) ready_.push_back(std::move(scan));
  done_.clear();
}

void Vlp16UdpSource::flush_if_quiet() {
  const std::chrono::duration<double> quiet = std::chrono::steady_clock::now() - last_packet_;
  if (holding_ && quiet.count() > max_gap_s_) release_held();
}

void Vlp16UdpSource::release_held() {
  assembler_.finish(done_);
  holding_ = false;
  for (bag::Vlp16Scan& scan : done_) ready_.push_back(std::move(scan));
  done_.clear();
}

void Vlp16UdpSource::finish(std::vector<bag::Vlp16Scan>& done) {
  release_held();
  for (bag::Vlp16Scan& scan : ready_) done.push_back(std::move(scan));
  ready_.clear();
}

Vlp16UdpStats Vlp16UdpSource::stats() const {
  Vlp16UdpStats s = stats_;
  s.kernel_drops = socket_.kernel_drops();
  s.scans = assembler_.stats();
  return s;
}

}  // namespace colrio::robot::sensors
