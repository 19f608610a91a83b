#include "live_sensors.hpp"

#include <chrono>
#include <cstdio>
#include <limits>

#include <spdlog/spdlog.h>

#include "sensors/linktrack_frame.hpp"
#include "sensors/sensor_uri.hpp"
#include "sensors/xsens_commands.hpp"
#include "sensors/xsens_mtdata2.hpp"

namespace colrio::robot {

namespace {
using namespace std::chrono_literals;
// Samples waiting for the odometry: 10 s of a 400 Hz IMU, or a stall of that length elsewhere.
// Beyond it new samples are dropped and counted: a robot whose odometry cannot keep up must say so.
constexpr std::size_t kMaxQueued = 4000;
constexpr std::size_t kReadBytes = 4096;

std::int64_t host_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

sensors::SerialPort open_serial(const std::string& text, const char* scheme, int default_baud) {
  const sensors::SensorUri uri = sensors::parse_sensor_uri(text, {"baud"});
  if (uri.scheme != scheme)
    throw sensors::SensorUriError("'" + text + "': expected " + scheme + "://DEVICE?baud=N");
  return sensors::SerialPort(sensors::serial_device_path(uri),
                             static_cast<int>(sensors::integer_param(uri, "baud", default_baud, 9600, 4000000)));
}

// The MTi's SampleTimeFine: 1e-4 s a count, wrapping at 2^32 (about 5 days). A 2 s window holds
// 200 to 800 samples of a 100 to 400 Hz IMU.
sensors::DeviceClockOptions xsens_clock() {
  sensors::DeviceClockOptions o;
  o.tick_ns = 100'000;
  o.wrap_ticks = 1ULL << 32;
  o.window_s = 2.0;
  return o;
}

// The LinkTrack's system_time: milliseconds, wrapping at 2^32 (about 50 days). Frames come at 10
// to 200 Hz: a 4 s window holds 40 of the slowest; 50 ppm of drift over it (0.2 ms) is below the
// count's own millisecond.
sensors::DeviceClockOptions linktrack_clock() {
  sensors::DeviceClockOptions o;
  o.tick_ns = 1'000'000;
  o.wrap_ticks = 1ULL << 32;
  o.window_s = 4.0;
  return o;
}

// A serial stream's stamps: the device clock's mapping of the sample's own time when it has one,
// else the read time; a stamp before the previous one is refused (none).
class SerialStamps {
 public:
  explicit SerialStamps(const sensors::DeviceClockOptions& options) : clock_(options) {}
  std::optional<std::int64_t> stamp(std::optional<std::uint64_t> device_ticks, std::int64_t read_ns) {
    std::int64_t t = read_ns;
    if (device_ticks) {
      t = clock_.map(*device_ticks, read_ns);
    } else {
      ++stats_.read_stamped;
    }
    if (t < last_ns_) {
      ++stats_.backwards;
      return std::nullopt;
    }
    last_ns_ = t;
    return t;
  }
  LiveSensorStream::SerialClockStats stats() const {
    LiveSensorStream::SerialClockStats s = stats_;
    s.clock = clock_.stats();
    return s;
  }

