#pragma once
// The MCAP records the reader uses (https://mcap.dev/spec), parsed from one record's body: every
// field little-endian; strings and byte arrays a uint32 length then the bytes; maps and arrays a
// uint32 byte length then the entries. Every length is checked against what is left of the body;
// a field that runs past it, or trailing garbage where the spec has none, throws RecordError. A
// record may be longer than the fields we know (the spec lets later versions append fields), so
// extra bytes at the end of a record are ignored except where the length is fixed.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace colrio::bag::mcap {

/// A record that does not parse, or a chunk that does not decompress. The reader rethrows it as a
/// BagError naming the file and the record's offset.
class RecordError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// "\x89MCAP0\r\n": the first and the last 8 bytes of every MCAP file (major version 0).
inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::size_t kMagicSize = sizeof(kMagic);
/// A record starts with its opcode (uint8) and the length of its body (uint64).
inline constexpr std::size_t kRecordHeaderSize = 9;
/// The Footer's body: summary_start, summary_offset_start (uint64 each), summary_crc (uint32).
inline constexpr std::size_t kFooterBodySize = 20;

enum class Opcode : std::uint8_t {
  Header = 0x01,
  Footer = 0x02,
  Schema = 0x03,
  Channel = 0x04,
  Message = 0x05,
  Chunk = 0x06,
  MessageIndex = 0x07,
  ChunkIndex = 0x08,
  Attachment = 0x09,
  AttachmentIndex = 0x0A,
  Statistics = 0x0B,
  Metadata = 0x0C,
  MetadataIndex = 0x0D,
  SummaryOffset = 0x0E,
  DataEnd = 0x0F,
};

/// "Schema", "Chunk", ... for messages; "opcode 0x42" for one the spec does not define.
std::string opcode_name(std::uint8_t opcode);

struct HeaderRecord {
  std::string profile, library;
};

struct FooterRecord {
  std::uint64_t summary_start = 0;         ///< 0: no summary section
  std::uint64_t summary_offset_start = 0;  ///< 0: no summary offset section
  std::uint32_t summary_crc = 0;           ///< 0: not computed
};

/// The schema's `data` (the message definition text) is not kept: the reader needs only the name.
struct SchemaRecord {
  std::uint16_t id = 0;
  std::string name, encoding;
};

/// Channel metadata (rosbag2's QoS profiles) is checked for length and dropped.
struct ChannelRecord {
  std::uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
};

/// A Message record's fixed fields; the body follows them to the end of the record.
struct MessageRecord {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0, publish_time = 0;
  std::size_t data_offset = 0;  ///< where the body starts within the record's body
  std::size_t data_size = 0;
};
inline constexpr std::size_t kMessageFixedSize = 2 + 4 + 8 + 8;

/// A Chunk record's fields; its records (compressed as `compression` says) are bytes
/// [records_offset, records_offset + records_size) of the chunk record's body.
struct ChunkRecord {
  std::uint64_t message_start_time = 0, message_end_time = 0;
  std::uint64_t uncompressed_size = 0;
  std::uint32_t uncompressed_crc = 0;  ///< 0: not computed
  std::string compression;             ///< "", "lz4" or "zstd"
  std::size_t records_offset = 0, records_size = 0;
};

struct ChunkIndexRecord {
  std::uint64_t message_start_time = 0, message_end_time = 0;
  std::uint64_t chunk_start_offset = 0;  ///< file offset of the Chunk record's opcode
  std::uint64_t chunk_length = 0;        ///< the whole Chunk record, opcode and length included
  std::vector<std::uint16_t>
      channels;  ///< the keys of message_index_offsets: channels in the chunk
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0, uncompressed_size = 0;
};

struct StatisticsRecord {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0, attachment_count = 0, metadata_count = 0, chunk_count = 0;
  std::uint64_t message_start_time = 0, message_end_time = 0;
  std::vector<std::pair<std::uint16_t, std::uint64_t>> channel_message_counts;
};

struct DataEndRecord {
  std::uint32_t data_section_crc = 0;  ///< 0: not computed
};

HeaderRecord parse_header(const std::uint8_t* body, std::size_t size);
FooterRecord parse_footer(const std::uint8_t* body, std::size_t size);
SchemaRecord parse_schema(const std::uint8_t* body, std::size_t size);
ChannelRecord parse_channel(const std::uint8_t* body, std::size_t size);
MessageRecord parse_message(const std::uint8_t* body, std::size_t size);
ChunkRecord parse_chunk(const std::uint8_t* body, std::size_t size);
ChunkIndexRecord parse_chunk_index(const std::uint8_t* body, std::size_t size);
StatisticsRecord parse_statistics(const std::uint8_t* body, std::size_t size);
DataEndRecord parse_data_end(const std::uint8_t* body, std::size_t size);

/// Decompresses a chunk's records into `out` (resized to `uncompressed_size`). Throws RecordError
/// naming the compression when it is unknown, when the data does not decompress, or when it
/// decompresses to another size than stated. For "" the records are copied as they are.
void decompress_chunk(const std::string& compression, const std::uint8_t* data, std::size_t size,
                      std::uint64_t uncompressed_size, std::vector<std::uint8_t>& out);

/// One record inside a buffer (a decompressed chunk): its opcode and body.
struct RecordView {
  std::uint8_t opcode = 0;
  const std::uint8_t* body = nullptr;
  std::size_t size = 0;
  std::size_t offset = 0;  ///< of the opcode, within the buffer
};

/// Walks the records packed in a buffer, checking each length against what is left.
class RecordCursor {
 public:
  RecordCursor(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  /// The next record into `record`; false at the end. Throws RecordError for a record that runs
  /// past the buffer.
  bool next(RecordView& record);

 private:
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 0;
};

}  // namespace colrio::bag::mcap
