// PCD reader/writer with its own LZF decoder for binary_compressed data. PCL is deliberately not
// linked: its io library drags VTK and Qt into every executable that links colrio_io.
#include "colrio/io/pcd.hpp"

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace colrio::io {
namespace {

struct Field {
  std::string name;
  int size = 4;
  char type = 'F';
  int count = 1;
  std::size_t offset = 0;  // bytes from the start of a point (binary) or of its block (compressed)
};

struct Header {
  std::vector<Field> fields;
  std::size_t width = 0, height = 1, points = 0;
  bool have_width = false, have_points = false;
  std::string data;
  std::size_t point_step = 0;
  std::size_t data_offset = 0;  // first byte after the DATA line
  std::size_t data_line = 0;    // 1-based line number of the DATA line
};

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::size_t parse_count(const std::string& path, std::size_t line, const std::string& key,
                        const std::string& token) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(token.c_str(), &end, 10);
  if (token.empty() || *end != '\0' || errno != 0 || v < 0)
    fail(path, "line " + std::to_string(line) + ": " + key + " value '" + token +
                   "' is not a non-negative integer");
  return static_cast<std::size_t>(v);
}

Header parse_header(const std::string& path, const std::string& bytes) {
  Header h;
  std::vector<int> sizes, counts;
  std::vector<char> types;
  std::size_t pos = 0, line_no = 0;
  bool have_data = false;
  while (pos < bytes.size() && !have_data) {
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    std::string key, token;
    in >> key;
    std::vector<std::string> values;
    while (in >> token) values.push_back(token);
    const std::string where = "line " + std::to_string(line_no) + ": ";
    if (key == "VERSION" || key == "VIEWPOINT") {
      continue;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      for (const auto& v : values) h.fields.push_back(Field{v});
    } else if (key == "SIZE") {
      for (const auto& v : values) sizes.push_back(static_cast<int>(parse_count(path, line_no, key, v)));
    } else if (key == "TYPE") {
      for (const auto& v : values) {
        if (v.size() != 1 || (v[0] != 'F' && v[0] != 'I' && v[0] != 'U'))
          fail(path, where + "TYPE '" + v + "' is not F, I or U");
        types.push_back(v[0]);
      }
    } else if (key == "COUNT") {
      for (const auto& v : values) counts.push_back(static_cast<int>(parse_count(path, line_no, key, v)));
    } else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      if (values.size() != 1) fail(path, where + key + " needs exactly one value");
      const std::size_t v = parse_count(path, line_no, key, values[0]);
      if (key == "WIDTH") h.width = v, h.have_width = true;
      if (key == "HEIGHT") h.height = v;
      if (key == "POINTS") h.points = v, h.have_points = true;
    } else if (key == "DATA") {
      if (values.size() != 1) fail(path, where + "DATA needs exactly one value");
      h.data = values[0];
      if (h.data != "ascii" && h.data != "binary" && h.data != "binary_compressed")
        fail(path, where + "unknown DATA format '" + h.data + "'");
      h.data_offset = std::min(pos, bytes.size());
      h.data_line = line_no;
      have_data = true;
    } else {
      fail(path, where + "unknown header keyword '" + key + "' (not a PCD file?)");
    }
  }
  if (!have_data) fail(path, "no DATA line in the header (not a PCD file, or truncated header)");
  if (h.fields.empty()) fail(path, "header has no FIELDS");
  const std::size_t n = h.fields.size();
  if (sizes.size() != n || types.size() != n)
    fail(path, "header has " + std::to_string(n) + " FIELDS but " + std::to_string(sizes.size()) +
                   " SIZE and " + std::to_string(types.size()) + " TYPE entries");
  if (!counts.empty() && counts.size() != n)
    fail(path, "header has " + std::to_string(n) + " FIELDS but " + std::to_string(counts.size()) +
                   " COUNT entries");
  for (std::size_t i = 0; i < n; ++i) {
    Field& f = h.fields[i];
    f.size = sizes[i];
    f.type = types[i];
    f.count = counts.empty() ? 1 : counts[i];
    const bool ok = (f.type == 'F' && (f.size == 4 || f.size == 8)) ||
                    (f.type != 'F' && (f.size == 1 || f.size == 2 || f.size == 4 || f.size == 8));
    if (!ok) fail(path, "field '" + f.name + "' has unsupported TYPE " + f.type + " with SIZE " +
                            std::to_string(f.size));
    if (f.count < 1) fail(path, "field '" + f.name + "' has COUNT 0");
    f.offset = h.point_step;
    h.point_step += static_cast<std::size_t>(f.size) * static_cast<std::size_t>(f.count);
  }
  if (!h.have_width) fail(path, "header has no WIDTH");
  if (!h.have_points) h.points = h.width * h.height;
  if (h.width * h.height != h.points)
    fail(path, "WIDTH * HEIGHT = " + std::to_string(h.width * h.height) + " but POINTS = " +
                   std::to_string(h.points));
  return h;
}

