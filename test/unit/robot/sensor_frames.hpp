#pragma once
// Encoders of the serial protocols the drivers parse (robot_node/src/sensors), written from the
// documented layouts and independent of the parsers' code: frames for the parser, serial-port and
// live-sensor tests, and what a fake MTi needs to answer the driver's configuration commands.
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <vector>

#include "byte_streams.hpp"

namespace colrio::test {

inline Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

/// Xsens MTData2 (xsens_mtdata2.hpp): big-endian data packets in an Xbus message.
namespace xsens {
inline void put_be(Bytes& out, std::uint64_t value, int bytes) {
  for (int k = bytes - 1; k >= 0; --k) out.push_back(static_cast<std::uint8_t>(value >> (8 * k)));
}

inline Bytes f32s(std::initializer_list<float> values) {
  Bytes out;
  for (const float v : values) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    put_be(out, bits, 4);
  }
  return out;
}

inline Bytes f64s(std::initializer_list<double> values) {
  Bytes out;
  for (const double v : values) {
    std::uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof bits);
    put_be(out, bits, 8);
  }
  return out;
}

inline Bytes packet(std::uint16_t xdi, const Bytes& data) {
  Bytes out;
  put_be(out, xdi, 2);
  out.push_back(static_cast<std::uint8_t>(data.size()));
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

inline Bytes message(std::uint8_t mid, const Bytes& payload) {
  Bytes out = {0xFA, 0xFF, mid};
  if (payload.size() < 255) {
    out.push_back(static_cast<std::uint8_t>(payload.size()));
  } else {
    out.push_back(0xFF);
    put_be(out, payload.size(), 2);
  }
  out.insert(out.end(), payload.begin(), payload.end());
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i < out.size(); ++i) sum = static_cast<std::uint8_t>(sum + out[i]);
  out.push_back(static_cast<std::uint8_t>(-sum));
  return out;
}


inline Bytes counter_and_time(std::uint16_t counter, std::uint32_t time) {
  Bytes c, t;
  put_be(c, counter, 2);
  put_be(t, time, 4);
  return concat({packet(0x1020, c), packet(0x1060, t)});
}

// A float32 ENU message as an MTi streams it: counter, time, acceleration, rate of turn.
inline Bytes imu_message(std::uint16_t counter, std::uint32_t time) {
  return message(0x36, concat({counter_and_time(counter, time),
                               packet(0x4020, f32s({0.25f, -0.5f, 9.8125f})),
                               packet(0x8020, f32s({0.001f, -0.002f, 0.5f}))}));
}

// The same without SampleTimeFine: an MTi set to send the counter only.
inline Bytes imu_message_without_time(std::uint16_t counter) {
  Bytes c;
  put_be(c, counter, 2);
  return message(0x36, concat({packet(0x1020, c), packet(0x4020, f32s({0.25f, -0.5f, 9.8125f})),
                               packet(0x8020, f32s({0.001f, -0.002f, 0.5f}))}));
}

/// A message from the host to the device, as a fake MTi reads it.
struct Command {
  std::uint8_t mid = 0;
  Bytes payload;
};

/// Takes the complete, well-formed host messages (FA FF MID LEN payload CS, LEN < 255) from the
/// front of `pending`; bytes that cannot start one are dropped.
inline std::vector<Command> take_commands(Bytes& pending) {
  std::vector<Command> out;
  std::size_t at = 0;
  while (at < pending.size()) {
    if (pending[at] != 0xFA) {
      ++at;
      continue;
    }
    if (pending.size() - at < 5) break;
    const std::size_t length = 5u + pending[at + 3];
    if (pending.size() - at < length) break;
    std::uint8_t sum = 0;
    for (std::size_t i = at + 1; i < at + length; ++i) sum = static_cast<std::uint8_t>(sum + pending[i]);
    if (pending[at + 1] != 0xFF || sum != 0) {
      ++at;
      continue;
    }
    out.push_back({pending[at + 2], Bytes(pending.begin() + static_cast<std::ptrdiff_t>(at + 4),
                                          pending.begin() + static_cast<std::ptrdiff_t>(at + length - 1))});
    at += length;
  }
  pending.erase(pending.begin(), pending.begin() + static_cast<std::ptrdiff_t>(at));
  return out;
}

