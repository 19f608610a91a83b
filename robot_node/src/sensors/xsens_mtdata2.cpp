#include "sensors/xsens_mtdata2.hpp"

#include <cmath>
#include <cstring>

namespace colrio::robot::sensors {
namespace {

constexpr std::uint8_t kPreamble = 0xFA;
constexpr std::uint8_t kBusId = 0xFF;  // the master device: every MTi on a serial line
constexpr std::uint8_t kMtData2 = 0x36;
constexpr std::uint8_t kExtendedLength = 0xFF;

constexpr std::uint16_t kPacketCounter = 0x1020;
constexpr std::uint16_t kSampleTimeFine = 0x1060;
constexpr std::uint16_t kQuaternion = 0x2010;
constexpr std::uint16_t kAcceleration = 0x4020;
constexpr std::uint16_t kRateOfTurn = 0x8020;
constexpr std::uint16_t kTypeMask = 0xFFF0;
constexpr std::uint16_t kFormatMask = 0x0003;
constexpr std::uint16_t kCoordinatesMask = 0x000C;
constexpr std::uint16_t kFloat32 = 0x0, kFloat64 = 0x3;

std::uint64_t big_endian(const std::uint8_t* p, std::size_t bytes) {
  std::uint64_t value = 0;
  for (std::size_t i = 0; i < bytes; ++i) value = value << 8 | p[i];
  return value;
}

double real(const std::uint8_t* p, bool float64) {
  const std::uint64_t bits = big_endian(p, float64 ? 8 : 4);
  if (float64) {
    double value = 0.0;
    std::memcpy(&value, &bits, sizeof value);
    return value;
  }
  const auto narrow = static_cast<std::uint32_t>(bits);
  float value = 0.0f;
  std::memcpy(&value, &narrow, sizeof value);
  return value;
}

// Which of the IMU's vectors one message carried, and in which coordinates.
struct Found {
  bool accel = false, gyro = false;
  std::uint16_t accel_coordinates = 0, gyro_coordinates = 0;
};

enum class Packet { Used, Ignored, Unsupported, BadSize, NonFinite };

Packet read_vector(std::uint16_t xdi, const std::uint8_t* data, std::size_t size,
                   XsensImuSample& sample, Found& found) {
  const std::uint16_t type = xdi & kTypeMask;
  const std::uint16_t format = xdi & kFormatMask;
  const std::uint16_t coordinates = xdi & kCoordinatesMask;
  if ((format != kFloat32 && format != kFloat64) || coordinates == kCoordinatesMask) {
    return Packet::Unsupported;  // fixed point, or the reserved coordinate code
  }
  const std::size_t count = type == kQuaternion ? 4 : 3;
  const std::size_t width = format == kFloat64 ? 8 : 4;
  if (size != count * width) return Packet::BadSize;
  double v[4] = {0.0, 0.0, 0.0, 0.0};
  for (std::size_t k = 0; k < count; ++k) {
    v[k] = real(data + k * width, format == kFloat64);
    if (!std::isfinite(v[k])) return Packet::NonFinite;
  }
  if (type == kQuaternion) {
    sample.orientation = Eigen::Quaterniond(v[0], v[1], v[2], v[3]);
  } else if (type == kAcceleration) {
    sample.accel = Eigen::Vector3d(v[0], v[1], v[2]);
    found.accel = true;
    found.accel_coordinates = coordinates;
  } else {
    sample.gyro = Eigen::Vector3d(v[0], v[1], v[2]);
    found.gyro = true;
    found.gyro_coordinates = coordinates;
  }
  return Packet::Used;
}

Packet read_packet(std::uint16_t xdi, const std::uint8_t* data, std::size_t size,
                   XsensImuSample& sample, Found& found) {
  if (xdi == kPacketCounter) {
    if (size != 2) return Packet::BadSize;
    sample.packet_counter = static_cast<std::uint16_t>(big_endian(data, 2));
    return Packet::Used;
  }
  if (xdi == kSampleTimeFine) {
    if (size != 4) return Packet::BadSize;
    sample.sample_time_fine = static_cast<std::uint32_t>(big_endian(data, 4));
    return Packet::Used;
  }
  const std::uint16_t type = xdi & kTypeMask;
  if (type != kQuaternion && type != kAcceleration && type != kRateOfTurn) return Packet::Ignored;
  return read_vector(xdi, data, size, sample, found);
}

// What one pass over an MTData2 payload found. Malformed when the packets do not tile the
// payload or a known packet has the wrong size: the mark of a false preamble whose checksum held
// by chance (1 in 256 for random bytes).
struct Walk {
  bool malformed = false, non_finite = false;
  std::size_t unsupported = 0;
  Found found;
};

Walk walk_packets(const std::uint8_t* payload, std::size_t size, XsensImuSample& sample) {
  Walk walk;
  for (std::size_t i = 0; i < size;) {
    if (size - i < 3 || size - i - 3 < payload[i + 2]) {
      walk.malformed = true;
      break;
    }
    const auto xdi = static_cast<std::uint16_t>(payload[i] << 8 | payload[i + 1]);
    const std::size_t packet_size = payload[i + 2];
    const Packet packet = read_packet(xdi, payload + i + 3, packet_size, sample, walk.found);
    walk.malformed = walk.malformed || packet == Packet::BadSize;
    walk.non_finite = walk.non_finite || packet == Packet::NonFinite;
    walk.unsupported += packet == Packet::Unsupported ? 1 : 0;
    i += 3 + packet_size;
  }
  return walk;
}

}  // namespace

std::size_t XsensParser::find_preamble(std::size_t from) const {
  const std::size_t size = buffer_.size();
  for (std::size_t i = from; i < size; ++i) {
    if (buffer_[i] == kPreamble && (i + 1 == size || buffer_[i + 1] == kBusId)) return i;
  }
  return size;
}

// Checks the message starting at `at` as far as the bytes held allow.
XsensParser::Outcome XsensParser::examine(std::size_t at) {
  const std::uint8_t* p = buffer_.data() + at;
  const std::size_t held = buffer_.size() - at;
  if (held < 4) return {Step::NeedMore, 0};
  std::size_t header = 4, payload = p[3];
  if (p[3] == kExtendedLength) {
    if (held < 6) return {Step::NeedMore, 0};
    header = 6;
    payload = static_cast<std::size_t>(p[4]) << 8 | p[5];
    if (payload > kXbusMaxPayload) {
      ++stats_.bad_length;
      return {Step::Reject, 0};
    }
  }
  const std::size_t length = header + payload + 1;
  if (held < length) return {Step::NeedMore, 0};
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i < length; ++i) sum = static_cast<std::uint8_t>(sum + p[i]);
  if (sum != 0) {
    ++stats_.bad_checksum;
    return {Step::Reject, 0};
  }
  return {Step::Message, length};
}

