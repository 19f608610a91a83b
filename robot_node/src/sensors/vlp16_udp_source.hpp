#pragma once
// A live Velodyne VLP-16: its UDP data packets (1206 bytes, port 2368 by default) in, one scan per
// revolution out, each stamped with the host time (CLOCK_REALTIME) of its first point.
//
// Packets go through bag::Vlp16ScanAssembler (colrio/bag/vlp16.hpp), which puts lost, reordered
// and duplicated packets right by the device clock and cuts revolutions at an azimuth. Points'
// times within a scan come from that device clock: exact, free of network jitter. This file adds
// the socket and the one thing a bag has that a live stream lacks: an absolute time per packet.
//
// Time mapping. Each packet carries its first firing's time in microseconds past the hour by the
// sensor's clock. The scan's stamp is the stamp given to add_packet for its first point's packet
// (plus that point's time in the packet), so that stamp must be the first firing in host time.
// - Free running (no PPS, the default): the sensor's clock counts from power-up; its "hour" is
//   arbitrary, so the offset host - device must be measured: by a DeviceClock (device_clock.hpp),
//   the minimum of (receive - device) over a window, which rejects the network's, the NIC's and
//   the kernel's varying delays (0.1 to several ms) and follows the crystals' drift. What is the
//   VLP-16's own: device times are microseconds past the hour (3599999999 -> 0 continues, not
//   jumps), and a packet is complete only at the end of its last firing sequence (1.327 ms after
//   its first in single-return mode, 0.664 ms in dual), which is subtracted from the receive
//   time. The rest of the smallest delay (wire and stack, about 0.1 ms on a direct link) remains
//   as a bias unless given as transport_latency_s. The kernel's arrival stamps (udp_socket.hpp)
//   keep the reader's own delays out.
// - PPS (sensor synchronised to GPS by its PPS and NMEA input): device time is true UTC
//   microseconds past the hour, so the stamp is the start of an hour plus device time: the hour
//   nearest the receive time, so that a packet fired just before a full hour and received just
//   after it maps to the hour before. The host clock must follow UTC to well within 30 minutes.
#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "colrio/bag/vlp16.hpp"
#include "sensors/device_clock.hpp"
#include "sensors/udp_socket.hpp"

namespace colrio::robot::sensors {

enum class Vlp16TimeMode { free_running, pps };

struct Vlp16ClockOptions {
  Vlp16TimeMode mode = Vlp16TimeMode::free_running;
  double window_s = 2.0;  ///< free running: the minimum is taken over this much receive time
  /// Free running: the delay from a packet's completion to its arrival stamp on an idle link, if
  /// measured (seconds); left in the stamps as a constant bias otherwise.
  double transport_latency_s = 0.0;
  /// Free running: jump_packets consecutive packets (at distinct arrival times) more than
  /// max_delay_s later than the estimate say the device clock stepped back (a restart, a PPS
  /// lock): the estimate starts again. Fewer are strays, mapped by the estimate, which they do
  /// not change (DeviceClockOptions).
  double max_delay_s = 0.5;
  int jump_packets = 3;
};

/// Device time -> host time for one sensor's packets, as the comment above describes.
class Vlp16Clock {
 public:
  explicit Vlp16Clock(Vlp16ClockOptions options = {});

  /// Host time (ns, CLOCK_REALTIME) of the first firing of a packet stamped `device_time_us` by
  /// the sensor (below one hour), in `mode`, that arrived at `receive_ns`.
  std::int64_t map(std::uint32_t device_time_us, bag::Vlp16ReturnMode mode, std::int64_t receive_ns);

  /// Free running: the window has been filled once since the start (or a clock step), so the
  /// estimate has seen window_s of packets. Always true in PPS mode.
  bool settled() const;
  /// Free running: host - device, ns, as currently estimated (0 before the first packet).
  std::int64_t offset_ns() const { return clock_.offset_ns(); }
  std::uint64_t clock_steps() const { return clock_.clock_steps(); }  ///< restarts of the estimate
  DeviceClockStats stats() const { return clock_.stats(); }            ///< free running

