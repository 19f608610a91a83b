#include "ros1_bag_format.hpp"

#include <cstring>

namespace colrio::bag::ros1 {
namespace {

// Record headers hold a few short fields (op, conn, time, topic...); real ones are well under a
// kilobyte. A length beyond this is corruption, refused before it becomes an allocation.
constexpr std::uint32_t kMaxHeaderBytes = 1u << 20;

std::uint32_t load_u32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);  // the format is little-endian, as is every host we build for
  return v;
}

std::string at_offset(std::uint64_t offset) { return "record at offset " + std::to_string(offset); }

}  // namespace

RecordHeader::RecordHeader(const std::uint8_t* data, std::size_t size, const std::string& where)
    : where_(where) {
  std::size_t pos = 0;
  while (pos < size) {
    if (size - pos < 4) {
      throw FormatError(where + ": header ends inside a field length (" +
                        std::to_string(size - pos) + " bytes left)");
    }
    const std::uint32_t length = load_u32(data + pos);
    pos += 4;
    if (length > size - pos) {
      throw FormatError(where + ": header field of " + std::to_string(length) +
                        " bytes runs past the header's end (" + std::to_string(size - pos) +
                        " bytes left)");
    }
    const char* field = reinterpret_cast<const char*>(data + pos);
    const void* equals = std::memchr(field, '=', length);
    if (equals == nullptr) throw FormatError(where + ": header field without '='");
    const std::size_t name_length = static_cast<const char*>(equals) - field;
    fields_.emplace_back(std::string(field, name_length),
                         std::string(field + name_length + 1, length - name_length - 1));
    pos += length;
  }
}

const std::string* RecordHeader::find(const std::string& name) const {
  for (const auto& [key, value] : fields_) {
    if (key == name) return &value;
  }
  return nullptr;
}

const std::string& RecordHeader::str(const std::string& name) const {
  const std::string* value = find(name);
  if (value == nullptr) throw FormatError(where_ + ": header has no '" + name + "' field");
  return *value;
}

const std::string& RecordHeader::fixed(const std::string& name, std::size_t size) const {
  const std::string& value = str(name);
  if (value.size() != size) {
    throw FormatError(where_ + ": header field '" + name + "' has " +
                      std::to_string(value.size()) + " bytes, expected " + std::to_string(size));
  }
  return value;
}

std::uint8_t RecordHeader::op() const { return static_cast<std::uint8_t>(fixed("op", 1)[0]); }

std::uint32_t RecordHeader::u32(const std::string& name) const {
  return load_u32(reinterpret_cast<const std::uint8_t*>(fixed(name, 4).data()));
}

std::uint64_t RecordHeader::u64(const std::string& name) const {
  std::uint64_t v;
  std::memcpy(&v, fixed(name, 8).data(), 8);
  return v;
}

std::int64_t RecordHeader::time_ns(const std::string& name) const {
  const auto* p = reinterpret_cast<const std::uint8_t*>(fixed(name, 8).data());
  return std::int64_t{load_u32(p)} * 1'000'000'000 + load_u32(p + 4);
}

BagFile::BagFile(const std::string& path) : in_(path, std::ios::binary) {
  if (!in_) throw FormatError("cannot open the file for reading");
  in_.seekg(0, std::ios::end);
  const std::streamoff end = in_.tellg();
  if (end < 0) throw FormatError("cannot find the file's size");
  size_ = static_cast<std::uint64_t>(end);
}

void BagFile::read(std::uint64_t offset, std::size_t n, std::vector<std::uint8_t>& out) {
  if (offset > size_ || n > size_ - offset) {
    throw FormatError("file truncated: " + std::to_string(n) + " bytes wanted at offset " +
                      std::to_string(offset) + ", the file has " + std::to_string(size_));
  }
  out.resize(n);
  in_.clear();
  in_.seekg(static_cast<std::streamoff>(offset));
  in_.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(n));
  if (static_cast<std::size_t>(in_.gcount()) != n) {
    throw FormatError("read error: " + std::to_string(n) + " bytes at offset " +
                      std::to_string(offset));
  }
}

Record BagFile::read_record(std::uint64_t offset, std::uint64_t limit) {
  if (limit > size_) limit = size_;
  const std::string where = at_offset(offset);
  const std::string past_end = limit == size_ ? " runs past the end of the file (truncated?): "
                                              : " runs past the end of the chunk section: ";
  if (offset > limit || limit - offset < 8) {
    throw FormatError(where + ": the record" + past_end + "fewer than 8 bytes left");
  }
  read(offset, 4, scratch_);
  const std::uint32_t header_size = load_u32(scratch_.data());
  if (header_size > kMaxHeaderBytes) {
    throw FormatError(where + ": header length " + std::to_string(header_size) +
                      " is far beyond what ROS 1 writes (corrupt record)");
  }
  if (header_size > limit - offset - 8) {
    throw FormatError(where + ": header length " + std::to_string(header_size) + past_end +
                      std::to_string(limit - offset - 8) + " bytes left");
  }
  read(offset + 4, std::size_t{header_size} + 4, scratch_);
  const std::uint32_t data_size = load_u32(scratch_.data() + header_size);
  const std::uint64_t data_begin = offset + 8 + header_size;
  if (data_size > limit - data_begin) {
    throw FormatError(where + ": data length " + std::to_string(data_size) + past_end +
                      std::to_string(limit - data_begin) + " bytes left");
  }
  return Record{RecordHeader(scratch_.data(), header_size, where), data_begin, data_size};
}

Record parse_record(const std::vector<std::uint8_t>& buffer, std::size_t offset) {
  const std::string where = "chunk " + at_offset(offset);
  const std::size_t size = buffer.size();
  if (offset > size || size - offset < 8) {
    throw FormatError(where + ": fewer than 8 bytes left for a record");
  }
  const std::uint32_t header_size = load_u32(buffer.data() + offset);
  if (header_size > size - offset - 8) {
    throw FormatError(where + ": header length " + std::to_string(header_size) +
                      " runs past the chunk's end");
  }
  const std::size_t data_begin = offset + 8 + header_size;
  const std::uint32_t data_size = load_u32(buffer.data() + data_begin - 4);
  if (data_size > size - data_begin) {
    throw FormatError(where + ": data length " + std::to_string(data_size) +
                      " runs past the chunk's end");
  }
  return Record{RecordHeader(buffer.data() + offset + 4, header_size, where), data_begin,
                data_size};
}

}  // namespace colrio::bag::ros1
