// LiveSensorStream with every driver on a real device: VLP-16 packets through a loopback UDP
// socket, Xsens messages and LinkTrack frames through pseudo-terminals. What the drivers read
// comes out as the odometry's stream (IMU samples, sweeps, ranges to the setup's robots), and an
// IMU that goes away ends it.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <thread>
#include <vector>

#include <colrio/bag/dataset_setup.hpp>

#include "live_sensors.hpp"
#include "sensor_frames.hpp"
#include "vlp16_packets.hpp"

using namespace colrio;
using namespace std::chrono_literals;

namespace {

// A pseudo-terminal: the test writes to the master, the driver opens the slave by its path.
struct Pty {
  int master = -1;
  std::string slave;
  Pty() {
    master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) throw std::runtime_error("no pseudo-terminal");
    slave = ptsname(master);
  }
  ~Pty() { close_master(); }
  void write_all(const test::Bytes& bytes) const {
    for (std::size_t at = 0; at < bytes.size();) {
      const ssize_t n = ::write(master, bytes.data() + at, bytes.size() - at);
      if (n <= 0) throw std::runtime_error("pty write failed");
      at += static_cast<std::size_t>(n);
    }
  }
  void close_master() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  // What the driver wrote to the device within `timeout_ms` (empty if nothing).
  test::Bytes read_some(int timeout_ms) const {
    pollfd p{master, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0 || !(p.revents & POLLIN)) return {};
    std::uint8_t buffer[256];
    const ssize_t n = ::read(master, buffer, sizeof buffer);
    return n > 0 ? test::Bytes(buffer, buffer + n) : test::Bytes{};
  }
};

const bag::DatasetSetup& s3e() {
  static const bag::DatasetSetup setup = bag::read_setup(COLRIO_SOURCE_DIR "/deploy/datasets/s3e.yaml");
  return setup;
}

std::int64_t stamp_ns(double t) { return std::llround(t * 1e9); }

// Within one read the spacing of the device times, where the estimate did not move between two
// samples: the stamps' spacing must be that of the device times exactly (to the microsecond a
// double keeps of an epoch time), and can only fall short of it where a quicker sample lowered
// the minimum.
struct Spacings {
  std::size_t exact = 0, short_of_it = 0, other = 0;
};
Spacings spacings_within_bursts(const std::vector<double>& stamps, std::size_t burst, std::int64_t device_ns) {
  Spacings s;
  for (std::size_t k = burst + 1; k < stamps.size(); ++k) {  // the first burst sets the estimate
    if (k % burst == 0) continue;                              // across bursts: the writer's timing
    const std::int64_t spacing = stamp_ns(stamps[k]) - stamp_ns(stamps[k - 1]);
    if (std::abs(spacing - device_ns) <= 1000) {
      ++s.exact;
    } else if (spacing > 0 && spacing < device_ns) {
      ++s.short_of_it;
    } else {
      ++s.other;
    }
  }
  return s;
}


// IMU samples taken from the stream until `wanted` came or 5 s passed.
std::size_t take_imu_samples(robot::LiveSensorStream& stream, std::size_t wanted) {
  std::size_t samples = 0;
  robot::LiveSensorStream::Event event;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (samples < wanted && std::chrono::steady_clock::now() < deadline && stream.next(event))
    samples += event.kind == robot::LiveSensorStream::Kind::Imu ? 1 : 0;
  return samples;
}

}  // namespace

