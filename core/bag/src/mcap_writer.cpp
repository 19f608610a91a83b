// The MCAP writer (mcap_writer.hpp). Records are built field by field in memory, as
// mcap_records.hpp parses them. The file is only ever written with pwrite at known offsets: its
// start once, then per chunk [Chunk, MessageIndex..., provisional end] at the end of the data
// section, in one call. The open chunk is the write buffer; no stream buffer holds bytes whose
// place in the file a failure would leave unknown, so after a failed write the writer can put
// the provisional end back where it belongs.
#include "colrio/bag/mcap_writer.hpp"

#include <fcntl.h>
#include <lz4frame.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap_records.hpp"
#include "colrio/io/dataset.hpp"

namespace colrio::bag {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the MCAP writer assumes a little-endian host");

using Bytes = std::vector<std::uint8_t>;
using mcap::Opcode;

// zstd level 1, what the reference mcap C++ library uses for its "Default" compression level:
// fast enough for a live recording, most of the ratio of the higher levels on sensor data.
constexpr int kZstdLevel = 1;
constexpr std::uint64_t kMaxId = std::numeric_limits<std::uint16_t>::max();
constexpr std::uint64_t kMaxLength = std::numeric_limits<std::uint32_t>::max();

template <class T>
void put(Bytes& out, T value) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
  out.insert(out.end(), p, p + sizeof(T));
}

// Every string's length was checked against uint32 when it came in.
void put_string(Bytes& out, const std::string& text) {
  put(out, static_cast<std::uint32_t>(text.size()));
  out.insert(out.end(), text.begin(), text.end());
}

// A length field filled in once what it measures is written: a record's uint64 length, or the
// uint32 byte length of a map or an array.
template <class T>
std::size_t begin_length(Bytes& out) {
  const std::size_t at = out.size();
  put(out, T{0});
  return at;
}

template <class T>
void end_length(Bytes& out, std::size_t at) {
  const auto length = static_cast<T>(out.size() - at - sizeof(T));
  std::memcpy(out.data() + at, &length, sizeof(T));
}

std::size_t begin_record(Bytes& out, Opcode opcode) {
  out.push_back(static_cast<std::uint8_t>(opcode));
  return begin_length<std::uint64_t>(out);
}

void end_record(Bytes& out, std::size_t at) { end_length<std::uint64_t>(out, at); }

struct Schema {
  std::uint16_t id = 0;
  std::string name, encoding, data;
  bool in_data_section = false;  ///< written into a chunk already
};

struct Channel {
  std::uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
  std::uint64_t message_count = 0;
  bool in_data_section = false;
};

void append_schema(Bytes& out, const Schema& schema) {
  const std::size_t at = begin_record(out, Opcode::Schema);
  put(out, schema.id);
  put_string(out, schema.name);
  put_string(out, schema.encoding);
  put_string(out, schema.data);  // uint32 length-prefixed bytes: laid out as a string
  end_record(out, at);
}

void append_channel(Bytes& out, const Channel& channel) {
  const std::size_t at = begin_record(out, Opcode::Channel);
  put(out, channel.id);
  put(out, channel.schema_id);
  put_string(out, channel.topic);
  put_string(out, channel.message_encoding);
  const std::size_t map = begin_length<std::uint32_t>(out);
  for (const auto& [key, value] : channel.metadata) {
    put_string(out, key);
    put_string(out, value);
  }
  end_length<std::uint32_t>(out, map);
  end_record(out, at);
}

void append_data_end(Bytes& out, std::uint32_t data_section_crc) {
  const std::size_t at = begin_record(out, Opcode::DataEnd);
  put(out, data_section_crc);
  end_record(out, at);
}

