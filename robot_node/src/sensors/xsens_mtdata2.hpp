#pragma once
// Xsens MTi MTData2 messages (Xbus protocol, MT Low Level Communication Protocol, MT0101P):
//   0xFA preamble, 0xFF bus id, message id (0x36 = MTData2), LEN (uint8; 0xFF = extended: a
//   uint16 big-endian length follows), LEN payload bytes, checksum: the bytes after the
//   preamble, checksum included, sum to 0 mod 256.
// An MTData2 payload is a run of packets {XDI (uint16 BE), size (uint8), size bytes}; all values
// are big-endian. An XDI's bits 0-1 give the number format (0 float32, 1 fp1220, 2 fp1632,
// 3 float64) and bits 2-3 the coordinate system (0 ENU, 4 NED, 8 NWU).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colrio::robot::sensors {

/// The Xsens SDK's bound on an extended payload (XS_MAXDATALEN = 8192 - 7).
inline constexpr std::size_t kXbusMaxPayload = 8185;

enum class XsensCoordinates { Enu = 0x0, Ned = 0x4, Nwu = 0x8 };

/// One MTData2 message that carried both Acceleration and RateOfTurn.
struct XsensImuSample {
  std::optional<std::uint16_t> packet_counter;    ///< 0x1020; wraps at 2^16
  std::optional<std::uint32_t> sample_time_fine;  ///< 0x1060; device clock, 1e-4 s, wraps at 2^32
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  ///< 0x4020 Acceleration, m/s^2 (gravity in)
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   ///< 0x8020 RateOfTurn, rad/s
  std::optional<Eigen::Quaterniond> orientation;    ///< 0x2010 Quaternion (q0 = w), if sent
  XsensCoordinates coordinates = XsensCoordinates::Enu;  ///< of accel and gyro (they must agree)
};

/// An Xbus message that is not MTData2 (an acknowledgement, an Error), handed out on request for
/// the configuration exchange (xsens_commands.hpp). Its checksum held; nothing else is known.
struct XbusMessage {
  std::uint8_t mid = 0;
  std::vector<std::uint8_t> payload;
  std::size_t samples_before = 0;  ///< the size of the sample output when it came: its place in the stream
};

/// What the parser did with the bytes it was fed. Every byte fed is in exactly one of
/// bytes_accepted, bytes_skipped or pending().
struct XsensStats {
  std::size_t samples = 0;             ///< IMU samples output
  std::size_t other_messages = 0;      ///< Xbus messages that are not MTData2 (acks, errors)
  std::size_t bytes_accepted = 0;      ///< bytes of well-formed MTData2 messages
  std::size_t bytes_skipped = 0;       ///< all other bytes: garbage, other or rejected messages
  std::size_t bad_checksum = 0;
  std::size_t bad_length = 0;          ///< extended length beyond kXbusMaxPayload
  std::size_t bad_packets = 0;         ///< MTData2 whose packets do not tile it or are mis-sized
  std::size_t unsupported_format = 0;  ///< fp1220 / fp1632 packets (ignored), mixed coordinates
  std::size_t missing_imu = 0;         ///< MTData2 without usable Acceleration and RateOfTurn
  std::size_t non_finite = 0;          ///< a NaN or infinite value: message dropped
};

/// A streaming MTData2 reader: feed it whatever the port delivers, in any chunks; it emits one
/// sample per complete valid MTData2 message with acceleration and rate of turn. After a bad
/// checksum, length or packet layout, and after any message that is not MTData2, it resumes the
/// search one byte past that preamble. It holds at most one maximal message (kXbusMaxPayload + 7
/// bytes) between calls.
class XsensParser {
 public:
  /// Appends the samples completed by these bytes to `out`, in stream order.
  void feed(const std::uint8_t* data, std::size_t size, std::vector<XsensImuSample>& out);
  /// The same, and the other messages (checksum good, not MTData2) to `messages`.
  void feed(const std::uint8_t* data, std::size_t size, std::vector<XsensImuSample>& out,
            std::vector<XbusMessage>& messages);

  const XsensStats& stats() const { return stats_; }
  /// Bytes held for a message not yet complete.
  std::size_t pending() const { return buffer_.size(); }

 private:
  enum class Step { Message, Reject, NeedMore };
  struct Outcome {
    Step step;
    std::size_t length;  ///< of the whole message, for Message
  };
  Outcome examine(std::size_t at);
  std::size_t find_preamble(std::size_t from) const;
  bool take_message(const std::uint8_t* message, std::size_t length,
                    std::vector<XsensImuSample>& out, std::vector<XbusMessage>* messages);
  void parse(std::vector<XsensImuSample>& out, std::vector<XbusMessage>* messages);

  std::vector<std::uint8_t> buffer_;
  XsensStats stats_;
};

}  // namespace colrio::robot::sensors
