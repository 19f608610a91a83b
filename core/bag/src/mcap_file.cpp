// The MCAP file around the records: byte sources, the frame of magic, Header and Footer, reading
// a section record by record, and a chunk's records.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "colrio/io/dataset.hpp"
#include "mcap_index.hpp"

namespace colrio::bag::mcap {
namespace {

struct FileCloser {
  void operator()(std::FILE* file) const { std::fclose(file); }
};

class FileSource : public Source {
 public:
  explicit FileSource(const std::string& path) : file_(std::fopen(path.c_str(), "rb")) {
    if (!file_) throw RecordError(std::string("cannot open: ") + std::strerror(errno));
    if (fseeko(file_.get(), 0, SEEK_END) != 0 || (size_ = ftello(file_.get())) < 0) {
      throw RecordError(std::string("cannot find the file's size: ") + std::strerror(errno));
    }
    position_ = static_cast<std::uint64_t>(size_);
  }

  std::uint64_t size() const override { return static_cast<std::uint64_t>(size_); }

  void read(std::uint64_t offset, void* out, std::size_t n) override {
    // Sequential reads (the linear scan) need no seek, which would drop stdio's buffer.
    if (offset != position_ && fseeko(file_.get(), static_cast<off_t>(offset), SEEK_SET) != 0) {
      position_ = ~std::uint64_t{0};
      throw RecordError(at_offset(offset, std::string("seek failed: ") + std::strerror(errno)));
    }
    position_ = offset;
    const std::size_t got = n == 0 ? 0 : std::fread(out, 1, n, file_.get());
    position_ += got;
    if (got != n) {
      throw RecordError(at_offset(offset, "read " + std::to_string(got) + " of " +
                                              std::to_string(n) +
                                              " bytes (the file changed, or an I/O error)"));
    }
  }

 private:
  std::unique_ptr<std::FILE, FileCloser> file_;
  off_t size_ = 0;
  std::uint64_t position_ = 0;
};

class MemorySource : public Source {
 public:
  explicit MemorySource(std::vector<std::uint8_t> bytes) : bytes_(std::move(bytes)) {}
  std::uint64_t size() const override { return bytes_.size(); }
  void read(std::uint64_t offset, void* out, std::size_t n) override {
    if (offset > bytes_.size() || n > bytes_.size() - offset) {
      throw RecordError(at_offset(offset, "read past the end of the bytes"));
    }
    if (n > 0) std::memcpy(out, bytes_.data() + offset, n);
  }