 private:
  std::int64_t map_pps(std::uint32_t device_time_us, std::int64_t receive_ns) const;

  Vlp16ClockOptions options_;
  DeviceClock clock_;  // microseconds wrapping at the hour
};

struct Vlp16UdpOptions {
  Ipv4Endpoint bind{0, 2368};            ///< the VLP-16's default data port, any address
  int receive_buffer_bytes = 8 << 20;    ///< a few seconds of packets, with the kernel's overhead
  bag::Vlp16Options scan;                ///< decoding and scan assembly
  Vlp16ClockOptions clock;
};

struct Vlp16UdpStats {
  std::uint64_t datagrams = 0;      ///< received, of any size
  std::uint64_t data_packets = 0;   ///< well-formed data packets given to the assembler
  std::uint64_t wrong_size = 0;     ///< not 1206 bytes (e.g. 512-byte position packets): ignored
  std::uint64_t decode_errors = 0;  ///< 1206 bytes that do not check (bad flag, product...): skipped
  std::uint32_t kernel_drops = 0;   ///< dropped by the kernel: the socket buffer was full
  bag::Vlp16Stats scans;            ///< the assembler's: lost, reordered, late, duplicate, gaps...
};

/// "vlp16-udp://ADDR[:PORT][?time=free_running|pps&rcvbuf=BYTES]" (sensor_uri.hpp) -> options:
/// the address to bind (0.0.0.0: any; port 2368 when not given), the time mode, the receive
/// buffer to ask for; scan options at their defaults. Throws SensorUriError quoting the text.
Vlp16UdpOptions parse_vlp16_udp_uri(const std::string& text);

/// One sensor's data port. Not thread-safe: one thread calls next_scan (it blocks up to its
/// timeout in the socket); hand the scans to other threads by queue.
class Vlp16UdpSource {
 public:
  /// Binds the socket; throws std::runtime_error naming the address if it cannot, and
  /// std::invalid_argument for bad scan or clock options.
  explicit Vlp16UdpSource(const Vlp16UdpOptions& options = {});

  /// The next complete revolution, waiting at most `timeout` for the packets that finish it.
  /// A scan leaves the assembler a few packets (its reorder window) after its last one arrives.
  /// When the stream has been quiet for longer than scan.max_gap_s, the packets held back and the
  /// unfinished scan are handed out, so that a sensor that stops does not keep its last scan.
  std::optional<bag::Vlp16Scan> next_scan(std::chrono::nanoseconds timeout);
  /// Ends the stream: every scan ready or held, appended to `done` (e.g. at shutdown).
  void finish(std::vector<bag::Vlp16Scan>& done);

  Vlp16UdpStats stats() const;
  const UdpSocket& socket() const { return socket_; }
  const Vlp16Clock& clock() const { return clock_; }
  /// The text of the last decode error (empty if none), for the log.
  const std::string& last_decode_error() const { return last_decode_error_; }

 private:
  void take(const Datagram& datagram);
  void flush_if_quiet();
  void release_held();  // the assembler's held packets and unfinished scan -> ready_

  UdpSocket socket_;
  bag::Vlp16ScanAssembler assembler_;
  Vlp16Clock clock_;
  double max_gap_s_;
  Vlp16UdpStats stats_;
  std::string last_decode_error_;
  std::vector<bag::Vlp16Scan> done_;  // scratch for the assembler
  std::deque<bag::Vlp16Scan> ready_;
  bool holding_ = false;  // packets went to the assembler since it was last finished
  std::chrono::steady_clock::time_point last_packet_;
  std::uint8_t buffer_[2048] = {};  // more than 1206, so that oversized datagrams show as such
};

}  // namespace colrio::robot::sensors
