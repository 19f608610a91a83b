#include "colrio/bag/mcap_records.hpp"

#include <cstring>

namespace colrio::bag::mcap {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the MCAP reader assumes a little-endian host");

// Reads the fields of one record body in order; `record` names the record in errors.
class FieldReader {
 public:
  FieldReader(const char* record, const std::uint8_t* data, std::size_t size)
      : record_(record), data_(data), size_(size) {}

  template <class T>
  T read(const char* field) {
    require(sizeof(T), field);
    T value;
    std::memcpy(&value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }

  std::string read_string(const char* field) {
    const auto n = read<std::uint32_t>(field);
    require(n, field);
    std::string text(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return text;
  }

  /// A uint32 byte length (of a map, array or byte string), checked against what is left.
  std::size_t read_length_prefix(const char* field) {
    const auto n = read<std::uint32_t>(field);
    require(n, field);
    return n;
  }

  void skip(std::size_t n, const char* field) {
    require(n, field);
    pos_ += n;
  }

  std::size_t position() const { return pos_; }
  std::size_t remaining() const { return size_ - pos_; }

 private:
  void require(std::uint64_t n, const char* field) const {
    if (n > size_ - pos_) {
      throw RecordError(std::string(record_) + " record: field " + field + " (" +
                        std::to_string(n) + " bytes) runs past the record's end (" +
                        std::to_string(size_ - pos_) + " bytes left)");
    }
  }

  const char* record_;
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 0;
};

// A map<string, string>: a uint32 byte length, then key and value strings; checked, not kept.
void skip_string_map(FieldReader& fields, const char* field) {
  const std::size_t length = fields.read_length_prefix(field);
  const std::size_t end = fields.position() + length;
  while (fields.position() < end) {
    fields.read_string(field);
    fields.read_string(field);
  }
  if (fields.position() != end) {
    throw RecordError(std::string("map ") + field + ": an entry runs past the map's byte length");
  }
}

}  // namespace

std::string opcode_name(std::uint8_t opcode) {
  static const char* const names[] = {
      "Header",     "Footer",       "Schema",        "Channel",       "Message",
      "Chunk",      "MessageIndex", "ChunkIndex",    "Attachment",    "AttachmentIndex",
      "Statistics", "Metadata",     "MetadataIndex", "SummaryOffset", "DataEnd"};
  if (opcode >= 0x01 && opcode <= 0x0F) return names[opcode - 1];
  static const char* const hex = "0123456789abcdef";
  return std::string("opcode 0x") + hex[opcode >> 4] + hex[opcode & 0xF];
}

HeaderRecord parse_header(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Header", body, size);
  HeaderRecord header;
  header.profile = fields.read_string("profile");
  header.library = fields.read_string("library");
  return header;
}

FooterRecord parse_footer(const std::uint8_t* body, std::size_t size) {
  // The footer is found by its fixed size from the end of the file, so its length is exact.
  if (size != kFooterBodySize) {
    throw RecordError("Footer record: length " + std::to_string(size) + ", expected " +
                      std::to_string(kFooterBodySize));
  }
  FieldReader fields("Footer", body, size);
  FooterRecord footer;
  footer.summary_start = fields.read<std::uint64_t>("summary_start");
  footer.summary_offset_start = fields.read<std::uint64_t>("summary_offset_start");
  footer.summary_crc = fields.read<std::uint32_t>("summary_crc");
  return footer;
}

SchemaRecord parse_schema(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Schema", body, size);
  SchemaRecord schema;
  schema.id = fields.read<std::uint16_t>("id");
  schema.name = fields.read_string("name");
  schema.encoding = fields.read_string("encoding");
  fields.skip(fields.read_length_prefix("data"), "data");
  return schema;
}

ChannelRecord parse_channel(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Channel", body, size);
  ChannelRecord channel;
  channel.id = fields.read<std::uint16_t>("id");
  channel.schema_id = fields.read<std::uint16_t>("schema_id");
  channel.topic = fields.read_string("topic");
  channel.message_encoding = fields.read_string("message_encoding");
  skip_string_map(fields, "metadata");
  return channel;
}

MessageRecord parse_message(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Message", body, size);
  MessageRecord message;
  message.channel_id = fields.read<std::uint16_t>("channel_id");
  message.sequence = fields.read<std::uint32_t>("sequence");
  message.log_time = fields.read<std::uint64_t>("log_time");
  message.publish_time = fields.read<std::uint64_t>("publish_time");
  message.data_offset = fields.position();
  message.data_size = fields.remaining();
  return message;
}

ChunkRecord parse_chunk(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Chunk", body, size);
  ChunkRecord chunk;
  chunk.message_start_time = fields.read<std::uint64_t>("message_start_time");
  chunk.message_end_time = fields.read<std::uint64_t>("message_end_time");
  chunk.uncompressed_size = fields.read<std::uint64_t>("uncompressed_size");
  chunk.uncompressed_crc = fields.read<std::uint32_t>("uncompressed_crc");
  chunk.compression = fields.read_string("compression");
  const auto records_size = fields.read<std::uint64_t>("records");
  if (records_size > fields.remaining()) {
    throw RecordError("Chunk record: records (" + std::to_string(records_size) +
                      " bytes) run past the record's end (" + std::to_string(fields.remaining()) +
                      " bytes left)");
  }
  chunk.records_offset = fields.position();
  chunk.records_size = static_cast<std::size_t>(records_size);
  return chunk;
}

ChunkIndexRecord parse_chunk_index(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("ChunkIndex", body, size);
  ChunkIndexRecord index;
  index.message_start_time = fields.read<std::uint64_t>("message_start_time");
  index.message_end_time = fields.read<std::uint64_t>("message_end_time");
  index.chunk_start_offset = fields.read<std::uint64_t>("chunk_start_offset");
  index.chunk_length = fields.read<std::uint64_t>("chunk_length");
  const std::size_t map_bytes = fields.read_length_prefix("message_index_offsets");
  constexpr std::size_t kEntry = 2 + 8;  // channel id, offset of its MessageIndex record
  if (map_bytes % kEntry != 0) {
    throw RecordError("ChunkIndex record: message_index_offsets is " + std::to_string(map_bytes) +
                      " bytes, not a multiple of " + std::to_string(kEntry));
  }
  for (std::size_t i = 0; i < map_bytes / kEntry; ++i) {
    index.channels.push_back(fields.read<std::uint16_t>("message_index_offsets"));
    fields.read<std::uint64_t>("message_index_offsets");
  }
  index.message_index_length = fields.read<std::uint64_t>("message_index_length");
  index.compression = fields.read_string("compression");
  index.compressed_size = fields.read<std::uint64_t>("compressed_size");
  index.uncompressed_size = fields.read<std::uint64_t>("uncompressed_size");
  return index;
}

StatisticsRecord parse_statistics(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("Statistics", body, size);
  StatisticsRecord stats;
  stats.message_count = fields.read<std::uint64_t>("message_count");
  stats.schema_count = fields.read<std::uint16_t>("schema_count");
  stats.channel_count = fields.read<std::uint32_t>("channel_count");
  stats.attachment_count = fields.read<std::uint32_t>("attachment_count");
  stats.metadata_count = fields.read<std::uint32_t>("metadata_count");
  stats.chunk_count = fields.read<std::uint32_t>("chunk_count");
  stats.message_start_time = fields.read<std::uint64_t>("message_start_time");
  stats.message_end_time = fields.read<std::uint64_t>("message_end_time");
  const std::size_t map_bytes = fields.read_length_prefix("channel_message_counts");
  constexpr std::size_t kEntry = 2 + 8;  // channel id, count
  if (map_bytes % kEntry != 0) {
    throw RecordError("Statistics record: channel_message_counts is " + std::to_string(map_bytes) +
                      " bytes, not a multiple of " + std::to_string(kEntry));
  }
  for (std::size_t i = 0; i < map_bytes / kEntry; ++i) {
    const auto channel = fields.read<std::uint16_t>("channel_message_counts");
    stats.channel_message_counts.emplace_back(channel,
                                              fields.read<std::uint64_t>("channel_message_counts"));
  }
  return stats;
}

DataEndRecord parse_data_end(const std::uint8_t* body, std::size_t size) {
  FieldReader fields("DataEnd", body, size);
  return DataEndRecord{fields.read<std::uint32_t>("data_section_crc")};
}

bool RecordCursor::next(RecordView& record) {
  if (pos_ == size_) return false;
  if (size_ - pos_ < kRecordHeaderSize) {
    throw RecordError("a record header at offset " + std::to_string(pos_) + " is cut off (" +
                      std::to_string(size_ - pos_) + " bytes left)");
  }
  std::uint64_t length;
  std::memcpy(&length, data_ + pos_ + 1, sizeof(length));
  const std::size_t left = size_ - pos_ - kRecordHeaderSize;
  if (length > left) {
    throw RecordError(opcode_name(data_[pos_]) + " record at offset " + std::to_string(pos_) +
                      ": length " + std::to_string(length) + " runs past the end (" +
                      std::to_string(left) + " bytes left)");
  }
  record.opcode = data_[pos_];
  record.body = data_ + pos_ + kRecordHeaderSize;
  record.size = static_cast<std::size_t>(length);
  record.offset = pos_;
  pos_ += kRecordHeaderSize + record.size;
  return true;
}

}  // namespace colrio::bag::mcap