 private:
  std::vector<std::uint8_t> bytes_;
};

std::uint64_t read_u64(const std::uint8_t* p) {
  std::uint64_t value;
  std::memcpy(&value, p, sizeof(value));
  return value;
}

bool is_magic(const std::uint8_t* p) { return std::memcmp(p, kMagic, kMagicSize) == 0; }

}  // namespace

std::unique_ptr<Source> open_file_source(const std::string& path) {
  return std::make_unique<FileSource>(path);
}

std::unique_ptr<Source> memory_source(std::vector<std::uint8_t> bytes) {
  return std::make_unique<MemorySource>(std::move(bytes));
}

std::string at_offset(std::uint64_t offset, const std::string& what) {
  return "at offset " + std::to_string(offset) + ": " + what;
}

std::string crc_text(std::uint32_t crc) {
  char text[16];
  std::snprintf(text, sizeof(text), "0x%08x", crc);
  return text;
}

FileLayout read_layout(Source& source, const McapOptions& options) {
  constexpr std::size_t kFooterRecord = kRecordHeaderSize + kFooterBodySize;
  const std::uint64_t size = source.size();
  if (size < 2 * kMagicSize + kRecordHeaderSize + kFooterRecord) {
    throw RecordError("too short for an MCAP file (" + std::to_string(size) + " bytes)");
  }
  std::uint8_t magic[kMagicSize];
  source.read(0, magic, kMagicSize);
  if (!is_magic(magic))
    throw RecordError("not an MCAP file: it does not start with the MCAP magic");
  source.read(size - kMagicSize, magic, kMagicSize);
  if (!is_magic(magic)) {
    throw RecordError(
        "no MCAP magic at the end: the file is cut off (a recording that was not "
        "closed, or an incomplete copy)");
  }
  FileLayout layout;
  layout.footer_offset = size - kMagicSize - kFooterRecord;
  std::uint8_t* footer = layout.footer_bytes.data();
  source.read(layout.footer_offset, footer, kFooterRecord);
  if (footer[0] != static_cast<std::uint8_t>(Opcode::Footer) ||
      read_u64(footer + 1) != kFooterBodySize) {
    throw RecordError(at_offset(layout.footer_offset, "no Footer record before the final magic"));
  }
  layout.footer = parse_footer(footer + kRecordHeaderSize, kFooterBodySize);

  std::uint8_t header[kRecordHeaderSize];
  source.read(kMagicSize, header, kRecordHeaderSize);
  const std::uint64_t header_length = read_u64(header + 1);
  if (header[0] != static_cast<std::uint8_t>(Opcode::Header)) {
    throw RecordError(at_offset(
        kMagicSize, "the first record is " + opcode_name(header[0]) + ", not the Header"));
  }
  if (header_length > layout.footer_offset - kMagicSize - kRecordHeaderSize ||
      header_length > options.max_memory_bytes) {
    throw RecordError(at_offset(
        kMagicSize,
        "the Header record's length " + std::to_string(header_length) + " runs past the data"));
  }
  std::vector<std::uint8_t> body(static_cast<std::size_t>(header_length));
  source.read(kMagicSize + kRecordHeaderSize, body.data(), body.size());
  try {
    parse_header(body.data(), body.size());  // checked; the profile does not change the reading
  } catch (const RecordError& e) {
    throw RecordError(at_offset(kMagicSize, e.what()));
  }
  layout.data_begin = kMagicSize + kRecordHeaderSize + header_length;
  return layout;
}

RecordStream::RecordStream(Source& source, std::uint64_t begin, std::uint64_t end,
                           std::uint32_t crc_seed)
    : source_(source), pos_(begin), end_(end), crc_(crc_seed) {}

void RecordStream::read(void* out, std::size_t n) {
  source_.read(pos_, out, n);
  crc_ = io::crc32(out, n, crc_);
  pos_ += n;
}

bool RecordStream::next() {
  if (body_pending_) skip_body();
  offset_ = pos_;
  crc_before_ = crc_;
  if (pos_ == end_) return false;
  if (end_ - pos_ < kRecordHeaderSize) {
    throw RecordError(at_offset(pos_, "a record header is cut off by the end of the section (at " +
                                          std::to_string(end_) + ")"));
  }
  std::uint8_t header[kRecordHeaderSize];
  read(header, kRecordHeaderSize);
  opcode_ = header[0];
  length_ = read_u64(header + 1);
  if (length_ > end_ - pos_) {
    throw RecordError(at_offset(
        offset_, opcode_name(opcode_) + " record of length " + std::to_string(length_) +
                     " runs past the end of its section (at " + std::to_string(end_) + ")"));
  }
  body_pending_ = true;
  return true;
}

void RecordStream::read_body(std::vector<std::uint8_t>& body, std::uint64_t max_bytes) {
  if (length_ > max_bytes) {
    throw RecordError(at_offset(offset_, opcode_name(opcode_) + " record of " +
                                             std::to_string(length_) + " bytes is larger than " +
                                             std::to_string(max_bytes) +
                                             " (McapOptions::max_memory_bytes)"));
  }
  body.resize(static_cast<std::size_t>(length_));
  read(body.data(), body.size());
  body_pending_ = false;
}

void RecordStream::skip_body() {
  std::vector<std::uint8_t> piece;
  for (std::uint64_t left = length_; left > 0;) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(left, 1 << 20));
    piece.resize(n);
    read(piece.data(), n);
    left -= n;
  }
  body_pending_ = false;
}

ChunkRecords chunk_records(const std::vector<std::uint8_t>& body, const McapOptions& options,
                           std::vector<std::uint8_t>& scratch) {
  ChunkRecords records;
  records.header = parse_chunk(body.data(), body.size());
  const ChunkRecord& chunk = records.header;
  if (chunk.uncompressed_size > options.max_memory_bytes) {
    throw RecordError("chunk of " + std::to_string(chunk.uncompressed_size) +
                      " bytes uncompressed is larger than " +
                      std::to_string(options.max_memory_bytes) +
                      " (McapOptions::max_memory_bytes)");
  }
  const std::uint8_t* stored = body.data() + chunk.records_offset;
  if (chunk.compression.empty() && chunk.records_size == chunk.uncompressed_size) {
    records.data = stored;  // stored as is: no copy
    records.size = chunk.records_size;
  } else {
    decompress_chunk(chunk.compression, stored, chunk.records_size, chunk.uncompressed_size,
                     scratch);
    records.data = scratch.data();
    records.size = scratch.size();
    records.in_scratch = true;
  }
  if (chunk.uncompressed_crc != 0) {
    const std::uint32_t crc = io::crc32(records.data, records.size);
    if (crc != chunk.uncompressed_crc) {
      throw RecordError("chunk CRC mismatch: its records have CRC-32 " + crc_text(crc) +
                        ", the Chunk record states " + crc_text(chunk.uncompressed_crc));
    }
  }
  return records;
}

}  // namespace colrio::bag::mcap