// True when the message is taken whole. Other messages and malformed MTData2 are not: a false
// preamble can pass the 8-bit checksum, and jumping over its "length" would swallow the start of
// a real message, so the search resumes one byte past the preamble instead.
bool XsensParser::take_message(const std::uint8_t* message, std::size_t length,
                               std::vector<XsensImuSample>& out, std::vector<XbusMessage>* messages) {
  const std::size_t header = message[3] == kExtendedLength ? 6 : 4;
  if (message[2] != kMtData2) {
    ++stats_.other_messages;
    if (messages) {
      messages->push_back({message[2], std::vector<std::uint8_t>(message + header, message + length - 1), out.size()});
    }
    return false;
  }
  XsensImuSample sample;
  const Walk walk = walk_packets(message + header, length - header - 1, sample);
  if (walk.malformed) {
    ++stats_.bad_packets;
    return false;
  }
  stats_.bytes_accepted += length;
  stats_.unsupported_format += walk.unsupported;
  if (walk.non_finite) {
    ++stats_.non_finite;
  } else if (!walk.found.accel || !walk.found.gyro) {
    ++stats_.missing_imu;
  } else if (walk.found.accel_coordinates != walk.found.gyro_coordinates) {
    ++stats_.unsupported_format;
  } else {
    sample.coordinates = static_cast<XsensCoordinates>(walk.found.accel_coordinates);
    out.push_back(std::move(sample));
    ++stats_.samples;
  }
  return true;
}

void XsensParser::feed(const std::uint8_t* data, std::size_t size,
                       std::vector<XsensImuSample>& out) {
  buffer_.insert(buffer_.end(), data, data + size);
  parse(out, nullptr);
}

void XsensParser::feed(const std::uint8_t* data, std::size_t size, std::vector<XsensImuSample>& out,
                       std::vector<XbusMessage>& messages) {
  buffer_.insert(buffer_.end(), data, data + size);
  parse(out, &messages);
}

void XsensParser::parse(std::vector<XsensImuSample>& out, std::vector<XbusMessage>* messages) {
  std::size_t at = 0;
  for (;;) {
    const std::size_t preamble = find_preamble(at);
    stats_.bytes_skipped += preamble - at;
    at = preamble;
    if (at == buffer_.size()) break;
    const Outcome outcome = examine(at);
    if (outcome.step == Step::NeedMore) break;
    if (outcome.step == Step::Message && take_message(buffer_.data() + at, outcome.length, out, messages)) {
      at += outcome.length;
    } else {  // the message's true extent is unknown: rescan from at + 1
      ++stats_.bytes_skipped;
      ++at;
    }
  }
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(at));
}

}  // namespace colrio::robot::sensors
