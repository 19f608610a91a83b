#pragma once
// ROS 1 bag format 2.0, the record level (private to the ROS 1 reader). A record is
//   uint32 header_len, header, uint32 data_len, data
// and a header is a run of fields, each a uint32 length then "name=value" (value binary). Every
// length is checked against the record, the buffer or the file before it is used. Errors are
// FormatError (no file name): the reader rethrows them as BagError naming the file.
#include <cstdint>
#include <fstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace colrio::bag::ros1 {

class FormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum Op : std::uint8_t {
  kMessageData = 0x02,
  kBagHeader = 0x03,
  kIndexData = 0x04,
  kChunk = 0x05,
  kChunkInfo = 0x06,
  kConnection = 0x07,
};

/// The fields of one record header (or of a connection record's data, which is laid out the same).
class RecordHeader {
 public:
  /// Parses `size` bytes; `where` describes them for error messages ("record at offset 4109").
  RecordHeader(const std::uint8_t* data, std::size_t size, const std::string& where);

  bool has(const std::string& name) const { return find(name) != nullptr; }
  std::uint8_t op() const;
  std::uint32_t u32(const std::string& name) const;
  std::uint64_t u64(const std::string& name) const;
  /// A ROS time field (uint32 sec, uint32 nsec) in nanoseconds.
  std::int64_t time_ns(const std::string& name) const;
  const std::string& str(const std::string& name) const;

 private:
  const std::string* find(const std::string& name) const;
  const std::string& fixed(const std::string& name, std::size_t size) const;

  std::vector<std::pair<std::string, std::string>> fields_;
  std::string where_;
};

/// A record whose header has been read; its data lies at [data_begin, data_begin + data_size).
struct Record {
  RecordHeader header;
  std::uint64_t data_begin = 0;
  std::uint32_t data_size = 0;
  std::uint64_t end() const { return data_begin + data_size; }
};

/// The bag file, read at explicit offsets; knows its size so that no length goes past it.
class BagFile {
 public:
  explicit BagFile(const std::string& path);

  std::uint64_t size() const { return size_; }
  /// Reads exactly `n` bytes at `offset` into `out` (resized), or throws FormatError.
  void read(std::uint64_t offset, std::size_t n, std::vector<std::uint8_t>& out);
  /// Reads the record starting at `offset` up to its data (not the data itself); the whole
  /// record must end at or before `limit`.
  Record read_record(std::uint64_t offset, std::uint64_t limit);

 private:
  std::ifstream in_;
  std::uint64_t size_ = 0;
  std::vector<std::uint8_t> scratch_;
};

/// Parses the record starting at `offset` in an in-memory buffer (a decompressed chunk).
Record parse_record(const std::vector<std::uint8_t>& buffer, std::size_t offset);

/// Decompresses a chunk's data ("none", "bz2" or "lz4", the roslz4 frame format) into `out`,
/// which ends up exactly `uncompressed_size` bytes long; a different size is a FormatError.
/// `in` may be consumed (swapped into `out` when stored uncompressed).
void decompress_chunk(const std::string& compression, std::vector<std::uint8_t>& in,
                      std::uint32_t uncompressed_size, std::vector<std::uint8_t>& out);

}  // namespace colrio::bag::ros1
