#pragma once
// Velodyne VLP-16 (and Puck LITE, product id 0x22) data packets -> returns, and returns -> one
// scan per revolution, for bags that record velodyne_msgs/VelodyneScan instead of PointCloud2.
//
// Packet (1206 bytes): 12 blocks of {0xFF 0xEE, uint16 azimuth in 0.01 deg, 32 x {uint16 distance
// in 2 mm, uint8 intensity}}, then uint32 device time (microseconds past the hour, of the packet's
// first firing), return-mode byte (0x37 strongest, 0x38 last, 0x39 dual) and product id. A block
// holds two firing sequences of the 16 lasers, 2.304 us apart, sequences 55.296 us apart. In dual
// mode blocks come in pairs (2k, 2k+1) holding two returns of the same two sequences.
//
// Conventions (those of tier4/nebula, whose decoded cloud of a real VLP-16 bag is the reference
// the tests compare with, ../shared/data/rosbag2/):
// - Frame: x = d cos(el) cos(az), y = -d cos(el) sin(az), z = d sin(el): x toward azimuth 0, z up
//   the spin axis, azimuth growing clockwise seen from above. Laser l has elevation -15 + 2 l deg
//   for even l, 2 l - 1 deg for odd l (-15, 1, -13, 3, ... 15); no per-laser offsets (the
//   reference and the drivers' stock VLP-16 calibration apply none). ring = laser by elevation,
//   0 = lowest (-15 deg).
// - Each return's azimuth is its block's, advanced toward the next azimuth by its firing time
//   within the block, rounded to the sensor's 0.01 deg (so sin/cos come from a table).
// - Distance 0 is no return. In dual mode a second return at the same distance as the first is
//   the same echo and is left out; the first is then Identical.
// - A scan starts where the returns' azimuth passes the cut azimuth: a revolution's returns go to
//   one scan even when the recorder's VelodyneScan messages split the revolution elsewhere.
// - Times: within a scan from the device clock (exact spacing, no network jitter; the hour wrap
//   handled); the scan's absolute stamp from the recorder's packet stamps, taken (as nebula does)
//   as the time of the packet's first firing.
//
// The reference cloud is one whole revolution, cut to cut at 0 deg: from the cut in the bag's 3rd
// message's last packet to the cut in the 4th's (nebula emits the first, partial revolution too,
// but it is not the reference). Its configuration: ranges (0.3, 300) m, azimuths [0, 359] deg.
// The reference's time_stamp field is uint32 nanoseconds since the first firing of the point's own
// packet: nebula's test passed each packet's stamp in whole seconds, so the scan-relative part
// cancels. Its firing schedule and its dual-mode azimuths differ from the manual's (see
// Vlp16FiringModel::NebulaReference); everything else above it shares.
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "colrio/bag/messages.hpp"
#include "colrio/geometry/point_cloud.hpp"

