#include "colrio/bag/ros1_bag_writer.hpp"

#include <cerrno>
#include <cstring>
#include <limits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {
namespace {

constexpr char kVersionLine[] = "#ROSBAG V2.0\n";
constexpr std::size_t kFileHeaderLength = 4096;  // header fields + padding, as rosbag pads it
enum Op : std::uint8_t { kMessageData = 0x02, kFileHeader = 0x03, kIndexData = 0x04, kChunk = 0x05,
                         kChunkInfo = 0x06, kConnection = 0x07 };

void append(std::vector<std::uint8_t>& out, const void* data, std::size_t n) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  out.insert(out.end(), bytes, bytes + n);
}

void append_u32(std::vector<std::uint8_t>& out, std::uint32_t v) { append(out, &v, 4); }

/// ROS 1 time: uint32 seconds, then uint32 nanoseconds.
void append_time(std::vector<std::uint8_t>& out, std::int64_t time_ns) {
  append_u32(out, static_cast<std::uint32_t>(time_ns / 1'000'000'000));
  append_u32(out, static_cast<std::uint32_t>(time_ns % 1'000'000'000));
}

/// A record header or connection header: fields of uint32 length, then "name=value".
class Fields {
 public:
  Fields& add(const std::string& name, const void* value, std::size_t n) {
    append_u32(bytes_, static_cast<std::uint32_t>(name.size() + 1 + n));
    append(bytes_, name.data(), name.size());
    bytes_.push_back('=');
    append(bytes_, value, n);
    return *this;
  }
  Fields& op(Op code) { return add("op", &code, 1); }
  Fields& u32(const std::string& name, std::uint32_t v) { return add(name, &v, 4); }
  Fields& u64(const std::string& name, std::uint64_t v) { return add(name, &v, 8); }
  Fields& text(const std::string& name, const std::string& v) { return add(name, v.data(), v.size()); }
  Fields& time(const std::string& name, std::int64_t time_ns) {
    std::vector<std::uint8_t> t;
    append_time(t, time_ns);
    return add(name, t.data(), t.size());
  }
  const std::vector<std::uint8_t>& bytes() const { return bytes_; }

 private:
  std::vector<std::uint8_t> bytes_;
};

/// A record: header length, header fields, data length (the data itself follows).
void append_record_start(std::vector<std::uint8_t>& out, const Fields& header, std::size_t data_length) {
  append_u32(out, static_cast<std::uint32_t>(header.bytes().size()));
  append(out, header.bytes().data(), header.bytes().size());
  append_u32(out, static_cast<std::uint32_t>(data_length));
}

}  // namespace

Ros1BagWriter::Ros1BagWriter(const std::filesystem::path& file, Ros1BagWriterOptions options)
    : path_(file), options_(options) {
  file_ = std::fopen(file.c_str(), "wb");
  if (!file_) fail(std::string("cannot create: ") + std::strerror(errno));
  put(kVersionLine, sizeof kVersionLine - 1);
  write_file_header(0);
}

Ros1BagWriter::~Ros1BagWriter() {
  try {
    close();
  } catch (const BagError&) {
    // Reported by an explicit close(); a destructor must not throw.
  }
}

void Ros1BagWriter::fail(const std::string& what) const { throw BagError(path_.string(), what); }

void Ros1BagWriter::put(const void* data, std::size_t n) {
  if (n > 0 && std::fwrite(data, 1, n, file_) != n) fail(std::string("write failed: ") + std::strerror(errno));
}

std::uint64_t Ros1BagWriter::tell() {
  const auto pos = ftello(file_);
  if (pos < 0) fail(std::string("ftell failed: ") + std::strerror(errno));
  return static_cast<std::uint64_t>(pos);
}

void Ros1BagWriter::write_file_header(std::uint64_t index_pos) {
  Fields header;
  header.op(kFileHeader)
      .u64("index_pos", index_pos)
      .u32("conn_count", static_cast<std::uint32_t>(connections_.size()))
      .u32("chunk_count", static_cast<std::uint32_t>(chunks_.size()));
  const std::size_t padding = kFileHeaderLength - header.bytes().size();
  std::vector<std::uint8_t> record;
  append_record_start(record, header, padding);
  record.resize(record.size() + padding, ' ');
  put(record);
}

std::uint32_t Ros1BagWriter::add_connection(const std::string& topic, const Ros1MessageType& type) {
  if (!file_) fail("add_connection after close");
  connections_.push_back({topic, type});
  return static_cast<std::uint32_t>(connections_.size() - 1);
}

void Ros1BagWriter::append_connection_record(std::vector<std::uint8_t>& out, std::uint32_t id) const {
  const Connection& c = connections_[id];
  Fields header;
  header.op(kConnection).u32("conn", id).text("topic", c.topic);
  Fields data;
  data.text("topic", c.topic).text("type", c.type.type).text("md5sum", c.type.md5sum)
      .text("message_definition", c.type.definition);
  append_record_start(out, header, data.bytes().size());
  append(out, data.bytes().data(), data.bytes().size());
}

void Ros1BagWriter::write(std::uint32_t connection, std::int64_t time_ns, const std::uint8_t* data,
                          std::size_t size) {
  if (!file_) fail("write after close");
  if (connection >= connections_.size()) fail("write to unknown connection " + std::to_string(connection));
  Connection& c = connections_[connection];
  if (time_ns < 0 || time_ns / 1'000'000'000 > std::numeric_limits<std::uint32_t>::max()) {
    throw BagError(path_.string(), "time " + std::to_string(time_ns) + " ns is outside ROS 1 time", c.topic, c.count);
  }
  if (time_ns < last_time_ns_) {
    throw BagError(path_.string(), "time " + std::to_string(time_ns) + " ns is before the previous message's " +
                   std::to_string(last_time_ns_) + " ns", c.topic, c.count);
  }
  if (size > std::numeric_limits<std::uint32_t>::max() - chunk_.size()) {
    throw BagError(path_.string(), "message of " + std::to_string(size) + " bytes is too large", c.topic, c.count);
  }
  last_time_ns_ = time_ns;
  if (chunk_.empty()) chunk_start_ns_ = time_ns;
  if (!c.in_bag) {
    append_connection_record(chunk_, connection);
    c.in_bag = true;
  }
  chunk_index_[connection].push_back({time_ns, static_cast<std::uint32_t>(chunk_.size())});
  Fields header;
  header.op(kMessageData).u32("conn", connection).time("time", time_ns);
  append_record_start(chunk_, header, size);
  append(chunk_, data, size);
  ++c.count;
  if (chunk_.size() >= options_.chunk_threshold) flush_chunk();
}

void Ros1BagWriter::flush_chunk() {
  if (chunk_.empty()) return;
  ChunkInfo info{tell(), chunk_start_ns_, last_time_ns_, {}};
  Fields header;
  header.op(kChunk).text("compression", "none").u32("size", static_cast<std::uint32_t>(chunk_.size()));
  std::vector<std::uint8_t> out;
  append_record_start(out, header, chunk_.size());
  put(out);
  put(chunk_);
  for (const auto& [connection, entries] : chunk_index_) {
    Fields index;
    index.op(kIndexData).u32("ver", 1).u32("conn", connection).u32("count", static_cast<std::uint32_t>(entries.size()));
    out.clear();
    append_record_start(out, index, entries.size() * 12);
    for (const IndexEntry& e : entries) {
      append_time(out, e.time_ns);
      append_u32(out, e.offset);
    }
    put(out);
    info.counts[connection] = static_cast<std::uint32_t>(entries.size());
  }
  chunks_.push_back(std::move(info));
  chunk_.clear();
  chunk_index_.clear();
}

void Ros1BagWriter::write_index() {
  std::vector<std::uint8_t> out;
  for (std::uint32_t id = 0; id < connections_.size(); ++id) append_connection_record(out, id);
  for (const ChunkInfo& chunk : chunks_) {
    Fields header;
    header.op(kChunkInfo).u32("ver", 1).u64("chunk_pos", chunk.position).time("start_time", chunk.start_ns)
        .time("end_time", chunk.end_ns).u32("count", static_cast<std::uint32_t>(chunk.counts.size()));
    append_record_start(out, header, chunk.counts.size() * 8);
    for (const auto& [connection, count] : chunk.counts) {
      append_u32(out, connection);
      append_u32(out, count);
    }
  }
  put(out);
}

void Ros1BagWriter::close() {
  if (!file_) return;
  try {
    flush_chunk();
    const std::uint64_t index_pos = tell();
    write_index();
    if (std::fseek(file_, static_cast<long>(sizeof kVersionLine - 1), SEEK_SET) != 0) fail("seek failed");
    write_file_header(index_pos);
  } catch (const BagError&) {
    std::fclose(file_);  // the bag is unusable; do not try again from the destructor
    file_ = nullptr;
    throw;
  }
  std::FILE* f = file_;
  file_ = nullptr;
  if (std::fclose(f) != 0) fail(std::string("close failed: ") + std::strerror(errno));
}

}  // namespace colrio::bag