// The Footer and the closing magic. With a summary, summary_crc covers out[summary_at, ...) up to
// the footer's summary_crc field, the Footer's opcode and length included, as the spec says.
void append_footer(Bytes& out, std::uint64_t summary_start, std::uint64_t offsets_start,
                   std::size_t summary_at) {
  out.push_back(static_cast<std::uint8_t>(Opcode::Footer));
  put(out, static_cast<std::uint64_t>(mcap::kFooterBodySize));
  put(out, summary_start);
  put(out, offsets_start);
  const std::uint32_t crc =
      summary_start == 0 ? 0 : io::crc32(out.data() + summary_at, out.size() - summary_at);
  put(out, crc);
  out.insert(out.end(), mcap::kMagic, mcap::kMagic + mcap::kMagicSize);
}

// What follows the data section's records until the next chunk or close() overwrites it, so that
// the file is complete at every moment between two writes: a DataEnd with the CRC so far, a
// Footer that says there is no summary, the magic.
void append_provisional_end(Bytes& out, std::uint32_t data_section_crc) {
  append_data_end(out, data_section_crc);
  append_footer(out, 0, 0, out.size());
}

struct TimeRange {
  std::uint64_t start = 0, end = 0;  ///< 0, 0 while empty, as the spec wants then
  bool empty = true;

  void add(std::uint64_t time) {
    start = empty ? time : std::min(start, time);
    end = empty ? time : std::max(end, time);
    empty = false;
  }
};

// The chunk being filled: its records uncompressed, and per channel (by id) the log_time and
// offset within the records of each message, for the message indexes.
struct OpenChunk {
  Bytes records;
  TimeRange times;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> index;

  void clear() {
    records.clear();  // keeps the capacity: the next chunk needs as much
    times = {};
    index.clear();
  }
};

// Where a chunk went in the file, for its ChunkIndex record.
struct ChunkPlace {
  std::uint64_t start = 0, length = 0;  ///< of the Chunk record, opcode and length included
  std::uint64_t stored_size = 0;        ///< of its records as stored (compressed)
  std::map<std::uint16_t, std::uint64_t> message_indexes;  ///< channel: file offset of its index
  std::uint64_t message_index_length = 0;
};

struct ZstdContextDeleter {
  void operator()(ZSTD_CCtx* context) const { ZSTD_freeCCtx(context); }
};

// Appends chunk records compressed as the writer's options say.
class Compressor {
 public:
  explicit Compressor(const std::string& compression) : name_(compression) {
    if (compression != "" && compression != "zstd" && compression != "lz4") {
      throw std::invalid_argument("MCAP chunk compression \"" + compression +
                                  "\" is not one of \"zstd\", \"lz4\" and \"\" (none)");
    }
    if (compression == "zstd") {
      zstd_.reset(ZSTD_createCCtx());
      if (!zstd_) throw std::bad_alloc();
    }
  }

  const std::string& name() const { return name_; }

  /// Throws std::runtime_error when the library refuses.
  void append(const Bytes& in, Bytes& out) const {
    const std::size_t at = out.size();
    if (name_.empty()) {
      out.insert(out.end(), in.begin(), in.end());
    } else if (zstd_) {
      const std::size_t bound = ZSTD_compressBound(in.size());
      out.resize(at + bound);
      const std::size_t n =
          ZSTD_compressCCtx(zstd_.get(), out.data() + at, bound, in.data(), in.size(), kZstdLevel);
      if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
      out.resize(at + n);
    } else {
      LZ4F_preferences_t preferences{};
      preferences.frameInfo.contentSize = in.size();
      const std::size_t bound = LZ4F_compressFrameBound(in.size(), &preferences);
      out.resize(at + bound);
      const std::size_t n =
          LZ4F_compressFrame(out.data() + at, bound, in.data(), in.size(), &preferences);
      if (LZ4F_isError(n)) throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(n));
      out.resize(at + n);
    }
  }

 private:
  std::string name_;
  std::unique_ptr<ZSTD_CCtx, ZstdContextDeleter> zstd_;
};

// Writes all of `n` bytes at `offset`; 0, or the errno of the failure.
int write_all_at(int fd, const std::uint8_t* data, std::size_t n, std::uint64_t offset) {
  while (n > 0) {
    const ssize_t written = ::pwrite(fd, data, n, static_cast<off_t>(offset));
    if (written < 0 && errno == EINTR) continue;
    if (written <= 0) return written < 0 ? errno : EIO;
    data += written;
    n -= static_cast<std::size_t>(written);
    offset += static_cast<std::uint64_t>(written);
  }
  return 0;
}

