// SerialPort on real pseudo-terminals: the test holds the master side (the "sensor") and the port
// under test opens the slave, as it would open /dev/ttyUSB0. Every read is bounded by a timeout.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include "sensor_frames.hpp"
#include "sensors/linktrack_frame.hpp"
#include "sensors/serial_port.hpp"
#include "sensors/xsens_mtdata2.hpp"

namespace colrio::robot::sensors {
namespace {

using Bytes = std::vector<std::uint8_t>;
using namespace std::chrono_literals;

// The master side of a pty pair; slave() is the device path a SerialPort opens.
class PseudoTerminal {
 public:
  PseudoTerminal() {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) {
      throw std::runtime_error(std::string("pty: ") + std::strerror(errno));
    }
    char name[128] = {};
    if (::ptsname_r(master_, name, sizeof name) != 0) throw std::runtime_error("ptsname_r");
    slave_ = name;
  }
  ~PseudoTerminal() { close_master(); }
  PseudoTerminal(const PseudoTerminal&) = delete;
  PseudoTerminal& operator=(const PseudoTerminal&) = delete;

  const std::string& slave() const { return slave_; }
  // What the port wrote, waiting at most 2 s for `want` bytes.
  Bytes read(std::size_t want) const {
    Bytes got;
    const auto deadline = std::chrono::steady_clock::now() + 2s;
    while (got.size() < want && std::chrono::steady_clock::now() < deadline) {
      pollfd p{master_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      std::uint8_t buffer[256];
      const ssize_t n = ::read(master_, buffer, sizeof buffer);
      if (n > 0) got.insert(got.end(), buffer, buffer + n);
    }
    return got;
  }
  void write(const std::uint8_t* data, std::size_t size) const {
    ASSERT_EQ(::write(master_, data, size), static_cast<ssize_t>(size));
  }
  void close_master() {
    if (master_ >= 0) ::close(master_);
    master_ = -1;
  }

 private:
  int master_ = -1;
  std::string slave_;
};

// Reads from `port` until `want` bytes have arrived; each read waits at most 2 s.
Bytes read_exactly(SerialPort& port, std::size_t want) {
  Bytes got;
  std::uint8_t buffer[512];
  while (got.size() < want) {
    const ReadResult r = port.read_some(buffer, sizeof buffer, 2000ms);
    if (r.status != ReadStatus::Data) {
      ADD_FAILURE() << "after " << got.size() << " of " << want << " bytes: "
                    << (r.status == ReadStatus::Timeout ? "timeout" : r.error);
      break;
    }
    got.insert(got.end(), buffer, buffer + r.bytes);
  }
  return got;
}

// Writes `stream` from the sensor side in chunks of `chunk` bytes, reading each chunk back
// through the port before the next (a pty buffers only a few kilobytes).
Bytes pass_through(PseudoTerminal& pty, SerialPort& port, const Bytes& stream, std::size_t chunk) {
  Bytes received;
  for (std::size_t at = 0; at < stream.size(); at += chunk) {
    const std::size_t n = std::min(chunk, stream.size() - at);
    pty.write(stream.data() + at, n);
    const Bytes got = read_exactly(port, n);
    received.insert(received.end(), got.begin(), got.end());
    if (got.size() != n) break;
  }
  return received;
}

Bytes linktrack_frame(std::uint8_t id, std::uint16_t distance_mm) {
  Bytes b(120 + 13, 0);  // one node, layout as in linktrack_frame.hpp
  b[0] = 0x55;
  b[1] = 0x04;
  b[2] = static_cast<std::uint8_t>(b.size());
  b[5] = id;
  b[116] = 0x6d;  // 4.973 V
  b[117] = 0x13;
  b[118] = 1;
  b[119] = 1;
  b[120] = 7;
  b[121] = static_cast<std::uint8_t>(distance_mm);
  b[122] = static_cast<std::uint8_t>(distance_mm >> 8);
  b[124] = 177;  // -88.5 dB
  b[125] = 0x0D;  // bytes a cooked tty would rewrite: CR
  b[126] = 0x11;  // XON
  b[127] = 0x03;  // ^C
  std::uint8_t sum = 0;
  for (std::size_t i = 0; i + 1 < b.size(); ++i) sum = static_cast<std::uint8_t>(sum + b[i]);
  b.back() = sum;
  return b;
}

TEST(SerialPort, RawModePassesEveryByteValueUnchanged) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 921600);
  EXPECT_TRUE(port.is_open());
  EXPECT_EQ(port.device(), pty.slave());
  Bytes all(256 * 4);
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint8_t>(i);
  EXPECT_EQ(pass_through(pty, port, all, 97), all);  // CR, LF, ^C, ^D, XON/XOFF, DEL intact
}

