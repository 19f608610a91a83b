#include "colrio/bag/vlp16.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <stdexcept>
#include <string>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {
namespace {

constexpr int kBlocks = 12, kBlockBytes = 100, kLasers = 16, kSequences = 2;
constexpr std::size_t kDeviceTimeOffset = 1200, kReturnModeOffset = 1204, kProductOffset = 1205;
constexpr std::uint8_t kProductVlp16 = 0x22;
constexpr long kFullTurnCdeg = 36000;
constexpr std::int64_t kHourUs = 3600LL * 1000000LL;
// Firing schedule, microseconds (manual: a laser every 2.304 us, a sequence every 55.296 us).
constexpr float kLaserUs = 2.304f, kSequenceUs = 55.296f, kBlockUs = 110.592f;
constexpr double kLaserS = 2.304e-6, kSequenceS = 55.296e-6;
constexpr float kDistanceStepM = 0.002f;
constexpr double kPi = 3.14159265358979323846;

std::uint16_t u16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | p[1] << 8); }
std::uint32_t u32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}
const std::uint8_t* block_at(const std::uint8_t* packet, int block) {
  return packet + block * kBlockBytes;
}
std::uint16_t block_azimuth(const std::uint8_t* packet, int block) {
  return u16(block_at(packet, block) + 2);
}
// Return `slot` (sequence * 16 + laser) of a block: {uint16 distance, uint8 intensity}.
const std::uint8_t* return_at(const std::uint8_t* packet, int block, int slot) {
  return block_at(packet, block) + 4 + 3 * slot;
}

struct Tables {
  std::array<float, kFullTurnCdeg> sin_azimuth{}, cos_azimuth{};
  std::array<float, kLasers> sin_elevation{}, cos_elevation{};
  std::array<std::uint8_t, kLasers> ring{};
};

// Laser l points at -15, 1, -13, 3, ... 15 degrees: odd lasers l deg, even ones l - 15 deg.
const Tables& tables() {
  static const Tables t = [] {
    Tables t;
    for (long i = 0; i < kFullTurnCdeg; ++i) {
      const auto rad = static_cast<float>(0.01 * static_cast<double>(i) * kPi / 180.0);
      t.sin_azimuth[i] = std::sin(rad);
      t.cos_azimuth[i] = std::cos(rad);
    }
    for (int l = 0; l < kLasers; ++l) {
      const int elevation_deg = l % 2 ? l : l - 15;
      const auto rad = static_cast<float>(elevation_deg * kPi / 180.0);
      t.sin_elevation[l] = std::sin(rad);
      t.cos_elevation[l] = std::cos(rad);
      t.ring[l] = static_cast<std::uint8_t>(l % 2 ? kLasers / 2 + l / 2 : l / 2);
    }
    return t;
  }();
  return t;
}

std::string hex(unsigned value, int digits) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%0*x", digits, value);
  return text;
}

long turn_diff(long to, long from) { return (kFullTurnCdeg + to - from) % kFullTurnCdeg; }

// Each block's starting azimuth and its advance over one block duration (110.592 us), 0.01 deg.
struct BlockAzimuths {
  std::array<float, kBlocks> base{}, step{};
};

BlockAzimuths manual_azimuths(const std::uint8_t* packet, bool dual) {
  BlockAzimuths a;
  const int width = dual ? 2 : 1;  // blocks per firing
  for (int b = 0; b < kBlocks; ++b) {
    const int first = b - b % width;  // the firing's first block
    const long azimuth = block_azimuth(packet, first);
    const long step = first + width < kBlocks
                          ? turn_diff(block_azimuth(packet, first + width), azimuth)
                          : turn_diff(azimuth, block_azimuth(packet, first - width));
    a.base[b] = static_cast<float>(azimuth);
    a.step[b] = static_cast<float>(step);
  }
  return a;
}