// LZF (the format of PCD binary_compressed): a control byte below 32 starts a literal run of
// (byte + 1) bytes; otherwise its top 3 bits are a length (7 = read one more length byte) and the
// rest, with the next byte, a back-reference distance into the output. Returns false on any
// overrun or reference before the start, i.e. on corrupt input.
bool lzf_decompress(const unsigned char* in, std::size_t in_len, unsigned char* out,
                    std::size_t out_len) {
  std::size_t ip = 0, op = 0;
  while (ip < in_len) {
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {
      const std::size_t run = ctrl + 1;
      if (ip + run > in_len || op + run > out_len) return false;
      std::memcpy(out + op, in + ip, run);
      ip += run;
      op += run;
      continue;
    }
    std::size_t len = ctrl >> 5;
    if (len == 7) {
      if (ip >= in_len) return false;
      len += in[ip++];
    }
    if (ip >= in_len) return false;
    const std::size_t distance = ((ctrl & 0x1fu) << 8) + in[ip++] + 1;
    len += 2;
    if (distance > op || op + len > out_len) return false;
    for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - distance];  // may overlap
  }
  return op == out_len;
}

double load_value(const unsigned char* p, char type, int size) {
  switch (type) {
    case 'F':
      if (size == 4) { float v; std::memcpy(&v, p, 4); return v; }
      { double v; std::memcpy(&v, p, 8); return v; }
    case 'I':
      switch (size) {
        case 1: { std::int8_t v; std::memcpy(&v, p, 1); return v; }
        case 2: { std::int16_t v; std::memcpy(&v, p, 2); return v; }
        case 4: { std::int32_t v; std::memcpy(&v, p, 4); return v; }
        default: { std::int64_t v; std::memcpy(&v, p, 8); return static_cast<double>(v); }
      }
    default:
      switch (size) {
        case 1: return *p;
        case 2: { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
        case 4: { std::uint32_t v; std::memcpy(&v, p, 4); return v; }
        default: { std::uint64_t v; std::memcpy(&v, p, 8); return static_cast<double>(v); }
      }
  }
}

int find_field(const Header& h, const std::string& name) {
  for (std::size_t i = 0; i < h.fields.size(); ++i)
    if (h.fields[i].name == name) return static_cast<int>(i);
  return -1;
}

// Indices of the channels we read, -1 when absent.
struct Channels {
  int x, y, z, intensity, time, ring;
};

Channels locate_channels(const std::string& path, const Header& h) {
  Channels c{find_field(h, "x"), find_field(h, "y"), find_field(h, "z"), find_field(h, "intensity"),
             find_field(h, "time"), find_field(h, "ring")};
  if (c.x < 0 || c.y < 0 || c.z < 0) fail(path, "FIELDS lack x, y or z");
  return c;
}

// Appends one point from its per-field values, dropping non-finite positions.
struct Sink {
  geometry::PointCloud& cloud;
  const Channels& ch;
  std::size_t dropped = 0;

  template <typename Get>
  void add(const Get& get) {
    const double x = get(ch.x), y = get(ch.y), z = get(ch.z);
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      ++dropped;
      return;
    }
    cloud.xyz.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    if (ch.intensity >= 0) cloud.intensity.push_back(static_cast<float>(get(ch.intensity)));
    if (ch.time >= 0) cloud.time.push_back(static_cast<float>(get(ch.time)));
    if (ch.ring >= 0) cloud.ring.push_back(static_cast<std::uint16_t>(get(ch.ring)));
  }
};

void read_ascii(const std::string& path, const std::string& bytes, const Header& h, Sink& sink) {
  // Column of the first element of every field on an ascii line.
  std::vector<std::size_t> column(h.fields.size());
  std::size_t columns = 0;
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    column[i] = columns;
    columns += static_cast<std::size_t>(h.fields[i].count);
  }
  std::vector<double> values(columns);
  std::size_t pos = h.data_offset, line_no = h.data_line, read = 0;
  while (read < h.points) {
    if (pos >= bytes.size())
      fail(path, "truncated: header promises " + std::to_string(h.points) + " points, file has " +
                     std::to_string(read));
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    const std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const char* p = line.c_str();
    for (std::size_t k = 0; k < columns; ++k) {
      char* end = nullptr;
      values[k] = std::strtod(p, &end);
      if (end == p)
        fail(path, "line " + std::to_string(line_no) + ": expected " + std::to_string(columns) +
                       " numbers, value " + std::to_string(k + 1) + " is missing or not a number");
      p = end;
    }
    while (*p == ' ' || *p == '\t' || *p == '\r') ++p;
    if (*p != '\0')
      fail(path, "line " + std::to_string(line_no) + ": more than " + std::to_string(columns) +
                     " values or trailing garbage");
    sink.add([&](int f) { return values[column[static_cast<std::size_t>(f)]]; });
    ++read;
  }
}