TEST(SerialPort, LinkTrackFramesThroughAPty) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 921600);
  Bytes stream = {0x00, 0x55, 0x42};  // the tail of a frame the port joined mid-way
  for (std::uint8_t id = 0; id < 20; ++id) {
    const Bytes f = linktrack_frame(id, static_cast<std::uint16_t>(1000 + id));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  const Bytes received = pass_through(pty, port, stream, 7);
  ASSERT_EQ(received.size(), stream.size());
  LinkTrackParser parser;
  std::vector<bag::LinktrackNodeframe2> frames;
  parser.feed(received.data(), received.size(), frames);
  ASSERT_EQ(frames.size(), 20u);
  for (std::uint8_t id = 0; id < 20; ++id) {
    EXPECT_EQ(frames[id].id, id);
    ASSERT_EQ(frames[id].nodes.size(), 1u);
    EXPECT_EQ(std::lround(frames[id].nodes[0].distance * 1000.0f), 1000 + id);
    EXPECT_EQ(frames[id].nodes[0].fp_rssi, -88.5f);
  }
  EXPECT_EQ(parser.stats().bytes_skipped, 3u);
}

// Frames of 0, 2 and 10 nodes with garbage between them and one bad checksum, read in pieces of
// 13 bytes: every good frame decoded exactly, the bad one counted and skipped.
TEST(SerialPort, LinkTrackFramesOfSeveralSizesThroughAPty) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 921600);
  Bytes stream;
  std::vector<colrio::test::linktrack::FrameSpec> sent;
  for (std::size_t nodes : {0, 2, 10, 2}) {
    colrio::test::linktrack::FrameSpec f;
    f.id = static_cast<std::uint8_t>(sent.size());
    for (std::size_t n = 0; n < nodes; ++n)
      f.nodes.push_back({1, static_cast<std::uint8_t>(n + 1), static_cast<std::int32_t>(1000 * n + 17),
                         static_cast<std::uint8_t>(160 + n), static_cast<std::uint8_t>(150 + n), 0});
    Bytes frame = colrio::test::linktrack::encode(f);
    if (sent.size() == 3) frame.back() ^= 0x5A;  // the last one: a broken checksum
    stream.insert(stream.end(), {0x55, 0x04, 0x00, 0xFF});  // garbage: a header claiming 65280 bytes
    stream.insert(stream.end(), frame.begin(), frame.end());
    sent.push_back(f);
  }
  const Bytes received = pass_through(pty, port, stream, 13);
  ASSERT_EQ(received, stream);
  LinkTrackParser parser;
  std::vector<bag::LinktrackNodeframe2> frames;
  parser.feed(received.data(), received.size(), frames);
  ASSERT_EQ(frames.size(), 3u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].id, sent[i].id);
    ASSERT_EQ(frames[i].nodes.size(), sent[i].nodes.size());
    for (std::size_t n = 0; n < frames[i].nodes.size(); ++n) {
      EXPECT_EQ(frames[i].nodes[n].id, sent[i].nodes[n].id);
      EXPECT_FLOAT_EQ(frames[i].nodes[n].distance, 1e-3f * static_cast<float>(sent[i].nodes[n].distance_mm));
      EXPECT_FLOAT_EQ(frames[i].nodes[n].fp_rssi, -0.5f * static_cast<float>(sent[i].nodes[n].fp_raw));
      EXPECT_FLOAT_EQ(frames[i].nodes[n].rx_rssi, -0.5f * static_cast<float>(sent[i].nodes[n].rx_raw));
    }
  }
  EXPECT_EQ(parser.stats().bad_checksum, 1u);
  EXPECT_EQ(parser.stats().bad_length, 4u);
}

TEST(SerialPort, XsensMessagesThroughAPty) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 115200);
  // FA FF 36 LEN {4020 0C accel} {8020 0C gyro} CS, float32 big-endian: 1.0f = 3F 80 00 00.
  Bytes message = {0xFA, 0xFF, 0x36, 0x1E, 0x40, 0x20, 0x0C, 0x3F, 0x80, 0x00, 0x00, 0x00,
                         0x00, 0x00, 0x00, 0x41, 0x1C, 0xF5, 0xC3, 0x80, 0x20, 0x0C, 0x00, 0x00,
                         0x00, 0x00, 0xBF, 0x80, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00};
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i + 1 < message.size(); ++i) {
    sum = static_cast<std::uint8_t>(sum + message[i]);
  }
  message.back() = static_cast<std::uint8_t>(-sum);
  Bytes stream;
  for (int i = 0; i < 10; ++i) stream.insert(stream.end(), message.begin(), message.end());
  const Bytes received = pass_through(pty, port, stream, 5);
  XsensParser parser;
  std::vector<XsensImuSample> samples;
  parser.feed(received.data(), received.size(), samples);
  ASSERT_EQ(samples.size(), 10u);
  EXPECT_EQ(samples[9].accel, Eigen::Vector3d(1.0, 0.0, 9.81f));  // 0x411CF5C3 is 9.81f
  EXPECT_EQ(samples[9].gyro, Eigen::Vector3d(0.0, -1.0, 0.0));
}

