// The linear scan of an MCAP data section, for a file without a summary (or with one that cannot
// be trusted). It is an index pass: every record in file order, each chunk decompressed and
// dropped again (one at a time), noting the schemas, channels, message counts and, per chunk or
// run of loose messages, the earliest log_time. The reading then takes those spans by earliest
// message and merges the ones whose times overlap, exactly as with chunk indexes, so messages come
// out in log_time order even where the file does not store them in order, holding in memory only
// the spans whose time ranges overlap.
#include <algorithm>
#include <set>

#include "colrio/io/dataset.hpp"
#include "mcap_index.hpp"

namespace colrio::bag::mcap {
namespace {

// Messages written outside chunks are read back in runs of at most this many bytes (or one
// bigger message). Any size gives the same stream, since overlapping runs are merged; this one
// keeps both the memory and the number of reads small.
constexpr std::uint64_t kLooseRunBytes = std::uint64_t{4} << 20;

class DataScan {
 public:
  DataScan(Source& source, const FileLayout& layout, const McapOptions& options)
      : source_(source), layout_(layout), options_(options) {}

  Catalog run();

 private:
  bool on_record(RecordStream& stream);  // false at the DataEnd record
  void on_message(const MessageRecord& message, std::uint64_t offset, std::uint64_t length);
  void on_chunk(std::uint64_t offset, std::uint64_t length);
  void on_data_end(std::uint32_t crc_before);
  void count(const MessageRecord& message);
  void close_run();

  Source& source_;
  const FileLayout& layout_;
  const McapOptions& options_;
  Catalog catalog_;
  std::vector<std::uint8_t> body_, scratch_;
  std::optional<Span> run_;  // loose messages since the last other record
  std::set<std::uint16_t> run_channels_;
};

Catalog DataScan::run() {
  // The data section's CRC starts at the file's first byte: the magic and the Header record.
  std::vector<std::uint8_t> head(static_cast<std::size_t>(layout_.data_begin));
  source_.read(0, head.data(), head.size());
  RecordStream stream(source_, layout_.data_begin, layout_.footer_offset,
                      io::crc32(head.data(), head.size()));
  while (stream.next() && on_record(stream)) {
  }
  close_run();
  return std::move(catalog_);
}

bool DataScan::on_record(RecordStream& stream) {
  const auto opcode = static_cast<Opcode>(stream.opcode());
  const std::uint64_t offset = stream.offset(), length = kRecordHeaderSize + stream.length();
  if (opcode != Opcode::Message) close_run();
  if (stream.opcode() == 0 || opcode == Opcode::Header || opcode == Opcode::Footer) {
    throw RecordError(at_offset(
        offset, "a " + opcode_name(stream.opcode()) + " record cannot be in the data section"));
  }
  const bool needed = opcode == Opcode::Schema || opcode == Opcode::Channel ||
                      opcode == Opcode::Message || opcode == Opcode::Chunk ||
                      opcode == Opcode::DataEnd;
  if (!needed) {
    stream.skip_body();  // MessageIndex, Attachment, Metadata, and opcodes from 0x10 on
    return true;
  }
  stream.read_body(body_, options_.max_memory_bytes);
  try {
    switch (opcode) {
      case Opcode::Schema:
        catalog_.add_schema(parse_schema(body_.data(), body_.size()));
        break;
      case Opcode::Channel:
        catalog_.add_channel(parse_channel(body_.data(), body_.size()));
        break;
      case Opcode::Message:
        on_message(parse_message(body_.data(), body_.size()), offset, length);
        break;
      case Opcode::Chunk:
        on_chunk(offset, length);
        break;
      default:
        on_data_end(stream.crc_before_record());
        return false;
    }
  } catch (const RecordError& e) {
    throw RecordError(at_offset(offset, e.what()));
  }
  return true;
}

void DataScan::count(const MessageRecord& message) {
  if (catalog_.channels.count(message.channel_id) == 0) {
    throw RecordError("a message on channel " + std::to_string(message.channel_id) +
                      ", which no Channel record before it declares");
  }
  ++catalog_.message_counts[message.channel_id];
  const bool first = catalog_.message_count++ == 0;
  catalog_.start_time = first ? message.log_time : std::min(catalog_.start_time, message.log_time);
  catalog_.end_time = first ? message.log_time : std::max(catalog_.end_time, message.log_time);
}

void DataScan::on_message(const MessageRecord& message, std::uint64_t offset,
                          std::uint64_t length) {
  count(message);
  if (run_ && run_->length + length > kLooseRunBytes) close_run();
  if (!run_) {
    run_ = Span{offset, 0, false, message.log_time, {}};
  }
  run_->length += length;  // records follow one another: the run is contiguous
  run_->start_time = std::min(run_->start_time, message.log_time);
  run_channels_.insert(message.channel_id);
}

void DataScan::on_chunk(std::uint64_t offset, std::uint64_t length) {
  const ChunkRecords records = chunk_records(body_, options_, scratch_);
  Span span{offset, length, true, 0, {}};
  std::set<std::uint16_t> channels;
  for_each_chunk_record(records.data, records.size, [&](const RecordView& record) {
    switch (static_cast<Opcode>(record.opcode)) {
      case Opcode::Schema:
        catalog_.add_schema(parse_schema(record.body, record.size));
        break;
      case Opcode::Channel:
        catalog_.add_channel(parse_channel(record.body, record.size));
        break;
      default: {
        const MessageRecord message = parse_message(record.body, record.size);
        count(message);
        span.start_time =
            channels.empty() ? message.log_time : std::min(span.start_time, message.log_time);
        channels.insert(message.channel_id);
      }
    }
  });
  if (channels.empty()) return;  // no messages: nothing to read back
  span.channels.assign(channels.begin(), channels.end());
  catalog_.spans.push_back(std::move(span));
}

void DataScan::on_data_end(std::uint32_t crc_before) {
  const DataEndRecord end = parse_data_end(body_.data(), body_.size());
  if (end.data_section_crc != 0 && end.data_section_crc != crc_before) {
    throw RecordError("data section CRC mismatch: the bytes before DataEnd have CRC-32 " +
                      crc_text(crc_before) + ", DataEnd states " + crc_text(end.data_section_crc));
  }
}

void DataScan::close_run() {
  if (!run_) return;
  run_->channels.assign(run_channels_.begin(), run_channels_.end());
  catalog_.spans.push_back(std::move(*run_));
  run_.reset();
  run_channels_.clear();
}

}  // namespace

Catalog scan_data_section(Source& source, const FileLayout& layout, const McapOptions& options) {
  return DataScan(source, layout, options).run();
}

}  // namespace colrio::bag::mcap