 private:
  sensors::DeviceClock clock_;
  LiveSensorStream::SerialClockStats stats_;
  std::int64_t last_ns_ = std::numeric_limits<std::int64_t>::min();
};

std::string clock_text(const std::string& device_time, const LiveSensorStream::SerialClockStats& s) {
  if (s.clock.samples == 0 && s.read_stamped == 0) return "clock: no samples yet";
  std::string text = "clock: ";
  if (s.clock.samples == 0) {
    text += "the read time (no " + device_time + ")";
  } else {
    char offset[48];
    std::snprintf(offset, sizeof offset, "%.6f", 1e-9 * static_cast<double>(s.clock.offset_ns));
    text += device_time + ", host - device " + offset + " s, " + (s.clock.settled ? "settled" : "settling") + ", " +
            std::to_string(s.clock.clock_steps) + " steps, " + std::to_string(s.clock.strays) + " strays";
    if (s.read_stamped > 0) text += ", " + std::to_string(s.read_stamped) + " at the read time (no " + device_time + ")";
  }
  if (s.backwards > 0) text += ", " + std::to_string(s.backwards) + " dropped going back in time";
  return text;
}
}  // namespace

LiveSensorStream::LiveSensorStream(const LiveSensorConfig& config, const bag::DatasetSetup& setup,
                                   const std::string& robot_name, std::function<bool()> stopped)
    : setup_(setup), robot_(setup_.robot(robot_name)), stopped_(std::move(stopped)) {
  if (config.lidar.empty() || config.imu.empty())
    throw std::runtime_error("live sensors need a LiDAR (--lidar) and an IMU (--imu)");
  sensors::Vlp16UdpOptions lidar = sensors::parse_vlp16_udp_uri(config.lidar);
  lidar.scan.min_range_m = robot_.info.lidar.min_range;
  lidar.scan.max_range_m = robot_.info.lidar.max_range;
  lidar.scan.vertical_offset_m = robot_.vlp16_vertical_offsets_m;
  lidar_source_ = std::make_unique<sensors::Vlp16UdpSource>(lidar);
  const sensors::XsensSource imu = sensors::parse_xsens_uri(config.imu);
  imu_port_ = std::make_unique<sensors::SerialPort>(imu.device, imu.baud);
  if (imu.configure_hz > 0) {
    sensors::configure_xsens(*imu_port_, imu_parser_, imu, imu_first_);
    imu_first_read_ns_ = host_now_ns();  // after the read: a later receive time only adds delay
    spdlog::info("robot {}: the MTi on {} streams PacketCounter, SampleTimeFine, Acceleration and RateOfTurn at {} Hz",
                 robot_.info.id, imu.device, imu.configure_hz);
  }
  if (!config.uwb.empty()) uwb_port_ = std::make_unique<sensors::SerialPort>(open_serial(config.uwb, "linktrack", 921600));
  threads_.emplace_back([this] { lidar_loop(); });
  threads_.emplace_back([this] { imu_loop(); });
  if (uwb_port_) threads_.emplace_back([this] { uwb_loop(); });
}

LiveSensorStream::~LiveSensorStream() {
  closing_ = true;
  for (auto& t : threads_) t.join();
}

void LiveSensorStream::push(Sample sample) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (queue_.size() >= kMaxQueued) {
      ++counters_.dropped;
      return;
    }
    queue_.push_back(std::move(sample));
  }
  ready_.notify_one();
}

void LiveSensorStream::driver_ended(const char* what, const std::string& why, bool essential) {
  spdlog::error("robot {}: {} gone: {}{}", robot_.info.id, what, why,
                essential ? "; the odometry stops when what it has is used" : "; no more ranges");
  if (essential) essential_gone_ = true;
  ready_.notify_one();
}

void LiveSensorStream::lidar_loop() {
  while (!closing_) {
    std::optional<bag::Vlp16Scan> scan;
    try {
      scan = lidar_source_->next_scan(100ms);
    } catch (const std::exception& e) {
      driver_ended("LiDAR", e.what(), true);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      lidar_stats_ = lidar_source_->stats();
    }
    if (!scan || !scan->starts_at_cut) continue;  // a partial first revolution is no sweep
    io::LidarFrame frame = bag::lidar_frame_from_scan(std::move(*scan), robot_);
    if (frame.cloud.empty()) continue;
    push(std::move(frame));
  }
}

void LiveSensorStream::imu_loop() {
  SerialStamps stamps(xsens_clock());
  bool warned_frame = false, warned_clock = false;
  std::vector<io::ImuSample> ready;
  const auto take = [&](const std::vector<sensors::XsensImuSample>& samples, std::int64_t read_ns) {
    ready.clear();
    for (const auto& s : samples) {
      // The body frame is the IMU's own (x, y, z): an MTi set to output NED or NWU axes would
      // turn it, so such samples are refused, loudly once.
      if (s.coordinates != sensors::XsensCoordinates::Enu) {
        if (!warned_frame) spdlog::error("robot {}: the MTi sends NED or NWU axes: set it to ENU", robot_.info.id);
        warned_frame = true;
        continue;
      }
      if (!s.sample_time_fine && !warned_clock) {
        spdlog::warn("robot {}: the MTi's messages carry no SampleTimeFine: IMU samples are stamped at the read time, "
                     "serial and USB latency included (add it to the MTi's output, or use xsens://...&configure=RATE)",
                     robot_.info.id);
        warned_clock = true;
      }
      const std::optional<std::int64_t> t = stamps.stamp(s.sample_time_fine, read_ns);
      if (!t) continue;
      io::ImuSample sample;
      sample.t = 1e-9 * static_cast<double>(*t);
      sample.accel = s.accel;
      sample.gyro = s.gyro;
      ready.push_back(sample);
    }
    {  // the counts first: whoever takes a sample then finds it counted
      std::lock_guard<std::mutex> lock(mutex_);
      counters_.imu += ready.size();
      imu_stats_ = imu_parser_.stats();
      imu_clock_ = stamps.stats();
    }
    for (const auto& sample : ready) push(sample);
  };
  take(imu_first_, imu_first_read_ns_);  // read while the MTi was being configured
  std::vector<std::uint8_t> buffer(kReadBytes);
  std::vector<sensors::XsensImuSample> samples;
  while (!closing_) {
    const sensors::ReadResult r = imu_port_->read_some(buffer.data(), buffer.size(), 100ms);
    if (r.status == sensors::ReadStatus::DeviceGone) return driver_ended("IMU", r.error, true);
    if (r.status != sensors::ReadStatus::Data) continue;
    const std::int64_t read_ns = host_now_ns();
    samples.clear();
    imu_parser_.feed(buffer.data(), r.bytes, samples);
    take(samples, read_ns);
  }
}

