// libFuzzer target for the bag module: the MCAP reader, the CDR / ROS 1 readers and the message
// decoders (build: README.md in this directory; the target is colrio_bag_fuzz).
//
// An input that starts with the MCAP magic is an MCAP file, read to the end three ways: as it
// is, then "unsealed" (every chunk, data-section and summary CRC set to 0, which means "not
// computed") through the summary and by the linear scan, so mutations get past the checksums
// into the decompressors and the record parsers. Every message read is decoded by its topic's
// type. Any other input is a message body, decoded as PointCloud2, Imu and Float64MultiArray, in
// CDR and in ROS 1.
//
// The only exceptions allowed are BagError (the reader) and MessageError (the decoders); the
// stream must be in receive-time order with each topic's indices counting up from 0. Anything
// else (another exception, a crash, a sanitizer report, a broken invariant) is a failure.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "colrio/bag/mcap_records.hpp"
#include "colrio/bag/messages.hpp"

namespace {

using colrio::bag::BagError;
using colrio::bag::MessageError;
using colrio::bag::Serialization;
namespace mcap = colrio::bag::mcap;

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "bag_fuzz: %s\n", what);
  std::abort();
}

void decode(const std::string& type, Serialization format, const std::uint8_t* data,
            std::size_t size) {
  try {
    if (type == "sensor_msgs/msg/PointCloud2") colrio::bag::decode_point_cloud2(format, data, size);
    if (type == "sensor_msgs/msg/Imu") colrio::bag::decode_imu(format, data, size);
    if (type == "std_msgs/msg/Float64MultiArray") {
      colrio::bag::decode_float64_multi_array(format, data, size);
    }
  } catch (const MessageError&) {
  }
}

void decode_all_ways(const std::uint8_t* data, std::size_t size) {
  for (const Serialization format : {Serialization::Cdr, Serialization::Ros1}) {
    decode("sensor_msgs/msg/PointCloud2", format, data, size);
    decode("sensor_msgs/msg/Imu", format, data, size);
    decode("std_msgs/msg/Float64MultiArray", format, data, size);
  }
}

void read_mcap(const std::vector<std::uint8_t>& file, bool use_summary) {
  colrio::bag::McapOptions options;
  options.use_summary = use_summary;
  options.max_memory_bytes = 1u << 20;  // inputs are small; a lying size must not allocate more
  try {
    auto reader = colrio::bag::open_mcap_bytes(file, "fuzz.mcap", options);
    const auto& topics = reader->topics();
    std::vector<std::uint64_t> next_index(topics.size(), 0);
    colrio::bag::BagMessage message;
    std::int64_t last_time = 0;
    bool first = true;
    while (reader->next(message)) {
      if (message.topic >= topics.size()) fail("message on a topic out of range");
      if (message.index != next_index[message.topic]++) fail("topic index does not count up");
      const auto time = static_cast<std::uint64_t>(message.receive_time_ns);  // MCAP's log_time
      if (!first && time < static_cast<std::uint64_t>(last_time))
        fail("messages out of time order");
      first = false;
      last_time = message.receive_time_ns;
      const auto& topic = topics[message.topic];
      decode(topic.type, topic.serialization, message.data.data(), message.data.size());
    }
  } catch (const BagError&) {
  }
}

void put_zero_u32(std::uint8_t* p) { std::memset(p, 0, 4); }

// The same file with every CRC set to 0 ("not computed"). Walks the top-level records as far as
// they parse; the footer's CRC sits at a fixed distance from the end.
std::vector<std::uint8_t> unsealed(std::vector<std::uint8_t> file) {
  constexpr std::size_t kFooterCrcFromEnd = mcap::kMagicSize + 4;
  if (file.size() >= mcap::kMagicSize + kFooterCrcFromEnd) {
    put_zero_u32(&file[file.size() - kFooterCrcFromEnd]);
  }
  mcap::RecordCursor cursor(file.data() + mcap::kMagicSize, file.size() - mcap::kMagicSize);
  mcap::RecordView record;
  try {
    while (cursor.next(record)) {
      auto* body = const_cast<std::uint8_t*>(record.body);
      constexpr std::size_t kChunkCrcAt = 3 * 8;  // after start time, end time, uncompressed size
      const auto opcode = static_cast<mcap::Opcode>(record.opcode);
      if (opcode == mcap::Opcode::Chunk && record.size >= kChunkCrcAt + 4) {
        put_zero_u32(body + kChunkCrcAt);
      }
      if (opcode == mcap::Opcode::DataEnd && record.size >= 4) {
        put_zero_u32(body);
      }
    }
  } catch (const mcap::RecordError&) {
  }
  return file;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size >= mcap::kMagicSize && std::memcmp(data, mcap::kMagic, mcap::kMagicSize) == 0) {
    const std::vector<std::uint8_t> file(data, data + size);
    read_mcap(file, true);
    const std::vector<std::uint8_t> open = unsealed(file);
    read_mcap(open, true);
    read_mcap(open, false);
    return 0;
  }
  decode_all_ways(data, size);
  return 0;
}
