#pragma once
// Private to the MCAP reader: what it learns when it opens a file, before reading any message.
// The schemas and channels, and the "spans" that hold the messages (chunks, or runs of messages
// written outside chunks) with the earliest log_time in each, found either from the summary
// section's chunk indexes or by a linear scan of the data section.
#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "colrio/bag/mcap.hpp"
#include "colrio/bag/mcap_records.hpp"

namespace colrio::bag::mcap {

/// Random access to the file's bytes. Failures throw RecordError.
class Source {
 public:
  virtual ~Source() = default;
  virtual std::uint64_t size() const = 0;
  /// `n` bytes at `offset`; the caller has checked that they lie inside the file.
  virtual void read(std::uint64_t offset, void* out, std::size_t n) = 0;
};

std::unique_ptr<Source> open_file_source(const std::string& path);
std::unique_ptr<Source> memory_source(std::vector<std::uint8_t> bytes);

/// Where the sections are: magic, Header, data section, [summary], Footer, magic.
struct FileLayout {
  std::uint64_t data_begin = 0;     ///< first byte after the Header record
  std::uint64_t footer_offset = 0;  ///< the Footer record's opcode
  FooterRecord footer;
  /// The Footer record as stored: the summary CRC covers it up to summary_crc.
  std::array<std::uint8_t, kRecordHeaderSize + kFooterBodySize> footer_bytes{};
};

/// Checks both magics, the Header and the Footer. Throws RecordError saying what is wrong.
FileLayout read_layout(Source& source, const McapOptions& options);

/// Reads the records of a section [begin, end) of the file in order, one at a time, keeping the
/// CRC-32 of every byte it passes (the data section's and the summary's CRCs cover whole sections).
class RecordStream {
 public:
  RecordStream(Source& source, std::uint64_t begin, std::uint64_t end, std::uint32_t crc_seed);

  /// Reads the next record's opcode and length; false at the end of the section. Throws
  /// RecordError for a header cut off by the end, or a length past it.
  bool next();
  /// The record's body; throws RecordError when it is longer than `max_bytes`.
  void read_body(std::vector<std::uint8_t>& body, std::uint64_t max_bytes);
  /// Passes over the body (reading it, in pieces, for the CRC).
  void skip_body();

  std::uint8_t opcode() const { return opcode_; }
  std::uint64_t length() const { return length_; }
  std::uint64_t offset() const { return offset_; }  ///< of the current record's opcode
  std::uint32_t crc_before_record() const { return crc_before_; }
  std::uint32_t crc() const { return crc_; }

 private:
  void read(void* out, std::size_t n);

  Source& source_;
  std::uint64_t pos_, end_, offset_ = 0, length_ = 0;
  std::uint8_t opcode_ = 0;
  std::uint32_t crc_, crc_before_ = 0;
  bool body_pending_ = false;
};

/// A stretch of the data section that holds messages.
struct Span {
  std::uint64_t offset = 0;  ///< of a Chunk record, or of the first of a run of Message records
  std::uint64_t length = 0;  ///< the whole Chunk record, or the run's records
  bool chunk = true;
  std::uint64_t start_time = 0;         ///< no message in the span is earlier
  std::vector<std::uint16_t> channels;  ///< channels with messages in it, sorted; empty: unknown
};

struct Catalog {
  std::map<std::uint16_t, SchemaRecord> schemas;
  std::map<std::uint16_t, ChannelRecord> channels;
  std::vector<Span> spans;                                ///< by (start_time, offset)
  std::map<std::uint16_t, std::uint64_t> message_counts;  ///< per channel, where known
  std::uint64_t message_count = 0;
  std::uint64_t start_time = 0, end_time = 0;  ///< of all messages; 0, 0 when there are none

  /// Both ignore a repeated identical record and throw RecordError for an id defined twice
  /// differently; add_schema ignores schema id 0, which the spec reserves for "no schema".
  void add_schema(const SchemaRecord& schema);
  void add_channel(const ChannelRecord& channel);
};

/// The catalog from the summary section; nullopt when there is none or it cannot be trusted (a
/// CRC mismatch, a record that does not parse or does not belong there, a chunk index pointing
/// outside the data section, a channel or schema it does not declare), so that the caller scans.
std::optional<Catalog> read_summary(Source& source, const FileLayout& layout,
                                    const McapOptions& options);

/// The catalog from a linear scan of the data section (see mcap_scan.cpp). Throws RecordError
/// for a record that does not parse, a chunk that does not decompress or fails its CRC, a message
/// on a channel not declared before it, or a data-section CRC mismatch.
Catalog scan_data_section(Source& source, const FileLayout& layout, const McapOptions& options);

/// Calls visit(record) for each Schema, Channel and Message record among a chunk's records;
/// records from opcode 0x10 on are skipped (reserved for later versions and private use, as the
/// spec asks), any other is refused: a chunk holds nothing else.
template <class Visit>
void for_each_chunk_record(const std::uint8_t* data, std::size_t size, Visit&& visit) {
  RecordCursor cursor(data, size);
  RecordView record;
  while (cursor.next(record)) {
    const auto opcode = static_cast<Opcode>(record.opcode);
    if (opcode == Opcode::Schema || opcode == Opcode::Channel || opcode == Opcode::Message) {
      visit(record);
    } else if (record.opcode <= static_cast<std::uint8_t>(Opcode::DataEnd)) {
      throw RecordError("a " + opcode_name(record.opcode) +
                        " record inside a chunk's records (at byte " +
                        std::to_string(record.offset) + ")");
    }
  }
}

/// The records of the Chunk record whose body is `body`, decompressed into `scratch` (or, stored
/// uncompressed, pointing into `body`), their CRC checked when the writer set it.
struct ChunkRecords {
  ChunkRecord header;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  bool in_scratch = false;  ///< decompressed into `scratch`: `body` is no longer needed
};
ChunkRecords chunk_records(const std::vector<std::uint8_t>& body, const McapOptions& options,
                           std::vector<std::uint8_t>& scratch);

/// "at offset N: " + what, for errors.
std::string at_offset(std::uint64_t offset, const std::string& what);
/// A CRC as "0x1234abcd".
std::string crc_text(std::uint32_t crc);

}  // namespace colrio::bag::mcap