TEST(LiveSensors, DriversFeedTheOdometrysStreamAndAGoneImuEndsIt) {
  const bag::DatasetSetup setup = bag::read_setup(COLRIO_SOURCE_DIR "/deploy/datasets/s3e.yaml");
  Pty imu, uwb;
  robot::LiveSensorConfig config;
  config.lidar = "vlp16-udp://127.0.0.1:0";
  config.imu = "xsens://" + imu.slave + "?baud=115200";
  config.uwb = "linktrack://" + uwb.slave + "?baud=921600";
  robot::LiveSensorStream stream(config, setup, "Alpha", [] { return false; });
  EXPECT_EQ(stream.robot().info.name, "Alpha");

  const test::vlp16::Sender lidar(stream.lidar_port());
  std::thread devices([&] {
    // 1.5 s: an IMU at 100 Hz, a radio at 10 Hz (Alpha, node 0, ranging Bob and Carol, nodes 1
    // and 2), and a LiDAR turning 10 times a second.
    test::linktrack::FrameSpec frame;
    frame.id = 0;
    frame.nodes = {{1, 1, 3179, 177, 170, 0}, {1, 2, 12000, 180, 172, 0}};
    std::size_t packet = 0;
    for (int i = 0; i < 150; ++i) {
      imu.write_all(test::xsens::imu_message(static_cast<std::uint16_t>(i), static_cast<std::uint32_t>(100 * i)));
      if (i % 10 == 0) uwb.write_all(test::linktrack::encode(frame));
      for (; packet < static_cast<std::size_t>(i + 1) * test::vlp16::kPacketsPerTurn / 10; ++packet)
        lidar.send(test::vlp16::nth_packet(packet));
      std::this_thread::sleep_for(10ms);
    }
  });

  std::size_t imu_samples = 0, sweeps = 0, ranges = 0;
  robot::LiveSensorStream::Event event;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  const double now_s = 1e-9 * static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                      std::chrono::system_clock::now().time_since_epoch()).count());
  while ((imu_samples < 150 || sweeps < 10 || ranges < 2 * 15) && std::chrono::steady_clock::now() < deadline &&
         stream.next(event)) {
    switch (event.kind) {
      case robot::LiveSensorStream::Kind::Imu:
        ++imu_samples;
        EXPECT_NEAR(stream.imu().accel.z(), 9.8125, 1e-6);
        EXPECT_NEAR(stream.imu().gyro.z(), 0.5, 1e-6);
        EXPECT_NEAR(stream.imu().t, now_s, 5.0);  // host time
        break;
      case robot::LiveSensorStream::Kind::Lidar:
        ++sweeps;
        EXPECT_EQ(stream.lidar().cloud.size(), test::vlp16::kPacketsPerTurn * test::vlp16::kPointsPerPacket);
        EXPECT_NEAR(stream.lidar().stamp, now_s, 5.0);
        break;
      case robot::LiveSensorStream::Kind::Uwb:
        ++ranges;
        EXPECT_TRUE(stream.uwb().peer == 1 || stream.uwb().peer == 2);
        EXPECT_NEAR(stream.uwb().range, stream.uwb().peer == 1 ? 3.179 : 12.0, 1e-6);  // float32 metres
        break;
    }
  }
  devices.join();
  EXPECT_EQ(imu_samples, 150u);
  EXPECT_GE(sweeps, 10u);  // 15 turns; the first, partial one is no sweep
  EXPECT_EQ(ranges, 2u * 15);
  EXPECT_EQ(stream.counters().dropped, 0u);

  // The IMU unplugged: what was read is still handed out, then the stream ends.
  imu.close_master();
  const auto gone_by = std::chrono::steady_clock::now() + 5s;
  while (stream.next(event) && std::chrono::steady_clock::now() < gone_by) {
  }
  EXPECT_LT(std::chrono::steady_clock::now(), gone_by) << "the stream did not end when the IMU went away";
}