// tier4/nebula's Vlp16Decoder: block b > 0 starts at the azimuth of block b - 1 + width (the last
// one read ahead, never past 11) and steps toward block b + width; the block whose look-ahead
// would run off the packet does not step, and in dual mode the last block repeats the step of
// the last block that looked ahead.
BlockAzimuths nebula_azimuths(const std::uint8_t* packet, bool dual) {
  BlockAzimuths a;
  const int width = dual ? 2 : 1;
  long last_step = 0;
  for (int b = 0; b < kBlocks; ++b) {
    const long azimuth = block_azimuth(packet, b == 0 ? 0 : std::min(b - 1 + width, kBlocks - 1));
    long step = 0;
    if (b < kBlocks - width) {
      step = last_step = turn_diff(block_azimuth(packet, b + width), azimuth);
    } else if (b != kBlocks - 1 - (dual ? 1 : 0)) {
      step = last_step;
    }
    a.base[b] = static_cast<float>(azimuth);
    a.step[b] = static_cast<float>(step);
  }
  return a;
}

// Seconds from the packet's first firing to sequence `seq`, laser `laser` of block `b`.
float firing_time_s(Vlp16FiringModel model, bool dual, int b, int seq, int laser) {
  const int sequence = model == Vlp16FiringModel::Manual && dual ? b - b % 2 + seq : 2 * b + seq;
  return static_cast<float>(kSequenceS * sequence + kLaserS * laser);
}

// The block's azimuth advanced by the firing's time in the block, rounded to 0.01 deg. In float,
// in this order, so that halfway cases round as the reference's decoder rounds them.
std::uint16_t firing_azimuth(float base, float step, int seq, int laser) {
  float azimuth = base + step * (static_cast<float>(laser) * kLaserUs +
                                 static_cast<float>(seq) * kSequenceUs) / kBlockUs;
  if (azimuth < 0.0f) azimuth += static_cast<float>(kFullTurnCdeg);
  return static_cast<std::uint16_t>(std::lround(azimuth) % kFullTurnCdeg);
}

// Dual mode: which echo `mine` is, given the other block's return at the same slot.
Vlp16ReturnType dual_type(const std::uint8_t* mine, const std::uint8_t* other) {
  const std::uint16_t d = u16(mine), e = u16(other);
  if (e == 0 || e == d) return Vlp16ReturnType::Identical;
  const bool nearer = d < e;
  const bool stronger = mine[2] != other[2] ? mine[2] > other[2] : nearer;
  if (nearer) return stronger ? Vlp16ReturnType::FirstStrongest : Vlp16ReturnType::FirstWeak;
  return stronger ? Vlp16ReturnType::LastStrongest : Vlp16ReturnType::LastWeak;
}

void decode_block(const std::uint8_t* packet, int b, const BlockAzimuths& azimuths,
                  const Vlp16Options& options, Vlp16ReturnMode mode, std::vector<Vlp16Point>& out) {
  const Tables& t = tables();
  const bool dual = mode == Vlp16ReturnMode::Dual;
  for (int seq = 0; seq < kSequences; ++seq) {
    for (int laser = 0; laser < kLasers; ++laser) {
      const int slot = seq * kLasers + laser;
      const std::uint8_t* ret = return_at(packet, b, slot);
      const std::uint16_t raw = u16(ret);
      if (raw == 0) continue;  // no return
      const std::uint8_t* other = dual ? return_at(packet, b ^ 1, slot) : nullptr;
      if (dual && b % 2 == 1 && u16(other) == raw) continue;  // the first block's echo again
      const float distance = static_cast<float>(raw) * kDistanceStepM;
      if (!(distance > options.min_range_m && distance < options.max_range_m)) continue;
      Vlp16Point p;
      p.azimuth_cdeg = firing_azimuth(azimuths.base[b], azimuths.step[b], seq, laser);
      const float xy = distance * t.cos_elevation[laser];
      p.xyz = {xy * t.cos_azimuth[p.azimuth_cdeg], -(xy * t.sin_azimuth[p.azimuth_cdeg]),
               distance * t.sin_elevation[laser] + options.vertical_offset_m[laser]};
      p.distance_m = distance;
      p.time_s = firing_time_s(options.firing_model, dual, b, seq, laser);
      p.slot = static_cast<std::uint16_t>(b * kSequences * kLasers + slot);
      p.ring = t.ring[laser];
      p.intensity = ret[2];
      p.return_type = dual ? dual_type(ret, other)
                           : mode == Vlp16ReturnMode::Last ? Vlp16ReturnType::Last
                                                           : Vlp16ReturnType::Strongest;
      out.push_back(p);
    }
  }
}

}  // namespace