void check_length(const std::string& text, const std::string& what, const std::string& file) {
  if (text.size() > kMaxLength) {
    throw BagError(file, what + " is longer than an MCAP string can be (4 GiB)");
  }
}

}  // namespace

struct McapWriter::State {
  enum class Mode { Open, Closed, Failed };

  State(const std::filesystem::path& file, McapWriterOptions writer_options)
      : path(file), options(std::move(writer_options)), compressor(options.compression) {}
  ~State() {
    if (fd >= 0) ::close(fd);
  }

  [[noreturn]] void fail(const std::string& what) const { throw BagError(path.string(), what); }
  void require_open(const char* call) const;
  [[noreturn]] void fail_write(const std::string& what, int error);
  void write_at(std::uint64_t offset, const Bytes& bytes);
  void open_file();
  void declare(Channel& channel);
  void add_message(Channel& channel, std::uint64_t log_time, std::uint64_t publish_time,
                   const std::uint8_t* data, std::size_t size);
  void write_chunk();
  void append_chunk_index(const ChunkPlace& place);
  std::uint64_t append_chunk_record(Bytes& records_out);
  void append_message_indexes(Bytes& out, std::uint64_t chunk_start,
                              std::map<std::uint16_t, std::uint64_t>& offsets);
  void append_statistics(Bytes& out) const;
  void append_summary(Bytes& out, std::uint64_t file_offset_of_out);
  void finish();

  std::filesystem::path path;
  McapWriterOptions options;
  Compressor compressor;
  int fd = -1;
  Mode mode = Mode::Open;
  std::string failure;
  std::uint64_t data_end = 0;   ///< end of the data section's records; 0 until the start is written
  std::uint64_t file_size = 0;  ///< the largest size the file has had
  std::uint32_t data_crc = 0;   ///< CRC-32 of the file's bytes before data_end
  std::vector<Schema> schemas;  ///< schema id - 1
  std::vector<Channel> channels;  ///< channel id - 1
  OpenChunk chunk;
  Bytes chunk_indexes;  ///< the ChunkIndex records for the summary
  std::uint32_t chunk_count = 0;
  std::uint64_t message_count = 0;
  TimeRange times;
  Bytes out;  ///< the next write, reused
};

void McapWriter::State::require_open(const char* call) const {
  if (mode == Mode::Closed) fail(std::string(call) + " after close()");
  if (mode == Mode::Failed) fail(std::string(call) + ": the recording failed earlier: " + failure);
}

// A write failed: the writer is done. The provisional end goes back after the last complete
// chunk (best effort; the disk may refuse that too), so the file holds every complete chunk.
void McapWriter::State::fail_write(const std::string& what, int error) {
  mode = Mode::Failed;
  failure = what + ": " + std::strerror(error);
  if (fd >= 0 && data_end > 0) {
    Bytes end;
    append_provisional_end(end, data_crc);
    if (::ftruncate(fd, static_cast<off_t>(data_end)) == 0) {
      write_all_at(fd, end.data(), end.size(), data_end);
    }
  }
  if (fd >= 0) ::close(fd);
  fd = -1;
  fail(failure);
}

void McapWriter::State::write_at(std::uint64_t offset, const Bytes& bytes) {
  if (const int error = write_all_at(fd, bytes.data(), bytes.size(), offset)) {
    fail_write("cannot write " + std::to_string(bytes.size()) + " bytes at offset " +
                   std::to_string(offset),
               error);
  }
  file_size = std::max(file_size, offset + bytes.size());
}