TEST(LiveSensors, BadSourcesAreNamed) {
  const bag::DatasetSetup setup = bag::read_setup(COLRIO_SOURCE_DIR "/deploy/datasets/s3e.yaml");
  auto error = [&](const robot::LiveSensorConfig& c) -> std::string {
    try {
      robot::LiveSensorStream stream(c, setup, "Alpha", [] { return true; });
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error({"vlp16-udp://127.0.0.1:0", "", ""}).find("an IMU (--imu)"), std::string::npos);
  EXPECT_NE(error({"vlp16-udp://127.0.0.1:0", "xsens:///dev/colrio-no-such-tty?baud=115200", ""})
                .find("/dev/colrio-no-such-tty"),
            std::string::npos);
  EXPECT_NE(error({"vlp16-udp://127.0.0.1:0", "linktrack:///dev/ttyUSB0?baud=115200", ""}).find("expected xsens://"),
            std::string::npos);
  EXPECT_NE(error({"vlp16-udp://300.0.0.1:0", "xsens:///dev/null", ""}).find("300.0.0.1"), std::string::npos);
}

// Xsens messages (SampleTimeFine 10 ms apart) and LinkTrack frames (system_time 20 ms apart)
// written in bursts, as a USB adapter delivers them after its latency timer: each burst is read
// at once, so read-time stamps would be equal within a burst. Stamps from the device clocks keep
// the devices' spacing instead.
TEST(LiveSensors, SamplesReadInBurstsAreSpacedByTheirDeviceTimes) {
  Pty imu, uwb;
  robot::LiveSensorConfig config;
  config.lidar = "vlp16-udp://127.0.0.1:0";
  config.imu = "xsens://" + imu.slave + "?baud=115200";
  config.uwb = "linktrack://" + uwb.slave + "?baud=921600";
  robot::LiveSensorStream stream(config, s3e(), "Alpha", [] { return false; });
  constexpr std::size_t kBurst = 10, kBursts = 15, kUwbBurst = 5;
  std::thread devices([&] {
    test::linktrack::FrameSpec frame;
    frame.id = 0;
    frame.nodes = {{1, 1, 3179, 177, 170, 0}};
    for (std::size_t b = 0; b < kBursts; ++b) {
      test::Bytes imu_burst, uwb_burst;
      for (std::size_t i = b * kBurst; i < (b + 1) * kBurst; ++i)
        imu_burst = test::concat({imu_burst, test::xsens::imu_message(static_cast<std::uint16_t>(i),
                                                                      static_cast<std::uint32_t>(4'000'000'000u + 100 * i))});
      for (std::size_t i = b * kUwbBurst; i < (b + 1) * kUwbBurst; ++i) {
        frame.system_time = static_cast<std::uint32_t>(1'000'000 + 20 * i);
        uwb_burst = test::concat({uwb_burst, test::linktrack::encode(frame)});
      }
      imu.write_all(imu_burst);
      uwb.write_all(uwb_burst);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a burst's device time
    }
  });
  std::vector<double> imu_stamps, uwb_stamps;
  robot::LiveSensorStream::Event event;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while ((imu_stamps.size() < kBurst * kBursts || uwb_stamps.size() < kUwbBurst * kBursts) &&
         std::chrono::steady_clock::now() < deadline && stream.next(event)) {
    if (event.kind == robot::LiveSensorStream::Kind::Imu) imu_stamps.push_back(stream.imu().t);
    if (event.kind == robot::LiveSensorStream::Kind::Uwb) uwb_stamps.push_back(stream.uwb().t);
  }
  devices.join();
  ASSERT_EQ(imu_stamps.size(), kBurst * kBursts);
  ASSERT_EQ(uwb_stamps.size(), kUwbBurst * kBursts);
  const Spacings imu_spacing = spacings_within_bursts(imu_stamps, kBurst, 10'000'000);
  const Spacings uwb_spacing = spacings_within_bursts(uwb_stamps, kUwbBurst, 20'000'000);
  std::printf("within bursts: IMU %zu exact, %zu short; UWB %zu exact, %zu short\n", imu_spacing.exact,
              imu_spacing.short_of_it, uwb_spacing.exact, uwb_spacing.short_of_it);
  EXPECT_EQ(imu_spacing.other, 0u);
  EXPECT_EQ(uwb_spacing.other, 0u);
  EXPECT_GE(imu_spacing.exact, imu_spacing.short_of_it * 4);  // a short one is the odd quicker read
  EXPECT_GE(uwb_spacing.exact, uwb_spacing.short_of_it * 2);
  const robot::LiveSensorStream::SerialClockStats imu_clock = stream.imu_clock(), uwb_clock = stream.uwb_clock();
  EXPECT_EQ(imu_clock.clock.samples, kBurst * kBursts);
  EXPECT_EQ(imu_clock.read_stamped, 0u);
  EXPECT_EQ(imu_clock.clock.clock_steps, 0u);
  EXPECT_EQ(uwb_clock.clock.samples, kUwbBurst * kBursts);
  // Host - device: the host's epoch time less the device's 400000 s of SampleTimeFine.
  const double now_s = 1e-9 * static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                      std::chrono::system_clock::now().time_since_epoch()).count());
  EXPECT_NEAR(1e-9 * static_cast<double>(imu_clock.clock.offset_ns), now_s - 400'000.0, 5.0);
  const std::string report = stream.driver_report();
  EXPECT_NE(report.find("IMU: 150 samples"), std::string::npos) << report;
  EXPECT_NE(report.find("clock: SampleTimeFine, host - device "), std::string::npos) << report;
  EXPECT_NE(report.find("clock: system_time, host - device "), std::string::npos) << report;
  EXPECT_NE(report.find("0 steps"), std::string::npos) << report;
}

// An MTi sending no SampleTimeFine: its samples are stamped at the read time, and the report says so.
TEST(LiveSensors, AnMtiWithoutSampleTimeFineIsStampedAtTheReadTime) {
  Pty imu;
  robot::LiveSensorConfig config;
  config.lidar = "vlp16-udp://127.0.0.1:0";
  config.imu = "xsens://" + imu.slave;
  robot::LiveSensorStream stream(config, s3e(), "Alpha", [] { return false; });
  test::Bytes burst;
  for (std::uint16_t i = 0; i < 20; ++i) burst = test::concat({burst, test::xsens::imu_message_without_time(i)});
  imu.write_all(burst);
  EXPECT_EQ(take_imu_samples(stream, 20), 20u);
  EXPECT_EQ(stream.imu_clock().read_stamped, 20u);
  EXPECT_EQ(stream.imu_clock().clock.samples, 0u);
  EXPECT_NE(stream.driver_report().find("clock: the read time (no SampleTimeFine)"), std::string::npos)
      << stream.driver_report();
}

// xsens://...&configure=RATE: the stream sets the MTi up before it reads (a fake MTi on the pty
// acknowledges each command, then streams), or fails naming the device and the command.
TEST(LiveSensors, ConfiguresTheMtiWhenAsked) {
  Pty imu;
  std::atomic<bool> done{false};
  std::vector<std::uint8_t> mids;
  std::thread mti([&] {
    test::Bytes pending;
    std::uint16_t counter = 0;
    bool measuring = false;
    while (!done) {
      const test::Bytes got = imu.read_some(5);
      pending.insert(pending.end(), got.begin(), got.end());
      for (const test::xsens::Command& c : test::xsens::take_commands(pending)) {
        mids.push_back(c.mid);
        imu.write_all(test::xsens::acknowledge(c));
        measuring = measuring || c.mid == 0x10;
      }
      if (measuring) {
        imu.write_all(test::xsens::imu_message(counter, 1000u + 25u * counter));
        ++counter;
      }
    }
  });
  robot::LiveSensorConfig config;
  config.lidar = "vlp16-udp://127.0.0.1:0";
  config.imu = "xsens://" + imu.slave + "?baud=921600&configure=400";
  {
    robot::LiveSensorStream stream(config, s3e(), "Alpha", [] { return false; });
    EXPECT_EQ(take_imu_samples(stream, 20), 20u);
    EXPECT_GT(stream.imu_clock().clock.samples, 0u);
    done = true;  // before the driver closes the port: the fake stops writing to it
    mti.join();
  }
  EXPECT_EQ(mids, (std::vector<std::uint8_t>{0x30, 0xC0, 0x10}));

  Pty silent;  // never answers
  config.imu = "xsens://" + silent.slave + "?baud=921600&configure=400";
  try {
    robot::LiveSensorStream stream(config, s3e(), "Alpha", [] { return false; });
    ADD_FAILURE() << "a silent MTi was taken";
  } catch (const std::exception& e) {
    EXPECT_EQ(std::string(e.what()), "xsens://" + silent.slave + ": no ack to GoToConfig after 3 tries");
  }
}