Vlp16PacketInfo check_vlp16_packet(const std::uint8_t* data, std::size_t size) {
  if (size != kVlp16PacketBytes) {
    throw MessageError("VLP-16 packet of " + std::to_string(size) + " bytes (must be 1206)");
  }
  for (int b = 0; b < kBlocks; ++b) {
    const std::uint8_t* block = block_at(data, b);
    if (block[0] != 0xFF || block[1] != 0xEE) {
      throw MessageError("VLP-16 packet block " + std::to_string(b) + " starts with " +
                         hex(unsigned{block[0]} << 8 | block[1], 4) + ", not the flag 0xFFEE");
    }
    if (block_azimuth(data, b) >= kFullTurnCdeg) {
      throw MessageError("VLP-16 packet block " + std::to_string(b) + " azimuth " +
                         std::to_string(block_azimuth(data, b)) + " is not below 36000");
    }
  }
  const std::uint8_t mode = data[kReturnModeOffset], product = data[kProductOffset];
  if (product != kProductVlp16) {
    throw MessageError("packet product id " + hex(product, 2) +
                       " is not a VLP-16 (0x22); other Velodyne models have other beam layouts");
  }
  if (mode != 0x37 && mode != 0x38 && mode != 0x39) {
    throw MessageError("VLP-16 packet return mode " + hex(mode, 2) +
                       " is not 0x37 (strongest), 0x38 (last) or 0x39 (dual)");
  }
  Vlp16PacketInfo info;
  info.device_time_us = u32(data + kDeviceTimeOffset);
  if (info.device_time_us >= kHourUs) {
    throw MessageError("VLP-16 packet time " + std::to_string(info.device_time_us) +
                       " us is not within the hour");
  }
  info.return_mode = static_cast<Vlp16ReturnMode>(mode);
  return info;
}

Vlp16PacketInfo decode_vlp16_packet(const std::uint8_t* data, std::size_t size,
                                    const Vlp16Options& options, std::vector<Vlp16Point>& out) {
  const Vlp16PacketInfo info = check_vlp16_packet(data, size);
  const bool dual = info.return_mode == Vlp16ReturnMode::Dual;
  const BlockAzimuths azimuths = options.firing_model == Vlp16FiringModel::Manual
                                     ? manual_azimuths(data, dual)
                                     : nebula_azimuths(data, dual);
  for (int b = 0; b < kBlocks; ++b) decode_block(data, b, azimuths, options, info.return_mode, out);
  return info;
}

// ---- Scan assembly.