void LiveSensorStream::uwb_loop() {
  sensors::LinkTrackParser parser;
  std::vector<std::uint8_t> buffer(kReadBytes);
  std::vector<bag::LinktrackNodeframe2> frames;
  SerialStamps stamps(linktrack_clock());
  while (!closing_) {
    const sensors::ReadResult r = uwb_port_->read_some(buffer.data(), buffer.size(), 100ms);
    if (r.status == sensors::ReadStatus::DeviceGone) return driver_ended("UWB radio", r.error, false);
    if (r.status != sensors::ReadStatus::Data) continue;
    const std::int64_t read_ns = host_now_ns();
    frames.clear();
    parser.feed(buffer.data(), r.bytes, frames);
    std::deque<io::UwbRange> ranges;
    for (const auto& f : frames) {
      const std::optional<std::int64_t> t = stamps.stamp(f.system_time, read_ns);
      if (!t) continue;
      std::lock_guard<std::mutex> lock(mutex_);
      try {
        bag::add_robot_ranges(bag::range_frame_from_nodeframe2(f, *t), setup_, robot_, ranges, counters_);
      } catch (const std::exception&) {  // a negative distance: the frame is counted, not used
        ++counters_.ranges_invalid;
      }
    }
    {  // the counts first: whoever takes a range then finds it counted
      std::lock_guard<std::mutex> lock(mutex_);
      uwb_stats_ = parser.stats();
      uwb_clock_ = stamps.stats();
    }
    for (auto& range : ranges) push(range);
  }
}

bool LiveSensorStream::next(Event& event) {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (!queue_.empty()) break;
    if (stopped_() || essential_gone_) return false;
    ready_.wait_for(lock, 100ms);
  }
  Sample sample = std::move(queue_.front());
  queue_.pop_front();
  if (auto* imu = std::get_if<io::ImuSample>(&sample)) {
    imu_ = *imu;
    event = {Kind::Imu, imu_.t};
  } else if (auto* lidar = std::get_if<io::LidarFrame>(&sample)) {
    lidar_ = std::move(*lidar);
    ++counters_.sweeps;
    event = {Kind::Lidar, lidar_.end_time()};
  } else {
    uwb_ = std::get<io::UwbRange>(sample);
    event = {Kind::Uwb, uwb_.t};
  }
  return true;
}

LiveSensorStream::Counters LiveSensorStream::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

std::string LiveSensorStream::driver_report() const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto& l = lidar_stats_;
  std::string report = "LiDAR: " + std::to_string(l.data_packets) + " packets, " + std::to_string(l.scans.lost) +
                       " lost, " + std::to_string(l.scans.reordered) + " reordered, " + std::to_string(l.wrong_size) +
                       " of another size, " + std::to_string(l.decode_errors) + " undecodable, " +
                       std::to_string(l.kernel_drops) + " dropped by the kernel; IMU: " +
                       std::to_string(imu_stats_.samples) + " samples, " + std::to_string(imu_stats_.bytes_skipped) +
                       " bytes skipped, " + std::to_string(imu_stats_.bad_checksum) + " bad checksums, " +
                       std::to_string(imu_stats_.missing_imu) + " messages without acceleration and rate of turn, " +
                       clock_text("SampleTimeFine", imu_clock_);
  if (uwb_stats_)
    report += "; UWB: " + std::to_string(uwb_stats_->frames) + " frames, " + std::to_string(uwb_stats_->bytes_skipped) +
              " bytes skipped, " + std::to_string(uwb_stats_->bad_checksum) + " bad checksums, " +
              std::to_string(uwb_stats_->bad_length) + " bad lengths, " + clock_text("system_time", uwb_clock_);
  return report;
}

LiveSensorStream::SerialClockStats LiveSensorStream::imu_clock() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return imu_clock_;
}

LiveSensorStream::SerialClockStats LiveSensorStream::uwb_clock() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return uwb_clock_;
}

}  // namespace colrio::robot
