// velodyne_msgs/VelodyneScan: std_msgs/Header header, VelodynePacket[] packets; VelodynePacket:
// time stamp, uint8[1206] data (a fixed array: no length on the wire). Written once over the
// reader type, like the other decoders (message_decoders.cpp).
#include <array>
#include <cstring>
#include <string>
#include <type_traits>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/cdr.hpp"
#include "colrio/bag/messages.hpp"
#include "colrio/bag/ros1_wire.hpp"

namespace colrio::bag {
namespace {

template <class Reader>
constexpr bool kIsRos1 = std::is_same_v<Reader, Ros1Reader>;

constexpr std::size_t kPacketDataBytes = std::tuple_size_v<decltype(VelodyneScan::Packet::data)>;
constexpr std::size_t kMinPacketBytes = 4 + 4 + kPacketDataBytes;  // stamp, data

// builtin_interfaces/Time {int32 sec, uint32 nanosec}; ROS 1 time {uint32 sec, uint32 nsec}.
template <class Reader>
std::int64_t read_time_ns(Reader& in) {
  const std::int64_t sec = kIsRos1<Reader> ? std::int64_t{in.template read<std::uint32_t>()}
                                           : std::int64_t{in.template read<std::int32_t>()};
  const std::uint32_t nanosec = in.template read<std::uint32_t>();
  if (nanosec >= 1000000000u) {
    throw MessageError("stamp has " + std::to_string(nanosec) +
                       " nanoseconds (must be below 1e9)");
  }
  return sec * 1000000000 + nanosec;  // |sec| < 2^32: cannot overflow int64
}

// std_msgs/Header; ROS 1 puts a uint32 seq first, which nothing reads.
template <class Reader>
Header read_header(Reader& in) {
  if constexpr (kIsRos1<Reader>) in.template read<std::uint32_t>();
  Header header;
  header.stamp_ns = read_time_ns(in);
  header.frame_id = in.read_string();
  return header;
}

template <class Reader>
VelodyneScan read_velodyne_scan(Reader& in) {
  VelodyneScan scan;
  scan.header = read_header(in);
  // The count is checked against the bytes left, so a corrupt one cannot ask for a huge vector.
  scan.packets.resize(in.read_length(kMinPacketBytes));
  for (std::size_t i = 0; i < scan.packets.size(); ++i) {
    VelodyneScan::Packet& packet = scan.packets[i];
    try {
      packet.stamp_ns = read_time_ns(in);
      std::memcpy(packet.data.data(), in.read_bytes(kPacketDataBytes), kPacketDataBytes);
    } catch (const MessageError& e) {
      throw MessageError("packet " + std::to_string(i) + ": " + e.what());
    }
  }
  // CDR writers may pad the body to a multiple of 4 bytes; anything more is another definition.
  const std::size_t allowed = kIsRos1<Reader> ? 0 : 3;
  if (in.remaining() > allowed) {
    throw MessageError(std::to_string(in.remaining()) +
                       " bytes left after the last packet: the recorded type's definition differs");
  }
  return scan;
}

}  // namespace

VelodyneScan decode_velodyne_scan(Serialization format, const std::uint8_t* data, std::size_t size) {
  try {
    if (format == Serialization::Cdr) {
      CdrReader in(data, size);
      return read_velodyne_scan(in);
    }
    Ros1Reader in(data, size);
    return read_velodyne_scan(in);
  } catch (const MessageError& e) {
    throw MessageError(std::string("velodyne_msgs/VelodyneScan: ") + e.what());
  }
}

}  // namespace colrio::bag