namespace {

// Device time (microseconds past the hour) placed on a continuous axis next to `near`, which is
// already on it: the hour wrap puts a packet 1 us after 3599999999 at 0.
std::int64_t unwrap_device_time(std::uint32_t device_us, std::int64_t near) {
  std::int64_t delta = (static_cast<std::int64_t>(device_us) - near) % kHourUs;
  if (delta < 0) delta += kHourUs;
  if (delta > kHourUs / 2) delta -= kHourUs;
  return near + delta;
}

double packet_period_us(Vlp16ReturnMode mode) {
  // 24 firing sequences a packet in single-return mode, 12 in dual.
  return (mode == Vlp16ReturnMode::Dual ? 12 : 24) * static_cast<double>(kSequenceUs);
}

void check_options(const Vlp16Options& o) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("Vlp16Options: " + what);
  };
  if (!(o.min_range_m >= 0.0) || !(o.max_range_m > o.min_range_m)) {
    bad("need 0 <= min_range_m < max_range_m");
  }
  if (!(o.fov_start_deg >= 0.0 && o.fov_start_deg <= 360.0 && o.fov_end_deg >= 0.0 &&
        o.fov_end_deg <= 360.0)) {
    bad("fov_start_deg and fov_end_deg must lie in [0, 360]");
  }
  if (!(o.cut_azimuth_deg >= 0.0 && o.cut_azimuth_deg < 360.0)) {
    bad("cut_azimuth_deg must lie in [0, 360)");
  }
  if (!(o.max_gap_s > 0.0)) bad("max_gap_s must be positive");
  if (o.reorder_window > 10000) bad("reorder_window above 10000 packets");
  for (const float offset : o.vertical_offset_m) {
    if (!(std::fabs(offset) < 1.0f)) bad("vertical_offset_m must be finite and within 1 m");
  }
}

}  // namespace

Vlp16ScanAssembler::Vlp16ScanAssembler(Vlp16Options options) : options_(options) {
  check_options(options_);
}

void Vlp16ScanAssembler::add_packet(const std::uint8_t* data, std::size_t size,
                                    std::int64_t stamp_ns, std::vector<Vlp16Scan>& done) {
  const Vlp16PacketInfo info = check_vlp16_packet(data, size);  // throws before any change
  std::int64_t device_us = received_any_
                               ? unwrap_device_time(info.device_time_us, last_received_us_)
                               : std::int64_t{info.device_time_us};
  if (released_any_ && device_us <= last_released_us_) {
    if (static_cast<double>(last_released_us_ - device_us) <= 1e6 * options_.max_gap_s) {
      ++(device_us == last_released_us_ ? stats_.duplicate : stats_.late);
      last_received_us_ = device_us;
      return;
    }
    // The device clock jumped back (a restart, a GPS sync): a new timeline from here.
    ++stats_.gaps;
    finish(done);
    device_us = info.device_time_us;
  }
  received_any_ = true;
  last_received_us_ = device_us;
  auto place = held_.end();
  while (place != held_.begin() && std::prev(place)->device_us >= device_us) --place;
  if (place != held_.end() && place->device_us == device_us) {
    ++stats_.duplicate;
    return;
  }
  if (place != held_.end()) ++stats_.reordered;
  Held& packet = *held_.insert(place, Held{});
  packet.device_us = device_us;
  packet.stamp_ns = stamp_ns;
  std::copy(data, data + kVlp16PacketBytes, packet.data.begin());
  while (held_.size() > options_.reorder_window) {
    release(held_.front(), done);
    held_.pop_front();
  }
}

void Vlp16ScanAssembler::add(const VelodyneScan& message, std::vector<Vlp16Scan>& done) {
  for (std::size_t i = 0; i < message.packets.size(); ++i) {
    const VelodyneScan::Packet& packet = message.packets[i];
    try {
      add_packet(packet.data.data(), packet.data.size(), packet.stamp_ns, done);
    } catch (const MessageError& e) {
      throw MessageError("VelodyneScan packet " + std::to_string(i) + ": " + e.what());
    }
  }
}

void Vlp16ScanAssembler::finish(std::vector<Vlp16Scan>& done) {
  for (const Held& packet : held_) release(packet, done);
  held_.clear();
  close_scan(false, done);
  received_any_ = released_any_ = false;
  last_phased_cdeg_ = -1;
  next_starts_at_cut_ = false;
}

void Vlp16ScanAssembler::count_lost(std::int64_t device_us, Vlp16ReturnMode mode) {
  const double gap_us = static_cast<double>(device_us - last_released_us_);
  const double period_us = packet_period_us(mode);
  if (gap_us > 1.5 * period_us) stats_.lost += std::llround(gap_us / period_us) - 1;
}