/// A cooperative MTi's answer: the acknowledgement (MID + 1); SetOutputConfiguration's carries the
/// configuration it was sent, as applied.
inline Bytes acknowledge(const Command& c) {
  return message(static_cast<std::uint8_t>(c.mid + 1), c.mid == 0xC0 ? c.payload : Bytes{});
}

inline Bytes error_message(std::uint8_t code) { return message(0x42, {code}); }
}  // namespace xsens

/// LinkTrack NodeFrame2 (linktrack_frame.hpp): little-endian, a 119-byte fixed part, 13 bytes a node.
namespace linktrack {
struct NodeSpec {
  std::uint8_t role = 1, id = 0;
  std::int32_t distance_mm = 0;
  std::uint8_t fp_raw = 0, rx_raw = 0;  // dB * -2
  std::uint32_t system_time = 0;
};

struct FrameSpec {
  std::uint8_t role = 2, id = 0;
  std::uint32_t system_time = 0, local_time = 0;
  std::uint16_t voltage_mv = 0;
  std::uint8_t eop[3] = {0, 0, 0};
  std::int32_t pos_mm[3] = {0, 0, 0};
  std::int32_t vel[3] = {0, 0, 0};  // 1e-4 m/s
  float gyro[3] = {0, 0, 0}, acc[3] = {0, 0, 0};
  std::int16_t angle_centideg[3] = {0, 0, 0};
  float quaternion[4] = {1, 0, 0, 0};
  std::vector<NodeSpec> nodes;
};

inline void put_le(Bytes& b, std::size_t at, std::uint32_t value, int bytes) {
  for (int k = 0; k < bytes; ++k) b[at + k] = static_cast<std::uint8_t>(value >> (8 * k));
}

inline void put_f32(Bytes& b, std::size_t at, float value) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof bits);
  put_le(b, at, bits, 4);
}

inline void set_checksum(Bytes& frame) {
  std::uint8_t sum = 0;
  for (std::size_t i = 0; i + 1 < frame.size(); ++i) {
    sum = static_cast<std::uint8_t>(sum + frame[i]);
  }
  frame.back() = sum;
}

inline Bytes encode(const FrameSpec& s) {
  Bytes b(120 + 13 * s.nodes.size(), 0);
  b[0] = 0x55;
  b[1] = 0x04;
  put_le(b, 2, static_cast<std::uint32_t>(b.size()), 2);
  b[4] = s.role;
  b[5] = s.id;
  put_le(b, 6, s.system_time, 4);
  for (int k = 0; k < 3; ++k) {
    b[10 + k] = s.eop[k];
    put_le(b, 13 + 3 * k, static_cast<std::uint32_t>(s.pos_mm[k]), 3);
    put_le(b, 22 + 3 * k, static_cast<std::uint32_t>(s.vel[k]), 3);
    put_f32(b, 40 + 4 * k, s.gyro[k]);
    put_f32(b, 52 + 4 * k, s.acc[k]);
    put_le(b, 76 + 2 * k, static_cast<std::uint16_t>(s.angle_centideg[k]), 2);
  }
  for (int k = 0; k < 4; ++k) put_f32(b, 82 + 4 * k, s.quaternion[k]);
  put_le(b, 102, s.local_time, 4);
  put_le(b, 116, s.voltage_mv, 2);
  b[118] = static_cast<std::uint8_t>(s.nodes.size());
  for (std::size_t i = 0; i < s.nodes.size(); ++i) {
    const std::size_t at = 119 + 13 * i;
    const NodeSpec& n = s.nodes[i];
    b[at] = n.role;
    b[at + 1] = n.id;
    put_le(b, at + 2, static_cast<std::uint32_t>(n.distance_mm), 3);
    b[at + 5] = n.fp_raw;
    b[at + 6] = n.rx_raw;
    put_le(b, at + 7, n.system_time, 4);
  }
  set_checksum(b);
  return b;
}
}  // namespace linktrack

}  // namespace colrio::test
