#pragma once
// NoopLoop LinkTrack NodeFrame2, the binary frame a LinkTrack radio streams on its UART with its
// ranges to the other radios. Layout as the vendor's own parser reads it (nooploop-dev/
// nlink_unpack, nlink_linktrack_nodeframe2.c at 1b79045); all little-endian, offsets in bytes:
//     0 header 0x55          1 function mark 0x04     2 frame length (uint16, whole frame)
//     4 role (uint8)         5 id (uint8)             6 system_time (uint32, ms: the clock
//                                                      the live driver maps to host time)
//    10 eop_3d (3 x uint8, /100)                     13 pos_3d (3 x int24, /1000 m)
//    22 vel_3d (3 x int24, /10000 m/s)               31 reserved (9)
//    40 imu_gyro_3d (3 x float32)                    52 imu_acc_3d (3 x float32)
//    64 reserved (12)       76 angle_3d (3 x int16, /100 deg)
//    82 quaternion (4 x float32)                     98 reserved (4)
//   102 local_time (uint32, ms)                     106 reserved (10)
//   116 voltage (uint16, /1000 V)                   118 valid node count (uint8)
//   119 nodes, 13 bytes each: role, id, distance (int24, mm), fp_rssi, rx_rssi (uint8, dB * -2),
//       system_time (uint32, ms; not kept: bag::LinktrackNodeframe2 has no field for it),
//       reserved (2)
//   last byte: checksum = sum of all preceding bytes mod 256.
#include <cstddef>
#include <cstdint>
#include <vector>

#include <colrio/bag/messages.hpp>

namespace colrio::robot::sensors {

inline constexpr std::size_t kNodeframe2FixedBytes = 119;  ///< header to node count inclusive
inline constexpr std::size_t kNodeframe2NodeBytes = 13;
inline constexpr std::size_t kNodeframe2MaxNodes = 255;    ///< the count is one byte
inline constexpr std::size_t kNodeframe2MinBytes = kNodeframe2FixedBytes + 1;
inline constexpr std::size_t kNodeframe2MaxBytes =
    kNodeframe2FixedBytes + kNodeframe2NodeBytes * kNodeframe2MaxNodes + 1;

/// What the parser did with the bytes it was fed. Every byte fed is in exactly one of
/// bytes_accepted, bytes_skipped or pending().
struct LinkTrackStats {
  std::size_t frames = 0;          ///< NodeFrame2 frames output
  std::size_t bytes_accepted = 0;  ///< bytes of the frames output
  std::size_t bytes_skipped = 0;   ///< garbage, other frame types, rejected frames
  std::size_t bad_checksum = 0;
  std::size_t bad_length = 0;      ///< length outside [min, max] or not fixed + 13 * node count + 1
  std::size_t non_finite = 0;      ///< checksum held but a float was NaN or infinite: dropped
};

/// A streaming NodeFrame2 reader: feed it whatever the port delivers, in any chunks; it emits each
/// complete valid frame once. After a rejection it resumes the search one byte past the rejected
/// header, so a good frame hidden behind a false header is still found. It holds at most
/// kNodeframe2MaxBytes - 1 bytes between calls.
class LinkTrackParser {
 public:
  /// Appends the frames completed by these bytes to `out`, in stream order.
  void feed(const std::uint8_t* data, std::size_t size, std::vector<bag::LinktrackNodeframe2>& out);

  const LinkTrackStats& stats() const { return stats_; }
  /// Bytes held for a frame not yet complete.
  std::size_t pending() const { return buffer_.size(); }

 private:
  enum class Step { Frame, Drop, Reject, NeedMore };
  struct Outcome {
    Step step;
    std::size_t length;  ///< of the frame, for Frame and Drop
  };
  Outcome examine(std::size_t at, bag::LinktrackNodeframe2& frame);
  std::size_t find_header(std::size_t from) const;

  std::vector<std::uint8_t> buffer_;
  LinkTrackStats stats_;
};

}  // namespace colrio::robot::sensors