void McapWriter::State::open_file() {
  const int flags = O_WRONLY | O_CREAT | O_CLOEXEC | (options.overwrite ? O_TRUNC : O_EXCL);
  fd = ::open(path.c_str(), flags, 0666);  // less the umask, as fopen creates files
  if (fd < 0) {
    const int error = errno;
    mode = Mode::Failed;
    if (error == EEXIST) fail("the file exists (McapWriterOptions::overwrite replaces it)");
    fail(std::string("cannot create the file: ") + std::strerror(error));
  }
  out.assign(mcap::kMagic, mcap::kMagic + mcap::kMagicSize);
  const std::size_t at = begin_record(out, Opcode::Header);
  put_string(out, "ros2");
  put_string(out, "colrio-dds");
  end_record(out, at);
  const std::size_t start_size = out.size();
  const std::uint32_t crc = io::crc32(out.data(), start_size);  // the data section CRC starts here
  append_provisional_end(out, crc);
  write_at(0, out);
  data_end = start_size;
  data_crc = crc;
}

// A channel's Schema and Channel records go into the chunk of its first message, as rosbag2 does:
// a reader scanning the file meets them before the message.
void McapWriter::State::declare(Channel& channel) {
  if (channel.in_data_section) return;
  if (channel.schema_id != 0) {
    Schema& schema = schemas[channel.schema_id - 1];
    if (!schema.in_data_section) append_schema(chunk.records, schema);
    schema.in_data_section = true;
  }
  append_channel(chunk.records, channel);
  channel.in_data_section = true;
}

void McapWriter::State::add_message(Channel& channel, std::uint64_t log_time,
                                    std::uint64_t publish_time, const std::uint8_t* data,
                                    std::size_t size) {
  declare(channel);
  Bytes& records = chunk.records;
  const std::uint64_t offset = records.size();
  const std::size_t at = begin_record(records, Opcode::Message);
  put(records, channel.id);
  put(records, static_cast<std::uint32_t>(channel.message_count));  // sequence, wrapping at 2^32
  put(records, log_time);
  put(records, publish_time);
  if (size > 0) records.insert(records.end(), data, data + size);
  end_record(records, at);
  chunk.index[channel.id].emplace_back(log_time, offset);
  chunk.times.add(log_time);
  times.add(log_time);
  ++channel.message_count;
  ++message_count;
  if (records.size() >= options.chunk_size) write_chunk();
}

// Appends the Chunk record of the open chunk; returns the size of its stored (compressed) records.
std::uint64_t McapWriter::State::append_chunk_record(Bytes& records_out) {
  const Bytes& records = chunk.records;
  const std::size_t at = begin_record(records_out, Opcode::Chunk);
  put(records_out, chunk.times.start);
  put(records_out, chunk.times.end);
  put(records_out, static_cast<std::uint64_t>(records.size()));
  put(records_out, io::crc32(records.data(), records.size()));
  put_string(records_out, compressor.name());
  const std::size_t stored = begin_length<std::uint64_t>(records_out);
  try {
    compressor.append(records, records_out);
  } catch (const std::runtime_error& e) {
    mode = Mode::Failed;
    failure = std::string("cannot compress a chunk: ") + e.what();
    fail(failure);
  }
  end_length<std::uint64_t>(records_out, stored);
  end_record(records_out, at);
  return records_out.size() - stored - sizeof(std::uint64_t);
}

// One MessageIndex record per channel in the chunk, its entries in log_time order (readers that
// look a time up in an index search it); `offsets` gets each record's file offset.
void McapWriter::State::append_message_indexes(Bytes& out_bytes, std::uint64_t chunk_start,
                                               std::map<std::uint16_t, std::uint64_t>& offsets) {
  for (auto& [channel, entries] : chunk.index) {
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    offsets[channel] = chunk_start + out_bytes.size();
    const std::size_t at = begin_record(out_bytes, Opcode::MessageIndex);
    put(out_bytes, channel);
    const std::size_t array = begin_length<std::uint32_t>(out_bytes);
    for (const auto& [log_time, offset] : entries) {
      put(out_bytes, log_time);
      put(out_bytes, offset);
    }
    end_length<std::uint32_t>(out_bytes, array);
    end_record(out_bytes, at);
  }
}

