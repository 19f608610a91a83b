#pragma once
// A robot's own sensors read live by robot_node's drivers (robot_node/src/sensors): a VLP-16 on
// UDP (--lidar vlp16-udp://ADDR:PORT), an Xsens MTi on a serial port (--imu
// xsens://DEVICE?baud=N[&configure=RATE]: set its outputs first, sensors/xsens_commands.hpp) and a
// LinkTrack radio on a serial port (--uwb linktrack://DEVICE?baud=N). One thread per
// driver; their samples meet in one queue in the order they arrive, which next() hands to the
// odometry as the recordings' streams do. The setup file gives what the drivers do not measure:
// extrinsics, IMU noise, radio node ids, LiDAR ranges.
//
// Clocks: every sensor's samples are stamped by its own clock mapped to the host's (CLOCK_REALTIME)
// by a sliding minimum of (receive - device) (sensors/device_clock.hpp): the VLP-16's microseconds
// past the hour (sensors/vlp16_udp_source.hpp), the MTi's SampleTimeFine (1e-4 s, wrapping at
// 2^32) and the LinkTrack's system_time (ms, wrapping at 2^32). So samples read in one chunk keep
// their own spacing, and the serial and USB latency's jitter (ms) stays out of the stamps. The
// receive time of a serial sample is the host time its chunk was read: the wire time of the bytes
// after it in the chunk is not taken off, since the minimum is set by the samples that ended a
// chunk (nothing after them), and a nominal baud says nothing of a USB device's true transfer
// (ttyACM, a pty), where taking it off would put stamps before the measurement. An MTi whose
// messages lack SampleTimeFine (PacketCounter counts samples, it is no clock) is stamped at the
// read time, as the log says once. A stamp before the previous one of its stream (the few samples
// a device clock's step back leaves mapped by the old estimate) is dropped and counted.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include <colrio/bag/dataset_setup.hpp>
#include <colrio/bag/robot_stream.hpp>
#include <colrio/io/dataset.hpp>

#include "robot_config.hpp"
#include "sensors/device_clock.hpp"
#include "sensors/linktrack_frame.hpp"
#include "sensors/serial_port.hpp"
#include "sensors/vlp16_udp_source.hpp"
#include "sensors/xsens_mtdata2.hpp"

namespace colrio::robot {

class LiveSensorStream {
 public:
  using Kind = io::RobotEventStream::Kind;
  using Event = io::RobotEventStream::Event;

  struct Counters : bag::RangeCounters {
    std::uint64_t imu = 0, sweeps = 0;  ///< IMU samples stamped and queued (or dropped), sweeps handed out
    std::uint64_t dropped = 0;  ///< samples the queue had no room for (the odometry fell behind)
  };

  /// How a serial driver stamps its samples.
  struct SerialClockStats {
    sensors::DeviceClockStats clock;  ///< samples stamped by the device clock (samples > 0: in use)
    std::uint64_t read_stamped = 0;   ///< stamped at the read time: no device time in them
    std::uint64_t backwards = 0;      ///< dropped: stamped before the previous sample
  };

  /// Opens every driver (throws naming the one that fails) and starts their threads. `stopped`
  /// ends next().
  LiveSensorStream(const LiveSensorConfig& config, const bag::DatasetSetup& setup, const std::string& robot_name,
                   std::function<bool()> stopped);
  ~LiveSensorStream();
  LiveSensorStream(const LiveSensorStream&) = delete;
  LiveSensorStream& operator=(const LiveSensorStream&) = delete;

  /// Waits for the next sample; false once `stopped` holds, or the LiDAR or the IMU is gone.
  bool next(Event& event);
  const io::ImuSample& imu() const { return imu_; }
  const io::LidarFrame& lidar() const { return lidar_; }
  const io::UwbRange& uwb() const { return uwb_; }

  const bag::RobotSetup& robot() const { return robot_; }
  double gravity() const { return setup_.gravity; }
  Counters counters() const;
  /// The drivers' own counts (packets lost, bytes skipped, bad checksums...), for the log.
  std::string driver_report() const;
  SerialClockStats imu_clock() const;
  SerialClockStats uwb_clock() const;  ///< all zero without a radio
  /// The UDP port the LiDAR source is bound to (the URI's, or the one the system chose for 0).
  std::uint16_t lidar_port() const { return lidar_source_->socket().local().port; }

 private:
  using Sample = std::variant<io::ImuSample, io::LidarFrame, io::UwbRange>;
  void push(Sample sample);
  void lidar_loop();
  void imu_loop();
  void uwb_loop();
  void driver_ended(const char* what, const std::string& why, bool essential);

  const bag::DatasetSetup setup_;
  const bag::RobotSetup robot_;
  std::unique_ptr<sensors::Vlp16UdpSource> lidar_source_;
  std::unique_ptr<sensors::SerialPort> imu_port_, uwb_port_;
  // The IMU's parser, made before the thread when the MTi is configured (configure=RATE), with the
  // samples read after its last acknowledgement.
  sensors::XsensParser imu_parser_;
  std::vector<sensors::XsensImuSample> imu_first_;
  std::int64_t imu_first_read_ns_ = 0;
  std::function<bool()> stopped_;
  std::atomic<bool> closing_{false};
  std::atomic<bool> essential_gone_{false};

  mutable std::mutex mutex_;  // guards what follows
  std::condition_variable ready_;
  std::deque<Sample> queue_;
  Counters counters_;
  // The drivers' own counts, copied after each read: formatted only when asked (driver_report).
  sensors::Vlp16UdpStats lidar_stats_;
  sensors::XsensStats imu_stats_;
  std::optional<sensors::LinkTrackStats> uwb_stats_;
  SerialClockStats imu_clock_, uwb_clock_;

  io::ImuSample imu_;
  io::LidarFrame lidar_;
  io::UwbRange uwb_;
  std::vector<std::thread> threads_;
};

}  // namespace colrio::robot
