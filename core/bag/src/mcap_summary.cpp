// The catalog of an MCAP file from its summary section: the repeated schemas and channels, the
// chunk indexes and the statistics. A summary is used only when everything in it checks out; any
// doubt sends the reader to the linear scan, which needs nothing from it.
#include <algorithm>

#include "colrio/io/dataset.hpp"
#include "mcap_index.hpp"

namespace colrio::bag::mcap {
namespace {

struct Summary {
  Catalog catalog;
  std::vector<ChunkIndexRecord> chunk_indexes;
  std::optional<StatisticsRecord> statistics;
};

// Parses every record from summary_start to the Footer; nullopt for a record that has no place
// in a summary or a CRC mismatch. Throws RecordError for a record that does not parse.
std::optional<Summary> parse_summary(Source& source, const FileLayout& layout,
                                     const McapOptions& options) {
  Summary summary;
  RecordStream stream(source, layout.footer.summary_start, layout.footer_offset, 0);
  std::vector<std::uint8_t> body;
  while (stream.next()) {
    const auto opcode = static_cast<Opcode>(stream.opcode());
    if (opcode == Opcode::Schema || opcode == Opcode::Channel || opcode == Opcode::ChunkIndex ||
        opcode == Opcode::Statistics) {
      stream.read_body(body, options.max_memory_bytes);
    }
    switch (opcode) {
      case Opcode::Schema:
        summary.catalog.add_schema(parse_schema(body.data(), body.size()));
        break;
      case Opcode::Channel:
        summary.catalog.add_channel(parse_channel(body.data(), body.size()));
        break;
      case Opcode::ChunkIndex:
        summary.chunk_indexes.push_back(parse_chunk_index(body.data(), body.size()));
        break;
      case Opcode::Statistics:
        summary.statistics = parse_statistics(body.data(), body.size());
        break;
      case Opcode::AttachmentIndex:
      case Opcode::MetadataIndex:
      case Opcode::SummaryOffset:
        stream.skip_body();
        break;
      default:
        if (stream.opcode() <= static_cast<std::uint8_t>(Opcode::DataEnd)) return std::nullopt;
        stream.skip_body();  // opcodes from 0x10 on: later versions, private records
    }
  }
  if (layout.footer.summary_crc != 0) {
    const std::size_t covered = layout.footer_bytes.size() - sizeof(std::uint32_t);
    if (io::crc32(layout.footer_bytes.data(), covered, stream.crc()) != layout.footer.summary_crc) {
      return std::nullopt;
    }
  }
  return summary;
}

bool chunk_index_fits(const ChunkIndexRecord& index, const FileLayout& layout,
                      const Catalog& catalog) {
  const std::uint64_t data_end = layout.footer.summary_start;
  const bool inside = index.chunk_start_offset >= layout.data_begin &&
                      index.chunk_start_offset <= data_end &&
                      index.chunk_length >= kRecordHeaderSize &&
                      index.chunk_length <= data_end - index.chunk_start_offset;
  return inside && std::all_of(index.channels.begin(), index.channels.end(),
                               [&](std::uint16_t id) { return catalog.channels.count(id) > 0; });
}

// Whether the summary describes every message: every chunk, inside the data section, on declared
// channels. A file with messages outside chunks has no chunk index for them, so a summary without
// chunk indexes is trusted only when its statistics say there are no messages at all.
bool summary_is_whole(const Summary& summary, const FileLayout& layout) {
  const Catalog& catalog = summary.catalog;
  const auto& stats = summary.statistics;
  if (summary.chunk_indexes.empty() && (!stats || stats->message_count > 0)) return false;
  if (stats && stats->chunk_count != summary.chunk_indexes.size()) return false;
  for (const auto& index : summary.chunk_indexes) {
    if (!chunk_index_fits(index, layout, catalog)) return false;
  }
  for (const auto& [id, channel] : catalog.channels) {
    if (channel.schema_id != 0 && catalog.schemas.count(channel.schema_id) == 0) return false;
  }
  return true;
}

void fill_from_indexes(const Summary& summary, Catalog& catalog) {
  bool first = true;
  for (const auto& index : summary.chunk_indexes) {
    Span span;
    span.offset = index.chunk_start_offset;
    span.length = index.chunk_length;
    span.start_time = index.message_start_time;
    span.channels = index.channels;
    std::sort(span.channels.begin(), span.channels.end());
    span.channels.erase(std::unique(span.channels.begin(), span.channels.end()),
                        span.channels.end());
    catalog.spans.push_back(std::move(span));
    if (index.message_start_time == 0 && index.message_end_time == 0 && index.channels.empty()) {
      continue;  // an empty chunk
    }
    catalog.start_time =
        first ? index.message_start_time : std::min(catalog.start_time, index.message_start_time);
    catalog.end_time =
        first ? index.message_end_time : std::max(catalog.end_time, index.message_end_time);
    first = false;
  }
  if (const auto& stats = summary.statistics) {
    catalog.message_count = stats->message_count;
    for (const auto& [channel, count] : stats->channel_message_counts)
      catalog.message_counts[channel] += count;
    if (stats->message_count > 0) {
      catalog.start_time = stats->message_start_time;
      catalog.end_time = stats->message_end_time;
    }
  }
}

}  // namespace

void Catalog::add_schema(const SchemaRecord& schema) {
  if (schema.id == 0) return;
  const auto [it, added] = schemas.emplace(schema.id, schema);
  if (!added && (it->second.name != schema.name || it->second.encoding != schema.encoding)) {
    throw RecordError("schema " + std::to_string(schema.id) + " is defined twice, as " +
                      it->second.name + " and as " + schema.name);
  }
}

void Catalog::add_channel(const ChannelRecord& channel) {
  const auto [it, added] = channels.emplace(channel.id, channel);
  const ChannelRecord& known = it->second;
  if (!added && (known.topic != channel.topic || known.schema_id != channel.schema_id ||
                 known.message_encoding != channel.message_encoding)) {
    throw RecordError("channel " + std::to_string(channel.id) + " is defined twice, as " +
                      known.topic + " and as " + channel.topic);
  }
}

std::optional<Catalog> read_summary(Source& source, const FileLayout& layout,
                                    const McapOptions& options) {
  const std::uint64_t start = layout.footer.summary_start;
  if (start == 0 || start < layout.data_begin || start > layout.footer_offset) return std::nullopt;
  std::optional<Summary> summary;
  try {
    summary = parse_summary(source, layout, options);
  } catch (const RecordError&) {
    return std::nullopt;  // a damaged summary: the data section is read without it
  }
  if (!summary || !summary_is_whole(*summary, layout)) return std::nullopt;
  for (const auto& index : summary->chunk_indexes) {
    const std::string& compression = index.compression;
    if (compression != "" && compression != "lz4" && compression != "zstd") {
      throw RecordError(at_offset(index.chunk_start_offset,
                                  "unsupported chunk compression \"" + compression +
                                      "\" (this reader knows \"\", \"lz4\" and \"zstd\")"));
    }
  }
  Catalog catalog = std::move(summary->catalog);
  fill_from_indexes(*summary, catalog);
  return catalog;
}

}  // namespace colrio::bag::mcap