// Writes the open chunk and its message indexes over the provisional end, and a new provisional
// end after them, in one write; notes its ChunkIndex record for the summary.
void McapWriter::State::write_chunk() {
  if (chunk.records.empty()) return;
  ChunkPlace place;
  place.start = data_end;
  out.clear();
  place.stored_size = append_chunk_record(out);
  place.length = out.size();
  append_message_indexes(out, place.start, place.message_indexes);
  const std::size_t data_bytes = out.size();
  place.message_index_length = data_bytes - place.length;
  const std::uint32_t crc = io::crc32(out.data(), data_bytes, data_crc);
  append_provisional_end(out, crc);
  write_at(place.start, out);
  append_chunk_index(place);
  data_end += data_bytes;
  data_crc = crc;
  ++chunk_count;
  chunk.clear();
}

void McapWriter::State::append_chunk_index(const ChunkPlace& place) {
  const std::size_t at = begin_record(chunk_indexes, Opcode::ChunkIndex);
  put(chunk_indexes, chunk.times.start);
  put(chunk_indexes, chunk.times.end);
  put(chunk_indexes, place.start);
  put(chunk_indexes, place.length);
  const std::size_t map = begin_length<std::uint32_t>(chunk_indexes);
  for (const auto& [channel, offset] : place.message_indexes) {
    put(chunk_indexes, channel);
    put(chunk_indexes, offset);
  }
  end_length<std::uint32_t>(chunk_indexes, map);
  put(chunk_indexes, place.message_index_length);
  put_string(chunk_indexes, compressor.name());
  put(chunk_indexes, place.stored_size);
  put(chunk_indexes, static_cast<std::uint64_t>(chunk.records.size()));
  end_record(chunk_indexes, at);
}

void McapWriter::State::append_statistics(Bytes& out_bytes) const {
  const std::size_t at = begin_record(out_bytes, Opcode::Statistics);
  put(out_bytes, message_count);
  put(out_bytes, static_cast<std::uint16_t>(schemas.size()));
  put(out_bytes, static_cast<std::uint32_t>(channels.size()));
  put(out_bytes, std::uint32_t{0});  // attachments
  put(out_bytes, std::uint32_t{0});  // metadata records
  put(out_bytes, chunk_count);
  put(out_bytes, times.start);
  put(out_bytes, times.end);
  const std::size_t map = begin_length<std::uint32_t>(out_bytes);
  // Every channel, so that a count of 0 reads as "no messages", not "not counted".
  for (const Channel& channel : channels) {
    put(out_bytes, channel.id);
    put(out_bytes, channel.message_count);
  }
  end_length<std::uint32_t>(out_bytes, map);
  end_record(out_bytes, at);
}

// The summary section, grouped by opcode, then a SummaryOffset record per group and the Footer;
// `base` is the file offset of out_bytes[0].
void McapWriter::State::append_summary(Bytes& out_bytes, std::uint64_t base) {
  const std::size_t summary_at = out_bytes.size();
  struct Group {
    Opcode opcode;
    std::size_t begin, end;
  };
  std::vector<Group> groups;
  const auto group = [&](Opcode opcode, const auto& append) {
    const std::size_t begin = out_bytes.size();
    append();
    if (out_bytes.size() > begin) groups.push_back({opcode, begin, out_bytes.size()});
  };
  group(Opcode::Schema, [&] {
    for (const Schema& schema : schemas) append_schema(out_bytes, schema);
  });
  group(Opcode::Channel, [&] {
    for (const Channel& channel : channels) append_channel(out_bytes, channel);
  });
  group(Opcode::ChunkIndex,
        [&] { out_bytes.insert(out_bytes.end(), chunk_indexes.begin(), chunk_indexes.end()); });
  group(Opcode::Statistics, [&] { append_statistics(out_bytes); });
  const std::uint64_t offsets_start = base + out_bytes.size();
  for (const Group& g : groups) {
    const std::size_t at = begin_record(out_bytes, Opcode::SummaryOffset);
    put(out_bytes, static_cast<std::uint8_t>(g.opcode));
    put(out_bytes, base + g.begin);
    put(out_bytes, static_cast<std::uint64_t>(g.end - g.begin));
    end_record(out_bytes, at);
  }
  append_footer(out_bytes, base + summary_at, offsets_start, summary_at);
}