// Commands to a device (xsens_commands.hpp): every byte value reaches it unchanged, and a device
// that is gone is an error naming it, not a hang.
TEST(SerialPort, WritesReachTheDeviceAndAGoneOneIsAnError) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 115200);
  Bytes all(600);
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint8_t>(i * 7);
  port.write_all(all.data(), all.size(), 1000ms);
  EXPECT_EQ(pty.read(all.size()), all);
  pty.close_master();
  const auto start = std::chrono::steady_clock::now();
  try {
    port.write_all(all.data(), all.size(), 1000ms);
    ADD_FAILURE() << "a write to a gone device succeeded";
  } catch (const SerialError& e) {
    EXPECT_NE(std::string(e.what()).find(pty.slave()), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, 1500ms);
}

TEST(SerialPort, SilenceIsATimeoutNotAHang) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 115200);
  std::uint8_t buffer[16];
  const auto start = std::chrono::steady_clock::now();
  const ReadResult r = port.read_some(buffer, sizeof buffer, 50ms);
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_EQ(r.status, ReadStatus::Timeout);
  EXPECT_EQ(r.bytes, 0u);
  EXPECT_GE(waited, 45ms);
  EXPECT_LT(waited, 5s);
}

TEST(SerialPort, ClosedMasterIsDeviceGone) {
  PseudoTerminal pty;
  SerialPort port(pty.slave(), 115200);
  pty.close_master();  // the USB adapter was pulled
  std::uint8_t buffer[16];
  const auto start = std::chrono::steady_clock::now();
  const ReadResult r = port.read_some(buffer, sizeof buffer, 2000ms);
  EXPECT_EQ(r.status, ReadStatus::DeviceGone);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 1500ms);  // seen at once, not at the timeout
  EXPECT_NE(r.error.find(pty.slave()), std::string::npos) << r.error;
  // And it stays gone.
  EXPECT_EQ(port.read_some(buffer, sizeof buffer, 100ms).status, ReadStatus::DeviceGone);
}

std::string error_of(const std::string& device, int baud) {
  try {
    SerialPort port(device, baud);
  } catch (const SerialError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SerialPort, BadDevicePathIsAnErrorNamingIt) {
  const std::string message = error_of("/nonexistent/ttyUSB9", 115200);
  EXPECT_NE(message.find("/nonexistent/ttyUSB9"), std::string::npos) << message;
  EXPECT_NE(message.find(std::strerror(ENOENT)), std::string::npos) << message;
}

TEST(SerialPort, AFileThatIsNotATerminalIsAnError) {
  char path[] = "/tmp/colrio_serial_test_XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ::close(fd);
  const std::string message = error_of(path, 115200);
  ::unlink(path);
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("not a serial device"), std::string::npos) << message;
}

TEST(SerialPort, UnsupportedBaudIsAnErrorNamingIt) {
  PseudoTerminal pty;
  const std::string message = error_of(pty.slave(), 12345);
  EXPECT_NE(message.find("12345"), std::string::npos) << message;
  EXPECT_NE(message.find("921600"), std::string::npos) << message;  // lists what would work
  EXPECT_EQ(baud_constant(9600), static_cast<speed_t>(B9600));
  EXPECT_EQ(baud_constant(921600), static_cast<speed_t>(B921600));
  EXPECT_EQ(baud_constant(4000000), static_cast<speed_t>(B4000000));
  EXPECT_THROW(baud_constant(3686400), SerialError);
  EXPECT_THROW(baud_constant(0), SerialError);
  EXPECT_THROW(baud_constant(-115200), SerialError);
}

TEST(SerialPort, MovedFromPortIsClosed) {
  PseudoTerminal pty;
  SerialPort a(pty.slave(), 115200);
  SerialPort b(std::move(a));
  EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move): checking the moved-from state
  EXPECT_TRUE(b.is_open());
  std::uint8_t buffer[4];
  EXPECT_EQ(a.read_some(buffer, sizeof buffer, 10ms).status, ReadStatus::DeviceGone);
  const std::uint8_t byte = 0x5A;
  pty.write(&byte, 1);
  const ReadResult r = b.read_some(buffer, sizeof buffer, 2000ms);
  ASSERT_EQ(r.status, ReadStatus::Data);
  EXPECT_EQ(buffer[0], 0x5A);
}

}  // namespace
}  // namespace colrio::robot::sensors
