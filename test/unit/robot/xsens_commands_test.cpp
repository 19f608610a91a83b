// Configuring an MTi (xsens_commands.hpp) against a fake one on a pseudo-terminal: it reads the
// host's commands from the master side and answers them as told (acknowledgements, an Error, or
// nothing), streaming MTData2 whenever it is measuring.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include "sensor_frames.hpp"
#include "sensors/sensor_uri.hpp"
#include "sensors/xsens_commands.hpp"

namespace colrio::robot::sensors {
namespace {

using colrio::test::Bytes;
using colrio::test::from_hex;
using colrio::test::xsens::Command;
using namespace std::chrono_literals;

// A fake MTi on the master side of a pty. `answer` gets each command and how many of that MID came
// before it, and returns the bytes to send back (none: silence). While measuring it sends an
// MTData2 every 5 ms, counters from `counter`; an acknowledged GoToConfig stops it, an
// acknowledged GoToMeasurement starts it with the first message in the same write.
class FakeMti {
 public:
  using Answer = std::function<Bytes(const Command&, int earlier)>;
  FakeMti(Answer answer, bool measuring, std::uint16_t counter = 50000)
      : answer_(std::move(answer)), measuring_(measuring), counter_(counter) {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) throw std::runtime_error("no pty");
    char name[128] = {};
    if (::ptsname_r(master_, name, sizeof name) != 0) throw std::runtime_error("ptsname_r");
    slave_ = name;
    // Non-blocking: with nobody reading the slave, samples are dropped rather than block the fake.
    ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeMti() {
    stop_ = true;
    thread_.join();
    ::close(master_);
  }
  const std::string& slave() const { return slave_; }
  std::vector<std::uint8_t> mids() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::uint8_t> out;
    for (const Command& c : received_) out.push_back(c.mid);
    return out;
  }
  std::vector<Command> received() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return received_;
  }

 private:
  void send(const Bytes& bytes) {
    // Ignored: while the host has not opened the slave, writes may fail; the test sees the rest.
    if (!bytes.empty() && ::write(master_, bytes.data(), bytes.size()) < 0) return;
  }
  Bytes sample() {
    const std::uint16_t c = counter_++;
    return colrio::test::xsens::imu_message(c, 100000u + 50u * c);  // 5 ms of 1e-4 s
  }
  void answer(const Command& c) {
    int earlier = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const Command& r : received_) earlier += r.mid == c.mid ? 1 : 0;
      received_.push_back(c);
    }
    Bytes reply = answer_(c, earlier);
    const bool acked = !reply.empty() && reply[2] == c.mid + 1;
    if (acked && c.mid == kXbusGoToConfig) measuring_ = false;
    if (acked && c.mid == kXbusGoToMeasurement) {
      measuring_ = true;
      counter_ = 0;
      const Bytes first = sample();
      reply.insert(reply.end(), first.begin(), first.end());
      next_sample_ = std::chrono::steady_clock::now() + 5ms;
    }
    send(reply);
  }
  void run() {
    Bytes pending;
    next_sample_ = std::chrono::steady_clock::now();
    while (!stop_) {
      pollfd p{master_, POLLIN, 0};
      if (::poll(&p, 1, 2) > 0 && (p.revents & POLLIN)) {
        std::uint8_t buffer[256];
        const ssize_t n = ::read(master_, buffer, sizeof buffer);
        if (n > 0) pending.insert(pending.end(), buffer, buffer + n);
      }
      for (const Command& c : colrio::test::xsens::take_commands(pending)) answer(c);
      if (measuring_ && std::chrono::steady_clock::now() >= next_sample_) {
        send(sample());
        next_sample_ += 5ms;
      }
    }
  }

  Answer answer_;
  std::atomic<bool> measuring_;
  std::uint16_t counter_;
  std::chrono::steady_clock::time_point next_sample_;
  int master_ = -1;
  std::string slave_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  std::vector<Command> received_;
  std::thread thread_;
};

Bytes cooperative(const Command& c, int) { return colrio::test::xsens::acknowledge(c); }

XsensSource source_for(const FakeMti& mti, int rate_hz) {
  return parse_xsens_uri("xsens://" + mti.slave() + "?baud=921600&configure=" + std::to_string(rate_hz));
}