// Binary and decompressed binary_compressed data share one accessor: field f of point i starts at
// start(f) + i * stride(f).
void read_binary_layout(const unsigned char* data, const Header& h, bool field_major, Sink& sink) {
  const std::size_t n = h.fields.size();
  std::vector<std::size_t> start(n), stride(n);
  for (std::size_t f = 0; f < n; ++f) {
    const std::size_t element = static_cast<std::size_t>(h.fields[f].size) *
                                static_cast<std::size_t>(h.fields[f].count);
    start[f] = field_major ? h.points * h.fields[f].offset : h.fields[f].offset;
    stride[f] = field_major ? element : h.point_step;
  }
  for (std::size_t i = 0; i < h.points; ++i) {
    sink.add([&](int fi) {
      const auto f = static_cast<std::size_t>(fi);
      return load_value(data + start[f] + i * stride[f], h.fields[f].type, h.fields[f].size);
    });
  }
}

}  // namespace

geometry::PointCloud read_pcd(const std::string& path, PcdReadInfo* info) {
  std::ifstream file(path, std::ios::binary);
  if (!file) fail(path, "cannot open file (" + std::string(std::strerror(errno)) + ")");
  const std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (file.bad()) fail(path, "read error");
  if (bytes.empty()) fail(path, "file is empty");

  const Header h = parse_header(path, bytes);
  const Channels ch = locate_channels(path, h);
  geometry::PointCloud cloud;
  cloud.reserve(h.points, ch.intensity >= 0, ch.time >= 0, ch.ring >= 0);
  Sink sink{cloud, ch};

  const std::size_t expected = h.points * h.point_step;
  const std::size_t available = bytes.size() - h.data_offset;
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data()) + h.data_offset;
  if (h.data == "ascii") {
    read_ascii(path, bytes, h, sink);
  } else if (h.data == "binary") {
    if (available < expected)
      fail(path, "truncated: " + std::to_string(h.points) + " points of " +
                     std::to_string(h.point_step) + " bytes need " + std::to_string(expected) +
                     " bytes of data, file has " + std::to_string(available));
    read_binary_layout(data, h, false, sink);
  } else {
    std::uint32_t compressed = 0, uncompressed = 0;
    if (available < 8) fail(path, "truncated: binary_compressed data has no size words");
    std::memcpy(&compressed, data, 4);
    std::memcpy(&uncompressed, data + 4, 4);
    if (uncompressed != expected)
      fail(path, "corrupt: binary_compressed says " + std::to_string(uncompressed) +
                     " uncompressed bytes, header implies " + std::to_string(expected));
    if (available - 8 < compressed)
      fail(path, "truncated: " + std::to_string(compressed) + " compressed bytes announced, file has " +
                     std::to_string(available - 8));
    std::vector<unsigned char> plain(expected);
    if (!lzf_decompress(data + 8, compressed, plain.data(), expected))
      fail(path, "corrupt: binary_compressed data does not decompress to " +
                     std::to_string(expected) + " bytes");
    read_binary_layout(plain.data(), h, true, sink);
  }
  if (info) *info = PcdReadInfo{h.points, sink.dropped, h.data};
  return cloud;
}

void write_pcd(const std::string& path, const geometry::PointCloud& cloud) {
  if (!cloud.consistent())
    fail(path, "cannot write: point cloud channels have different lengths");
  const bool with_i = cloud.has_intensity(), with_t = cloud.has_time(), with_r = cloud.has_ring();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) fail(path, "cannot open for writing (" + std::string(std::strerror(errno)) + ")");
  std::string fields = "x y z", sizes = "4 4 4", types = "F F F", counts = "1 1 1";
  if (with_i) fields += " intensity", sizes += " 4", types += " F", counts += " 1";
  if (with_t) fields += " time", sizes += " 4", types += " F", counts += " 1";
  if (with_r) fields += " ring", sizes += " 2", types += " U", counts += " 1";
  const std::size_t n = cloud.size();
  out << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " << fields << "\nSIZE "
      << sizes << "\nTYPE " << types << "\nCOUNT " << counts << "\nWIDTH " << n
      << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA binary\n";
  const std::size_t step = 12 + (with_i ? 4 : 0) + (with_t ? 4 : 0) + (with_r ? 2 : 0);
  std::vector<char> buffer(n * step);
  char* p = buffer.data();
  for (std::size_t i = 0; i < n; ++i) {
    std::memcpy(p, cloud.xyz[i].data(), 12);
    p += 12;
    if (with_i) std::memcpy(p, &cloud.intensity[i], 4), p += 4;
    if (with_t) std::memcpy(p, &cloud.time[i], 4), p += 4;
    if (with_r) std::memcpy(p, &cloud.ring[i], 2), p += 2;
  }
  out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  out.close();
  if (!out) fail(path, "write failed");
}

}  // namespace colrio::io