void Vlp16ScanAssembler::release(const Held& packet, std::vector<Vlp16Scan>& done) {
  const auto mode = static_cast<Vlp16ReturnMode>(packet.data[kReturnModeOffset]);
  if (released_any_) {
    if (static_cast<double>(packet.device_us - last_released_us_) > 1e6 * options_.max_gap_s) {
      ++stats_.gaps;  // a lost revolution or a clock jump: not counted as lost packets
      close_scan(false, done);
      last_phased_cdeg_ = -1;
      next_starts_at_cut_ = false;
    } else {
      count_lost(packet.device_us, mode);
    }
  }
  released_any_ = true;
  last_released_us_ = packet.device_us;
  points_.clear();
  decode_vlp16_packet(packet.data.data(), packet.data.size(), options_, points_);
  ++stats_.packets;
  for (const Vlp16Point& point : points_) append(point, packet, done);
}

bool Vlp16ScanAssembler::in_fov(std::uint16_t azimuth_cdeg) const {
  const double azimuth = 0.01 * azimuth_cdeg;
  if (options_.fov_start_deg <= options_.fov_end_deg) {
    return azimuth >= options_.fov_start_deg && azimuth <= options_.fov_end_deg;
  }
  return azimuth >= options_.fov_start_deg || azimuth <= options_.fov_end_deg;
}

void Vlp16ScanAssembler::append(const Vlp16Point& point, const Held& packet,
                                std::vector<Vlp16Scan>& done) {
  // A drop of more than half a turn from the previous return is the cut; smaller steps back are
  // dual-mode pairs restarting at their azimuth.
  const long cut_cdeg = std::lround(options_.cut_azimuth_deg * 100.0) % kFullTurnCdeg;
  const long phased = turn_diff(point.azimuth_cdeg, cut_cdeg);
  if (last_phased_cdeg_ >= 0 && phased + kFullTurnCdeg / 2 < last_phased_cdeg_) {
    close_scan(true, done);
    next_starts_at_cut_ = true;
  }
  last_phased_cdeg_ = phased;
  if (!in_fov(point.azimuth_cdeg)) return;

  if (scan_.cloud.empty()) {
    scan_.starts_at_cut = next_starts_at_cut_;
    scan_.stamp_ns = packet.stamp_ns + std::llround(1e9 * static_cast<double>(point.time_s));
    scan_first_packet_us_ = packet.device_us;
    scan_first_offset_s_ = point.time_s;
  }
  const double packet_time_s =
      1e-6 * static_cast<double>(packet.device_us - scan_first_packet_us_) - scan_first_offset_s_;
  if (scan_last_packet_us_ != packet.device_us) {
    const std::int64_t past_hour_us = (packet.device_us % kHourUs + kHourUs) % kHourUs;
    scan_.packets.push_back(
        {packet.stamp_ns, static_cast<std::uint32_t>(past_hour_us), packet_time_s});
    scan_last_packet_us_ = packet.device_us;
  }
  geometry::PointCloud& cloud = scan_.cloud;
  cloud.xyz.push_back(point.xyz);
  cloud.intensity.push_back(point.intensity);
  cloud.ring.push_back(point.ring);
  cloud.time.push_back(static_cast<float>(packet_time_s + point.time_s));
  scan_.return_type.push_back(point.return_type);
  scan_.packet.push_back(static_cast<std::uint32_t>(scan_.packets.size() - 1));
  scan_.slot.push_back(point.slot);
}

void Vlp16ScanAssembler::close_scan(bool at_cut, std::vector<Vlp16Scan>& done) {
  scan_last_packet_us_ = -1;
  if (scan_.cloud.empty()) {
    scan_ = Vlp16Scan{};
    return;
  }
  scan_.ends_at_cut = at_cut;
  done.push_back(std::move(scan_));
  scan_ = Vlp16Scan{};
  ++stats_.scans;
}

}  // namespace colrio::bag