std::string configure_error(FakeMti& mti, int rate_hz, XsensCommandOptions options = {}) {
  SerialPort port(mti.slave(), 115200);
  XsensParser parser;
  std::vector<XsensImuSample> after;
  try {
    configure_xsens(port, parser, source_for(mti, rate_hz), after, options);
  } catch (const XsensConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

// Reads samples from the port until `count` have come (each read waits at most 1 s).
std::vector<XsensImuSample> read_samples(SerialPort& port, XsensParser& parser, std::size_t count) {
  std::vector<XsensImuSample> samples;
  std::uint8_t buffer[512];
  while (samples.size() < count) {
    const ReadResult r = port.read_some(buffer, sizeof buffer, 1000ms);
    if (r.status != ReadStatus::Data) break;
    parser.feed(buffer, r.bytes, samples);
  }
  return samples;
}

TEST(XsensCommands, MessagesAreTheDocumentedBytes) {
  // MT0101P's examples: GoToConfig and GoToMeasurement have no data; the checksum makes the bytes
  // after the preamble sum to 0.
  EXPECT_EQ(xbus_message(kXbusGoToConfig, {}), from_hex("FA FF 30 00 D1"));
  EXPECT_EQ(xbus_message(kXbusGoToMeasurement, {}), from_hex("FA FF 10 00 F1"));
  // PacketCounter, SampleTimeFine, Acceleration and RateOfTurn (float32, ENU) at 400 Hz.
  EXPECT_EQ(xsens_output_configuration(400), from_hex("1020 0190 1060 0190 4020 0190 8020 0190"));
  const Bytes long_payload(300, 0x01);
  const Bytes extended = xbus_message(0xC0, long_payload);
  ASSERT_EQ(extended.size(), 6u + 300 + 1);
  EXPECT_EQ(Bytes(extended.begin(), extended.begin() + 6), from_hex("FA FF C0 FF 01 2C"));
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i < extended.size(); ++i) sum = static_cast<std::uint8_t>(sum + extended[i]);
  EXPECT_EQ(sum, 0);
  EXPECT_NE(xsens_error_text(0x21).find("parameter"), std::string::npos);
  EXPECT_NE(xsens_error_text(0x21).find("0x21"), std::string::npos);
  EXPECT_NE(xsens_error_text(0x77).find("unknown error code (error 0x77)"), std::string::npos);
}

TEST(XsensCommands, ParsesItsSourceString) {
  const XsensSource plain = parse_xsens_uri("xsens://ttyUSB1");
  EXPECT_EQ(plain.device, "/dev/ttyUSB1");
  EXPECT_EQ(plain.baud, 115200);
  EXPECT_EQ(plain.configure_hz, 0);  // the device is used as it is set
  const XsensSource set = parse_xsens_uri("xsens:///dev/ttyUSB0?baud=921600&configure=400");
  EXPECT_EQ(set.device, "/dev/ttyUSB0");
  EXPECT_EQ(set.baud, 921600);
  EXPECT_EQ(set.configure_hz, 400);
  const auto error = [](const std::string& text) -> std::string {
    try {
      parse_xsens_uri(text);
    } catch (const SensorUriError& e) {
      return e.what();
    }
    return "(no error)";
  };
  // 400 messages of 47 bytes a second need 188000 baud.
  EXPECT_NE(error("xsens:///dev/ttyUSB0?baud=115200&configure=400").find("configure=400 needs 188000 baud"),
            std::string::npos);
  EXPECT_EQ(error("xsens:///dev/ttyUSB0?baud=230400&configure=400"), "(no error)");
  EXPECT_NE(error("xsens:///dev/ttyUSB0?configure=0").find("configure=0 is not a whole number in [1, 2000]"),
            std::string::npos);
  EXPECT_NE(error("xsens:///dev/ttyUSB0?configure=fast").find("configure=fast"), std::string::npos);
  EXPECT_NE(error("xsens:///dev/ttyUSB0?rate=100").find("known: baud, configure"), std::string::npos);
  EXPECT_NE(error("linktrack:///dev/ttyUSB0").find("expected xsens://"), std::string::npos);
}

TEST(XsensCommands, ACooperativeMtiIsConfiguredAndStreams) {
  FakeMti mti(cooperative, true);
  SerialPort port(mti.slave(), 921600);
  XsensParser parser;
  std::vector<XsensImuSample> after;
  configure_xsens(port, parser, source_for(mti, 200), after);
  EXPECT_EQ(mti.mids(), (std::vector<std::uint8_t>{0x30, 0xC0, 0x10}));
  EXPECT_EQ(mti.received()[1].payload, from_hex("1020 00C8 1060 00C8 4020 00C8 8020 00C8"));
  // The first sample of the new configuration came with the last acknowledgement (and more may
  // have been read with it); the old configuration's (counters from 50000) are not handed on.
  ASSERT_GE(after.size(), 1u);
  const std::vector<XsensImuSample> more = read_samples(port, parser, 10);
  after.insert(after.end(), more.begin(), more.end());
  ASSERT_GE(after.size(), 11u);
  for (std::size_t k = 0; k < after.size(); ++k) {
    EXPECT_EQ(after[k].packet_counter, std::optional<std::uint16_t>(k));
    EXPECT_EQ(after[k].sample_time_fine, std::optional<std::uint32_t>(100000u + 50u * k));
  }
}

TEST(XsensCommands, ALostCommandIsSentAgainAndOverflowReportsAreReadPast) {
  // The first GoToConfig is lost; the second is answered after a data overflow report, while the
  // old configuration still streams.
  FakeMti mti(
      [](const Command& c, int earlier) -> Bytes {
        if (c.mid == kXbusGoToConfig && earlier == 0) return {};
        if (c.mid == kXbusGoToConfig) {
          return colrio::test::concat({colrio::test::xsens::error_message(0x29), colrio::test::xsens::acknowledge(c)});
        }
        return colrio::test::xsens::acknowledge(c);
      },
      true);
  XsensCommandOptions options;
  options.timeout = 200ms;
  EXPECT_EQ(configure_error(mti, 100, options), "(no error)");
  EXPECT_EQ(mti.mids(), (std::vector<std::uint8_t>{0x30, 0x30, 0xC0, 0x10}));
}

TEST(XsensCommands, ARefusedRateNamesTheErrorCode) {
  FakeMti mti(
      [](const Command& c, int) {
        return c.mid == kXbusSetOutputConfiguration ? colrio::test::xsens::error_message(0x21)
                                                    : colrio::test::xsens::acknowledge(c);
      },
      false);
  const std::string message = configure_error(mti, 1000, {});
  EXPECT_EQ(message.find("xsens://" + mti.slave() + ": "), 0u) << message;
  EXPECT_NE(message.find("SetOutputConfiguration at 1000 Hz refused: parameter invalid or not within range (error 0x21)"),
            std::string::npos)
      << message;
  EXPECT_EQ(mti.mids(), (std::vector<std::uint8_t>{0x30, 0xC0}));  // an answer: not sent again
}

TEST(XsensCommands, ARateTheDeviceDidNotApplyIsAnError) {
  // The device acknowledges, but with Acceleration at 100 Hz: the rate asked for is not one it has.
  FakeMti mti(
      [](const Command& c, int) {
        if (c.mid != kXbusSetOutputConfiguration) return colrio::test::xsens::acknowledge(c);
        return colrio::test::xsens::message(0xC1, from_hex("1020 FFFF 1060 FFFF 4020 0064 8020 00C8"));
      },
      false);
  const std::string message = configure_error(mti, 200, {});
  EXPECT_NE(message.find("did not apply Acceleration at 200 Hz (100 Hz)"), std::string::npos) << message;
}

TEST(XsensCommands, ASilentDeviceIsNamedAfterThreeTries) {
  FakeMti mti([](const Command&, int) { return Bytes{}; }, false);
  XsensCommandOptions options;
  options.timeout = 100ms;
  const auto start = std::chrono::steady_clock::now();
  const std::string message = configure_error(mti, 100, options);
  EXPECT_EQ(message, "xsens://" + mti.slave() + ": no ack to GoToConfig after 3 tries");
  EXPECT_GE(std::chrono::steady_clock::now() - start, 300ms);
  EXPECT_EQ(mti.mids(), (std::vector<std::uint8_t>{0x30, 0x30, 0x30}));
}

}  // namespace
}  // namespace colrio::robot::sensors