namespace colrio::bag {

constexpr std::size_t kVlp16PacketBytes = 1206;

enum class Vlp16ReturnMode : std::uint8_t { Strongest = 0x37, Last = 0x38, Dual = 0x39 };

/// Which echo a return is. In dual mode "first" is the nearer of the firing's two returns and
/// "strongest" the one with the higher intensity (the nearer on a tie).
enum class Vlp16ReturnType : std::uint8_t {
  Strongest,       ///< single-return mode 0x37
  Last,            ///< single-return mode 0x38
  Identical,       ///< dual mode: the firing's only distinct echo
  FirstStrongest,  ///< dual mode, two echoes: the nearer, also the stronger
  FirstWeak,       ///< dual mode, two echoes: the nearer, the weaker
  LastStrongest,   ///< dual mode, two echoes: the farther, the stronger
  LastWeak,        ///< dual mode, two echoes: the farther, the weaker
};

/// Which azimuth and time each firing gets.
enum class Vlp16FiringModel : std::uint8_t {
  /// The VLP-16 manual: sequence s of block b fires (2 b + s) * 55.296 us after the packet's first
  /// firing in single-return mode, (2 floor(b / 2) + s) * 55.296 us in dual mode (a pair is one
  /// pair of sequences), laser l 2.304 l us later; the azimuth is interpolated toward the next
  /// block's (dual: the next pair's), the last block (pair) extrapolated with the previous step.
  Manual,
  /// What tier4/nebula's Vlp16Decoder computed for its ground-truth cloud, kept so that this
  /// decoder can be checked against that reference point by point. It differs from Manual in
  /// three ways, all its own: the single-return schedule for dual packets too (times up to 1.3 ms
  /// in a 0.66 ms packet); no interpolation in the last block (dual: the last pair); in dual mode
  /// odd blocks 1..9 at the next pair's azimuth. On the reference bag 2656 of its 14831 points
  /// (18 %) sit up to 0.40 deg from where Manual puts them (4.6 cm at 14 m); the other 82 % agree
  /// to 1 um. Use Manual for real work.
  NebulaReference,
};

struct Vlp16Options {
  double min_range_m = 0.0;  ///< returns at or nearer than this are left out
  double max_range_m = std::numeric_limits<double>::infinity();  ///< at or beyond: left out
  /// Kept azimuths, degrees: [start, end], wrapping through 0 when start > end.
  double fov_start_deg = 0.0, fov_end_deg = 360.0;
  double cut_azimuth_deg = 0.0;  ///< where one scan ends and the next begins
  Vlp16FiringModel firing_model = Vlp16FiringModel::Manual;
  /// Packets held back to put reordered ones into device-time order (0: none held).
  std::size_t reorder_window = 8;
  /// A device-time gap longer than this between two packets ends the scan (lost revolution).
  double max_gap_s = 0.1;
  /// Per laser (by firing index 0..15, not by ring), metres added to z: the height of the laser's
  /// optical centre above the sensor's origin, where a unit's calibration states one. Zero by
  /// default, as the reference cloud and the drivers' stock VLP-16 calibration have it.
  std::array<float, 16> vertical_offset_m{};
};

/// One return, as the packet decoder produces it.
struct Vlp16Point {
  Eigen::Vector3f xyz = Eigen::Vector3f::Zero();  ///< metres, sensor frame (above)
  float distance_m = 0.0f;
  float time_s = 0.0f;           ///< since the packet's first firing (by the firing model)
  std::uint16_t azimuth_cdeg = 0;  ///< firing azimuth, 0.01 deg, 0 .. 35999
  std::uint16_t slot = 0;          ///< block * 32 + sequence * 16 + laser: where it is in the packet
  std::uint8_t ring = 0;           ///< 0 = lowest beam
  std::uint8_t intensity = 0;
  Vlp16ReturnType return_type = Vlp16ReturnType::Strongest;
};

struct Vlp16PacketInfo {
  std::uint32_t device_time_us = 0;  ///< microseconds past the hour, of the first firing
  Vlp16ReturnMode return_mode = Vlp16ReturnMode::Strongest;
};

/// Checks a packet without decoding it: size 1206, every block flag 0xFFEE, azimuths below 36000,
/// a known return mode, product id 0x22, device time below one hour. Throws MessageError naming the
/// first problem.
Vlp16PacketInfo check_vlp16_packet(const std::uint8_t* data, std::size_t size);

/// Checks and decodes one packet, appending its returns within range (not filtered by azimuth) to
/// `out` in firing order (block, sequence, laser).
Vlp16PacketInfo decode_vlp16_packet(const std::uint8_t* data, std::size_t size,
                                    const Vlp16Options& options, std::vector<Vlp16Point>& out);

/// One revolution's returns.
struct Vlp16Scan {
  std::int64_t stamp_ns = 0;   ///< absolute time of the first point
  geometry::PointCloud cloud;  ///< xyz, intensity, ring, time (s since the first point)
  std::vector<Vlp16ReturnType> return_type;  ///< per point
  std::vector<std::uint32_t> packet;         ///< per point: index into `packets`
  std::vector<std::uint16_t> slot;           ///< per point: Vlp16Point::slot
  struct Packet {
    std::int64_t stamp_ns = 0;         ///< as recorded
    std::uint32_t device_time_us = 0;  ///< the packet's own clock
    double time_s = 0.0;  ///< its first firing, seconds after the scan's first point (can be < 0)
  };
  std::vector<Packet> packets;  ///< the packets its points came from, in device-time order
  bool starts_at_cut = false;   ///< false for a stream's first scan and after a gap
  bool ends_at_cut = false;     ///< false for the remainder finish() returns and before a gap
};

struct Vlp16Stats {
  std::uint64_t packets = 0;    ///< accepted (decoded) packets
  std::uint64_t lost = 0;       ///< packets missing by the device clock
  std::uint64_t reordered = 0;  ///< arrived out of order and were put back in place
  std::uint64_t late = 0;       ///< arrived after their place was released: left out
  std::uint64_t duplicate = 0;  ///< same device time as one already taken: left out
  std::uint64_t gaps = 0;       ///< scans ended by a gap longer than max_gap_s
  std::uint64_t scans = 0;      ///< scans handed out
};

/// Streams packets (in recorded order, across VelodyneScan messages) into scans.
class Vlp16ScanAssembler {
 public:
  explicit Vlp16ScanAssembler(Vlp16Options options = {});

  /// Adds one packet stamped `stamp_ns` by the recorder; scans it completes are appended to `done`.
  /// A bad packet throws MessageError and leaves the assembler as it was, so the caller may skip it.
  void add_packet(const std::uint8_t* data, std::size_t size, std::int64_t stamp_ns,
                  std::vector<Vlp16Scan>& done);
  void add(const VelodyneScan& message, std::vector<Vlp16Scan>& done);

  /// End of the stream: releases the held packets and appends the unfinished scan, if any.
  void finish(std::vector<Vlp16Scan>& done);

  const Vlp16Stats& stats() const { return stats_; }

 private:
  struct Held {
    std::int64_t device_us = 0;  // device time unwrapped over hours
    std::int64_t stamp_ns = 0;
    std::array<std::uint8_t, kVlp16PacketBytes> data{};
  };
  void release(const Held& packet, std::vector<Vlp16Scan>& done);
  void count_lost(std::int64_t device_us, Vlp16ReturnMode mode);
  void append(const Vlp16Point& point, const Held& packet, std::vector<Vlp16Scan>& done);
  void close_scan(bool at_cut, std::vector<Vlp16Scan>& done);
  bool in_fov(std::uint16_t azimuth_cdeg) const;

  Vlp16Options options_;
  Vlp16Stats stats_;
  std::deque<Held> held_;  // sorted by device time
  std::int64_t last_received_us_ = 0, last_released_us_ = 0;
  bool received_any_ = false, released_any_ = false;
  std::vector<Vlp16Point> points_;  // scratch: one packet's returns
  Vlp16Scan scan_;                  // being assembled
  std::int64_t scan_first_packet_us_ = 0;  // device time of the packet of the scan's first point
  double scan_first_offset_s_ = 0.0;       // that point's time in its packet
  std::int64_t scan_last_packet_us_ = -1;  // device time of scan_.packets.back()
  long last_phased_cdeg_ = -1;  // previous return's azimuth from the cut; -1: none yet
  bool next_starts_at_cut_ = false;
};

}  // namespace colrio::bag