void McapWriter::State::finish() {
  write_chunk();
  out.clear();
  append_data_end(out, data_crc);
  append_summary(out, data_end);
  write_at(data_end, out);
  const std::uint64_t end = data_end + out.size();
  // The summary is longer than the provisional end it replaces, so nothing is left after it; but
  // a file that ends where its footer says is worth one check.
  if (file_size > end && ::ftruncate(fd, static_cast<off_t>(end)) != 0) {
    fail_write("cannot cut the file to its end", errno);
  }
  const int closed = ::close(fd);  // NFS and some disks report a lost write only here
  fd = -1;
  if (closed != 0) fail_write("closing the file failed", errno);
  mode = Mode::Closed;
}

McapWriter::McapWriter(const std::filesystem::path& path, McapWriterOptions options)
    : state_(std::make_unique<State>(path, std::move(options))) {
  state_->open_file();
}

McapWriter::~McapWriter() {
  try {
    close();
  } catch (const std::exception&) {
    // Reported by an explicit close(); a destructor must not throw.
  }
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                     const std::string& data) {
  State& s = *state_;
  s.require_open("add_schema");
  if (name.empty()) s.fail("add_schema: a schema needs a name");
  if (encoding.empty() && !data.empty()) {
    s.fail("add_schema: schema " + name + " has data but no encoding");
  }
  check_length(name, "a schema name", s.path.string());
  check_length(encoding, "a schema encoding", s.path.string());
  check_length(data, "schema " + name + "'s data", s.path.string());
  for (const Schema& schema : s.schemas) {
    if (schema.name == name && schema.encoding == encoding && schema.data == data) return schema.id;
  }
  if (s.schemas.size() >= kMaxId) s.fail("add_schema: more than 65535 schemas");
  const auto id = static_cast<std::uint16_t>(s.schemas.size() + 1);
  s.schemas.push_back(Schema{id, name, encoding, data});
  return id;
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema, const std::string& topic,
                                      const std::string& message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  State& s = *state_;
  s.require_open("add_channel");
  if (schema > s.schemas.size()) {
    s.fail("add_channel: topic " + topic + " names schema " + std::to_string(schema) +
           ", which was not added");
  }
  if (topic.empty()) s.fail("add_channel: a channel needs a topic");
  if (message_encoding.empty()) s.fail("add_channel: topic " + topic + " has no message encoding");
  std::uint64_t metadata_bytes = 0;
  for (const auto& [key, value] : metadata) metadata_bytes += 8 + key.size() + value.size();
  if (metadata_bytes > kMaxLength)
    s.fail("add_channel: topic " + topic + "'s metadata is over 4 GiB");
  check_length(topic, "a topic", s.path.string());
  check_length(message_encoding, "a message encoding", s.path.string());
  if (s.channels.size() >= kMaxId) s.fail("add_channel: more than 65535 channels");
  const auto id = static_cast<std::uint16_t>(s.channels.size() + 1);
  Channel channel{id, schema, topic, message_encoding, metadata};
  channel.metadata.emplace("offered_qos_profiles", "");  // kept when the caller gave one
  s.channels.push_back(std::move(channel));
  return id;
}

void McapWriter::write(std::uint16_t channel, std::uint64_t log_time_ns,
                       std::uint64_t publish_time_ns, const std::uint8_t* data, std::size_t size) {
  State& s = *state_;
  s.require_open("write");
  if (channel == 0 || channel > s.channels.size()) {
    s.fail("write: channel " + std::to_string(channel) + " was not added");
  }
  if (data == nullptr && size > 0)
    s.fail("write: no data for a message of " + std::to_string(size) + " bytes");
  s.add_message(s.channels[channel - 1], log_time_ns, publish_time_ns, data, size);
}

void McapWriter::close() {
  State& s = *state_;
  if (s.mode == State::Mode::Closed) return;
  s.require_open("close");
  s.finish();
}

const std::filesystem::path& McapWriter::path() const { return state_->path; }

}  // namespace colrio::bag
