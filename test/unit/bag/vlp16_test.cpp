// VLP-16 packets and scan assembly (core/bag/vlp16.hpp) and velodyne_msgs/VelodyneScan decoding.
// The reference: a real VLP-16 bag recorded as VelodyneScan packets (dual return) and the cloud
// tier4/nebula decoded from it (shared/data/rosbag2/, README there), read through open_bag and
// compared point by point. Then packets built here byte by byte from the packet layout.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/messages.hpp"
#include "colrio/bag/vlp16.hpp"
#include "colrio/io/pcd_fields.hpp"

namespace colrio::bag {
namespace {

using Bytes = std::vector<std::uint8_t>;
using Packet = std::array<std::uint8_t, kVlp16PacketBytes>;

const std::string kBag = COLRIO_SHARED_DATA "/rosbag2/vlp16_scan_bag";
const std::string kReference = COLRIO_SHARED_DATA "/rosbag2/vlp16_decoded_reference.pcd";
constexpr double kSequenceS = 55.296e-6, kLaserS = 2.304e-6, kPi = 3.14159265358979323846;

// ---- The reference bag.

struct RecordedScan {
  std::int64_t receive_time_ns = 0;
  VelodyneScan message;
};

const std::vector<RecordedScan>& recorded() {
  static const std::vector<RecordedScan> messages = [] {
    std::vector<RecordedScan> out;
    const auto reader = open_bag(kBag);
    BagMessage m;
    while (reader->next(m)) {
      const TopicInfo& topic = reader->topics()[m.topic];
      if (topic.type != "velodyne_msgs/msg/VelodyneScan") continue;
      out.push_back({m.receive_time_ns,
                     decode_velodyne_scan(topic.serialization, m.data.data(), m.data.size())});
    }
    return out;
  }();
  return messages;
}

// What nebula's test was configured with: min_range 0.3 m, max_range 300 m, cloud angles 0..359.
Vlp16Options reference_options(Vlp16FiringModel model) {
  Vlp16Options o;
  o.min_range_m = 0.3;
  o.max_range_m = 300.0;
  o.fov_start_deg = 0.0;
  o.fov_end_deg = 359.0;
  o.firing_model = model;
  return o;
}

struct Assembled {
  std::vector<Vlp16Scan> scans;
  Vlp16Stats stats;
};

Assembled assemble(const Vlp16Options& options) {
  Assembled out;
  Vlp16ScanAssembler assembler(options);
  for (const RecordedScan& r : recorded()) assembler.add(r.message, out.scans);
  assembler.finish(out.scans);
  out.stats = assembler.stats();
  return out;
}

// nebula's file is named after the receive time of the message during which the cloud was
// completed: 1673400472138016708, the 4th message. The scan that ends at a cut in one of its
// packets.
const Vlp16Scan& reference_scan(const Assembled& a) {
  const auto& packets = recorded().at(3).message.packets;
  const Vlp16Scan* found = nullptr;
  for (const Vlp16Scan& scan : a.scans) {
    const std::int64_t end = scan.packets.back().stamp_ns;
    const bool in_4th = std::any_of(packets.begin(), packets.end(),
                                    [&](const VelodyneScan::Packet& p) { return p.stamp_ns == end; });
    if (!scan.ends_at_cut || !in_4th) continue;
    if (found) throw std::runtime_error("two scans end in the 4th message");
    found = &scan;
  }
  if (!found) throw std::runtime_error("no scan ends in the 4th message");
  return *found;
}

// Its return_type values (nebula's ReturnType) in ours. Nebula calls the farther echo "first".
Vlp16ReturnType reference_type(double value) {
  switch (static_cast<int>(value)) {
    case 6: return Vlp16ReturnType::Identical;
    case 9: return Vlp16ReturnType::LastStrongest;   // FIRST_STRONGEST
    case 10: return Vlp16ReturnType::FirstStrongest;  // LAST_STRONGEST
    case 4: return Vlp16ReturnType::LastWeak;        // FIRST_WEAK
    case 5: return Vlp16ReturnType::FirstWeak;       // LAST_WEAK
    default: throw std::runtime_error("unexpected reference return_type " + std::to_string(value));
  }
}

TEST(Vlp16Reference, BagHoldsFourScansOfDualReturnPackets) {
  ASSERT_EQ(recorded().size(), 4u);
  EXPECT_EQ(recorded()[3].receive_time_ns, 1673400472138016708);
  const std::size_t counts[] = {151, 151, 151, 150};
  for (std::size_t i = 0; i < 4; ++i) {
    const VelodyneScan& m = recorded()[i].message;
    EXPECT_EQ(m.header.frame_id, "velodyne");
    ASSERT_EQ(m.packets.size(), counts[i]);
    EXPECT_EQ(m.header.stamp_ns, m.packets.front().stamp_ns);
    EXPECT_EQ(m.packets.front().data[1204], 0x39);  // dual return
    EXPECT_EQ(m.packets.front().data[1205], 0x22);  // VLP-16
  }
  EXPECT_EQ(recorded()[0].message.packets.front().stamp_ns, 1673400471737763166);
}

TEST(Vlp16Reference, NebulaFiringModelReproducesTheReferenceCloud) {
  const io::PcdFields ref = io::read_pcd_fields(kReference);
  const Assembled a = assemble(reference_options(Vlp16FiringModel::NebulaReference));
  const Vlp16Scan& scan = reference_scan(a);
  ASSERT_EQ(ref.points, 14831u);
  ASSERT_EQ(scan.cloud.size(), ref.points);
  EXPECT_TRUE(scan.starts_at_cut && scan.ends_at_cut);
  EXPECT_EQ(a.stats.packets, 603u);
  EXPECT_EQ(a.stats.lost + a.stats.reordered + a.stats.late + a.stats.duplicate + a.stats.gaps, 0u);
  const auto &x = ref.column("x"), &y = ref.column("y"), &z = ref.column("z");
  const auto &channel = ref.column("channel"), &time = ref.column("time_stamp");
  const auto &intensity = ref.column("intensity"), &type = ref.column("return_type");
  double max_error = 0, max_time_error = 0;
  for (std::size_t i = 0; i < ref.points; ++i) {
    ASSERT_EQ(scan.cloud.ring[i], channel[i]) << "point " << i;
    ASSERT_EQ(scan.cloud.intensity[i], intensity[i]) << "point " << i;
    ASSERT_EQ(scan.return_type[i], reference_type(type[i])) << "point " << i;
    const Eigen::Vector3d d = scan.cloud.xyz[i].cast<double>() - Eigen::Vector3d(x[i], y[i], z[i]);
    max_error = std::max(max_error, d.norm());
    // The reference's time_stamp: nanoseconds since the first firing of the point's packet.
    const double in_packet = scan.cloud.time[i] - scan.packets[scan.packet[i]].time_s;
    max_time_error = std::max(max_time_error, std::abs(in_packet - 1e-9 * time[i]));
  }
  EXPECT_LE(max_error, 1e-3);
  EXPECT_LE(max_time_error, 1e-6);
  std::printf("nebula model: %zu points, max error %.3g m, max time error %.3g s\n",
              scan.cloud.size(), max_error, max_time_error);
}

// Block, sequence and laser of a point from its slot.
struct Firing {
  int block, sequence, laser;
};
Firing firing_of(std::uint16_t slot) { return {slot / 32, slot / 16 % 2, slot % 16}; }

// The largest azimuth step from one dual-return pair to the next in the bag, plus the 0.01 deg
// an azimuth is rounded to.
long max_pair_step_cdeg() {
  long step = 0;
  for (const RecordedScan& r : recorded()) {
    for (const VelodyneScan::Packet& p : r.message.packets) {
      for (int b = 0; b + 2 < 12; b += 2) {
        const long from = p.data[100 * b + 2] | p.data[100 * b + 3] << 8;
        const long to = p.data[100 * (b + 2) + 2] | p.data[100 * (b + 2) + 3] << 8;
        step = std::max(step, (36000 + to - from) % 36000);
      }
    }
  }
  return step + 1;
}

// Which return a scan's point i is: its packet (by stamp) and its slot in it.
std::pair<std::int64_t, std::uint16_t> identity(const Vlp16Scan& scan, std::size_t i) {
  return {scan.packets[scan.packet[i]].stamp_ns, scan.slot[i]};
}

// Azimuth of a point, degrees in [0, 360), from its position (x toward 0, y toward 270).
double azimuth_deg(const Eigen::Vector3f& p) {
  const double a = std::atan2(-static_cast<double>(p.y()), p.x()) * 180 / kPi;
  return a < 0 ? a + 360 : a;
}

// The manual's model puts dual-return pairs at one azimuth and one time. Where the reference does
// too (even blocks 0..8), the points agree; elsewhere they differ by less than the rotation over
// one pair of firing sequences. Points are matched by packet and slot (the reference's order is
// the nebula model's, checked above), and those only one side has lie within that rotation of
// the field of view's end (359 deg) or of the cut (0 deg), where the two azimuths fall either side.
TEST(Vlp16Reference, ManualFiringModelAgreesWhereTheReferenceFollowsTheManual) {
  const io::PcdFields ref = io::read_pcd_fields(kReference);
  const Assembled nebula = assemble(reference_options(Vlp16FiringModel::NebulaReference));
  const Assembled manual = assemble(reference_options(Vlp16FiringModel::Manual));
  const Vlp16Scan &theirs_ids = reference_scan(nebula), &scan = reference_scan(manual);
  ASSERT_EQ(theirs_ids.cloud.size(), ref.points);
  std::map<std::pair<std::int64_t, std::uint16_t>, std::size_t> ours_by_id;
  for (std::size_t j = 0; j < scan.cloud.size(); ++j) ours_by_id[identity(scan, j)] = j;
  ASSERT_EQ(ours_by_id.size(), scan.cloud.size());

  const auto &x = ref.column("x"), &y = ref.column("y"), &z = ref.column("z");
  const auto& time = ref.column("time_stamp");
  const double pair_deg = max_pair_step_cdeg() * 0.01;
  const auto near_an_end = [&](double deg) {
    return std::abs(deg - 359.0) <= pair_deg || deg <= pair_deg || deg >= 360.0 - pair_deg;
  };
  double max_same = 0, max_other_deg = 0;
  std::size_t same = 0, matched = 0;
  for (std::size_t i = 0; i < ref.points; ++i) {
    const auto found = ours_by_id.find(identity(theirs_ids, i));
    if (found == ours_by_id.end()) {
      EXPECT_TRUE(near_an_end(azimuth_deg(theirs_ids.cloud.xyz[i]))) << "reference point " << i;
      continue;
    }
    const std::size_t j = found->second;
    ++matched;
    ASSERT_EQ(scan.cloud.ring[j], theirs_ids.cloud.ring[i]);
    const Firing f = firing_of(scan.slot[j]);
    // The reference's time_stamp is nebula's schedule for this slot; ours, the manual's.
    const double nebula_time = (2 * f.block + f.sequence) * kSequenceS + f.laser * kLaserS;
    ASSERT_NEAR(1e-9 * time[i], nebula_time, 1e-6) << "point " << i;
    const double manual_time = (f.block - f.block % 2 + f.sequence) * kSequenceS + f.laser * kLaserS;
    const double in_packet = scan.cloud.time[j] - scan.packets[scan.packet[j]].time_s;
    ASSERT_NEAR(in_packet, manual_time, 1e-6) << "point " << i;
    const Eigen::Vector3d ours = scan.cloud.xyz[j].cast<double>(), theirs(x[i], y[i], z[i]);
    if (f.block % 2 == 0 && f.block < 10) {
      max_same = std::max(max_same, (ours - theirs).norm());
      ++same;
    } else {
      const double angle = std::abs(std::remainder(
          azimuth_deg(scan.cloud.xyz[j]) - azimuth_deg(theirs_ids.cloud.xyz[i]), 360.0));
      max_other_deg = std::max(max_other_deg, angle);
      EXPECT_NEAR(ours.z(), theirs.z(), 1e-6);
    }
  }
  std::set<std::pair<std::int64_t, std::uint16_t>> reference_ids;
  for (std::size_t i = 0; i < ref.points; ++i) reference_ids.insert(identity(theirs_ids, i));
  for (const auto& [id, j] : ours_by_id) {
    if (reference_ids.count(id) == 0) {
      EXPECT_TRUE(near_an_end(azimuth_deg(scan.cloud.xyz[j]))) << "our point " << j;
    }
  }
  EXPECT_GT(same, ref.points * 3 / 4);
  EXPECT_GT(matched, ref.points - 50);
  EXPECT_LE(max_same, 1e-3);
  EXPECT_LE(max_other_deg, pair_deg);
  std::printf("manual model: %zu points, %zu matched of %zu; %zu as the reference (max %.3g m); "
              "the others within %.3f deg (one pair: %.3f deg)\n",
              scan.cloud.size(), matched, ref.points, same, max_same, max_other_deg, pair_deg);
}

// ---- Packets built here.

// A packet whose block b starts at azimuth0 + step * (b / width) (width 2 in dual mode), with
// distance(b, slot) raw (2 mm) and intensity (b * 32 + slot) % 251.
Packet make_packet(int azimuth0, int step, std::uint8_t mode, std::uint32_t device_us,
                   const std::function<std::uint16_t(int, int)>& distance) {
  Packet p{};
  const int width = mode == 0x39 ? 2 : 1;
  for (int b = 0; b < 12; ++b) {
    std::uint8_t* block = p.data() + 100 * b;
    block[0] = 0xFF;
    block[1] = 0xEE;
    const int azimuth = (azimuth0 + step * (b / width)) % 36000;
    block[2] = static_cast<std::uint8_t>(azimuth & 0xFF);
    block[3] = static_cast<std::uint8_t>(azimuth >> 8);
    for (int slot = 0; slot < 32; ++slot) {
      const std::uint16_t d = distance(b, slot);
      block[4 + 3 * slot] = static_cast<std::uint8_t>(d & 0xFF);
      block[5 + 3 * slot] = static_cast<std::uint8_t>(d >> 8);
      block[6 + 3 * slot] = static_cast<std::uint8_t>((b * 32 + slot) % 251);
    }
  }
  for (int k = 0; k < 4; ++k) p[1200 + k] = static_cast<std::uint8_t>(device_us >> (8 * k));
  p[1204] = mode;
  p[1205] = 0x22;
  return p;
}

std::uint16_t everywhere_5m(int, int) { return 2500; }
constexpr double kSinglePeriodUs = 24 * 55.296;  // one single-return packet

std::vector<Vlp16Point> decode(const Packet& p, const Vlp16Options& options = {}) {
  std::vector<Vlp16Point> out;
  decode_vlp16_packet(p.data(), p.size(), options, out);
  return out;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const MessageError& e) {
    return e.what();
  }
  return "(no MessageError)";
}

TEST(Vlp16Packet, RefusesWrongSizeBadFlagModeProductAndAzimuth) {
  const Packet good = make_packet(0, 40, 0x37, 0, everywhere_5m);
  EXPECT_NO_THROW(check_vlp16_packet(good.data(), good.size()));
  for (std::size_t size : {std::size_t{0}, std::size_t{1205}, std::size_t{1207}}) {
    Bytes bytes(size + 1);
    EXPECT_NE(error_of([&] { check_vlp16_packet(bytes.data(), size); }).find("must be 1206"),
              std::string::npos);
  }
  Packet p = good;
  p[500] = 0xDD;  // block 5's flag
  EXPECT_NE(error_of([&] { decode(p); }).find("block 5 starts with 0xddee"), std::string::npos);
  p = good;
  p[1204] = 0x3a;
  EXPECT_NE(error_of([&] { decode(p); }).find("return mode 0x3a"), std::string::npos);
  p = good;
  p[1205] = 0x24;  // Puck Hi-Res: other elevations
  EXPECT_NE(error_of([&] { decode(p); }).find("product id 0x24"), std::string::npos);
  p = good;
  p[302] = 0x40, p[303] = 0x9c;  // block 3 at 40000
  EXPECT_NE(error_of([&] { decode(p); }).find("block 3 azimuth 40000"), std::string::npos);
}

TEST(Vlp16Packet, SingleReturnGeometryTimesAndInterpolation) {
  // Only block 3, sequence 1, laser 5 (elevation 5 deg) and block 11, sequence 1, laser 15 return.
  const auto distance = [](int b, int slot) -> std::uint16_t {
    return (b == 3 && slot == 21) || (b == 11 && slot == 31) ? 5000 : 0;
  };
  const Packet p = make_packet(9000, 40, 0x38, 0, distance);
  const std::vector<Vlp16Point> points = decode(p);
  ASSERT_EQ(points.size(), 2u);
  const Vlp16Point& a = points[0];
  const double fire_us = 55.296 + 5 * 2.304;
  const long azimuth = std::lround(9120 + 40 * fire_us / 110.592);  // block 3 at 9120
  EXPECT_EQ(a.azimuth_cdeg, azimuth);
  EXPECT_EQ(a.slot, 3 * 32 + 21);
  EXPECT_EQ(a.ring, 8 + 2);  // laser 5: the third beam above the horizon
  EXPECT_EQ(a.intensity, (3 * 32 + 21) % 251);
  EXPECT_EQ(a.return_type, Vlp16ReturnType::Last);
  EXPECT_FLOAT_EQ(a.distance_m, 10.0f);
  EXPECT_NEAR(a.time_s, (7 * 55.296 + 5 * 2.304) * 1e-6, 1e-9);
  const double az = azimuth * 0.01 * kPi / 180, el = 5 * kPi / 180;
  EXPECT_NEAR(a.xyz.x(), 10 * std::cos(el) * std::cos(az), 1e-5);
  EXPECT_NEAR(a.xyz.y(), -10 * std::cos(el) * std::sin(az), 1e-5);
  EXPECT_NEAR(a.xyz.z(), 10 * std::sin(el), 1e-5);
  // The last block extrapolates with the step before it.
  const double last_us = 55.296 + 15 * 2.304;
  EXPECT_EQ(points[1].azimuth_cdeg, std::lround(9000 + 11 * 40 + 40 * last_us / 110.592));
  EXPECT_EQ(points[1].ring, 15);
  // Range limits, strict at both ends.
  Vlp16Options limits;
  limits.min_range_m = 10.0;
  EXPECT_TRUE(decode(p, limits).empty());
  limits.min_range_m = 9.99;
  limits.max_range_m = 10.0;
  EXPECT_TRUE(decode(p, limits).empty());
}

TEST(Vlp16Packet, VerticalOffsetsRaiseEachLasersPoints) {
  const Packet packet = make_packet(1000, 20, 0x37, 0, everywhere_5m);
  Vlp16Options options;
  for (int l = 0; l < 16; ++l) options.vertical_offset_m[static_cast<std::size_t>(l)] = 0.001f * static_cast<float>(l);
  const std::vector<Vlp16Point> plain = decode(packet), raised = decode(packet, options);
  ASSERT_EQ(plain.size(), 384u);
  ASSERT_EQ(raised.size(), plain.size());
  for (std::size_t i = 0; i < plain.size(); ++i) {
    const int laser = plain[i].slot % 16;
    EXPECT_NEAR(raised[i].xyz.z() - plain[i].xyz.z(), 0.001 * laser, 1e-6) << i;  // float z near 1 m
    EXPECT_EQ(raised[i].xyz.x(), plain[i].xyz.x());
    EXPECT_EQ(raised[i].xyz.y(), plain[i].xyz.y());
  }
  options.vertical_offset_m[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(Vlp16ScanAssembler{options}, std::invalid_argument);
}

TEST(Vlp16Packet, DualReturnPairsShareAzimuthAndTime) {
  // Pair 1 (blocks 2, 3): slot 0 the same echo twice, slot 1 two echoes (the nearer weaker:
  // intensities are 65 and 97), slot 2 only in the second block.
  const auto distance = [](int b, int slot) -> std::uint16_t {
    if (b == 2) return slot == 0 ? 1000 : slot == 1 ? 1500 : 0;
    if (b == 3) return slot == 0 ? 1000 : slot == 1 ? 3000 : slot == 2 ? 700 : 0;
    return 0;
  };
  const Packet p = make_packet(100, 40, 0x39, 0, distance);
  const std::vector<Vlp16Point> points = decode(p);
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(points[0].slot, 2 * 32 + 0);
  EXPECT_EQ(points[0].return_type, Vlp16ReturnType::Identical);
  EXPECT_EQ(points[1].slot, 2 * 32 + 1);
  EXPECT_EQ(points[1].return_type, Vlp16ReturnType::FirstWeak);
  EXPECT_EQ(points[2].slot, 3 * 32 + 1);
  EXPECT_EQ(points[2].return_type, Vlp16ReturnType::LastStrongest);
  EXPECT_EQ(points[3].slot, 3 * 32 + 2);
  EXPECT_EQ(points[3].return_type, Vlp16ReturnType::Identical);
  // Both echoes of slot 1: one firing, one azimuth, one time (sequence 2 of the packet).
  EXPECT_EQ(points[1].azimuth_cdeg, points[2].azimuth_cdeg);
  EXPECT_EQ(points[1].time_s, points[2].time_s);
  EXPECT_NEAR(points[1].time_s, (2 * 55.296 + 2.304) * 1e-6, 1e-9);
  EXPECT_EQ(points[1].azimuth_cdeg, std::lround(140 + 40 * 2.304 / 110.592));
  // The nebula model: the single-return schedule, the odd block at the next pair's azimuth.
  Vlp16Options nebula;
  nebula.firing_model = Vlp16FiringModel::NebulaReference;
  const std::vector<Vlp16Point> theirs = decode(p, nebula);
  ASSERT_EQ(theirs.size(), 4u);
  EXPECT_NEAR(theirs[2].time_s, (6 * 55.296 + 2.304) * 1e-6, 1e-9);
  EXPECT_EQ(theirs[2].azimuth_cdeg, 180);
}

// ---- Scans.

struct Stream {
  Vlp16ScanAssembler assembler;
  std::vector<Vlp16Scan> scans;
  explicit Stream(Vlp16Options o = {}) : assembler(o) {}
  void add(const Packet& p, std::int64_t stamp_ns = 0) {
    assembler.add_packet(p.data(), p.size(), stamp_ns, scans);
  }
};

// Single-return packets 0..n-1 one after the other: 480 cdeg a packet (12 blocks of 40).
Packet nth_packet(int n, int start_cdeg = 0) {
  return make_packet((start_cdeg + 480 * n) % 36000, 40, 0x37,
                     static_cast<std::uint32_t>(std::lround(n * kSinglePeriodUs)), everywhere_5m);
}

TEST(Vlp16Scan, CutsInTheMiddleOfAPacket) {
  Stream s;
  // Starts at 350 deg, 4.8 deg a packet: packet 2 crosses 0 after its first block.
  for (int n = 0; n < 4; ++n) s.add(nth_packet(n, 35000), 1000 + n);
  EXPECT_TRUE(s.scans.empty());  // all held for reordering
  s.assembler.finish(s.scans);
  ASSERT_EQ(s.scans.size(), 2u);
  const Vlp16Scan &first = s.scans[0], &second = s.scans[1];
  EXPECT_FALSE(first.starts_at_cut);
  EXPECT_TRUE(first.ends_at_cut);
  EXPECT_TRUE(second.starts_at_cut);
  EXPECT_FALSE(second.ends_at_cut);
  EXPECT_EQ(first.cloud.size() + second.cloud.size(), 4u * 384);
  // Packet 2 is split: its first points end the first scan, the rest start the second.
  EXPECT_EQ(first.packets.size(), 3u);
  EXPECT_EQ(second.packets.front().device_time_us, first.packets.back().device_time_us);
  for (const Eigen::Vector3f& q : first.cloud.xyz) EXPECT_GT(q.y(), 0.0f);  // 350..360: left
  for (const Eigen::Vector3f& q : second.cloud.xyz) EXPECT_LE(q.y(), 0.0f);  // 0..10: right
  // The second scan's clock starts at its first point; its stamp is that point's.
  EXPECT_EQ(second.cloud.time.front(), 0.0f);
  EXPECT_NEAR(second.packets.front().time_s,
              -1e-9 * static_cast<double>(second.stamp_ns - second.packets.front().stamp_ns), 1e-9);
  EXPECT_GT(second.stamp_ns, second.packets.front().stamp_ns);
  EXPECT_TRUE(std::is_sorted(second.cloud.time.begin(), second.cloud.time.end()));
  EXPECT_EQ(s.assembler.stats().scans, 2u);
}

TEST(Vlp16Scan, CountsADroppedPacketAndKeepsDeviceTime) {
  Stream s;
  for (int n : {0, 1, 3, 4}) s.add(nth_packet(n));
  s.assembler.finish(s.scans);
  ASSERT_EQ(s.scans.size(), 1u);
  EXPECT_EQ(s.assembler.stats().lost, 1u);
  EXPECT_EQ(s.assembler.stats().packets, 4u);
  const Vlp16Scan& scan = s.scans[0];
  ASSERT_EQ(scan.packets.size(), 4u);
  EXPECT_NEAR(scan.packets[2].time_s, 1e-6 * std::lround(3 * kSinglePeriodUs), 1e-9);
  EXPECT_NEAR(scan.cloud.time.back(), 1e-6 * std::lround(4 * kSinglePeriodUs) +
                                          (23 * 55.296 + 15 * 2.304) * 1e-6, 1e-7);
}

TEST(Vlp16Scan, PutsReorderedPacketsBackInPlace) {
  Stream s;
  for (int n : {0, 2, 1, 3, 5, 4}) s.add(nth_packet(n));
  s.assembler.finish(s.scans);
  EXPECT_EQ(s.assembler.stats().reordered, 2u);
  EXPECT_EQ(s.assembler.stats().lost, 0u);
  ASSERT_EQ(s.scans.size(), 1u);
  const Vlp16Scan& scan = s.scans[0];
  ASSERT_EQ(scan.packets.size(), 6u);
  for (std::size_t k = 1; k < scan.packets.size(); ++k) {
    EXPECT_GT(scan.packets[k].device_time_us, scan.packets[k - 1].device_time_us);
  }
  EXPECT_TRUE(std::is_sorted(scan.cloud.time.begin(), scan.cloud.time.end()));
}

TEST(Vlp16Scan, LateAndDuplicatePacketsAreCountedAndLeftOut) {
  Vlp16Options o;
  o.reorder_window = 1;
  Stream s(o);
  for (int n : {0, 1, 2, 3}) s.add(nth_packet(n));
  s.add(nth_packet(1));  // released already: late
  s.add(nth_packet(2));  // released already, same device time as the last released: duplicate
  s.add(nth_packet(3));  // still held: duplicate
  s.assembler.finish(s.scans);
  EXPECT_EQ(s.assembler.stats().late, 1u);
  EXPECT_EQ(s.assembler.stats().duplicate, 2u);
  EXPECT_EQ(s.assembler.stats().packets, 4u);
  ASSERT_EQ(s.scans.size(), 1u);
  EXPECT_EQ(s.scans[0].cloud.size(), 4u * 384);
}

TEST(Vlp16Scan, DeviceClockWrapsAtTheHour) {
  Stream s;
  const std::uint32_t hour = 3600000000u;
  for (int n = 0; n < 3; ++n) {
    const auto t = static_cast<std::uint32_t>((hour - 2000 + std::lround(n * kSinglePeriodUs)) % hour);
    s.add(make_packet(480 * n, 40, 0x37, t, everywhere_5m));
  }
  s.assembler.finish(s.scans);
  EXPECT_EQ(s.assembler.stats().lost + s.assembler.stats().late + s.assembler.stats().gaps, 0u);
  ASSERT_EQ(s.scans.size(), 1u);
  EXPECT_LT(s.scans[0].packets[2].device_time_us, 1000u);
  EXPECT_NEAR(s.scans[0].packets[2].time_s, 1e-6 * std::lround(2 * kSinglePeriodUs), 1e-9);
}

TEST(Vlp16Scan, ALongGapEndsTheScan) {
  Stream s;
  s.add(nth_packet(0));
  s.add(make_packet(480, 40, 0x37, 500000, everywhere_5m));  // 0.5 s later
  s.assembler.finish(s.scans);
  ASSERT_EQ(s.scans.size(), 2u);
  EXPECT_FALSE(s.scans[0].ends_at_cut);
  EXPECT_FALSE(s.scans[1].starts_at_cut);
  EXPECT_EQ(s.assembler.stats().gaps, 1u);
  EXPECT_EQ(s.assembler.stats().lost, 0u);
}

TEST(Vlp16Scan, ABadPacketThrowsAndChangesNothing) {
  Stream s;
  s.add(nth_packet(0));
  Packet bad = nth_packet(1);
  bad[1100] = 0;  // block 11's flag
  EXPECT_THROW(s.add(bad), MessageError);
  s.add(nth_packet(1));
  s.assembler.finish(s.scans);
  EXPECT_EQ(s.assembler.stats().packets, 2u);
  EXPECT_EQ(s.assembler.stats().lost, 0u);
  ASSERT_EQ(s.scans.size(), 1u);
  EXPECT_EQ(s.scans[0].cloud.size(), 2u * 384);
  // Inside a VelodyneScan the error names the packet.
  VelodyneScan message;
  message.packets.resize(2);
  message.packets[0].data = nth_packet(2);
  message.packets[1].data = bad;
  EXPECT_NE(error_of([&] { s.assembler.add(message, s.scans); }).find("VelodyneScan packet 1: "),
            std::string::npos);
}

TEST(Vlp16Scan, FieldOfViewWrapsThroughZero) {
  Vlp16Options o;
  o.fov_start_deg = 355.0;
  o.fov_end_deg = 5.0;
  Stream s(o);
  for (int n = 0; n < 75; ++n) s.add(nth_packet(n));  // one turn: 75 packets of 4.8 deg
  s.assembler.finish(s.scans);
  std::size_t points = 0;
  for (const Vlp16Scan& scan : s.scans) {
    for (const Eigen::Vector3f& q : scan.cloud.xyz) {
      EXPECT_GT(q.x(), 4.8f * std::cos(5.1f * static_cast<float>(kPi) / 180));
    }
    points += scan.cloud.size();
  }
  EXPECT_GT(points, 0u);
  EXPECT_LT(points, 75u * 384 / 30);
  EXPECT_THROW(Vlp16ScanAssembler(Vlp16Options{-1.0}), std::invalid_argument);
}

// ---- velodyne_msgs/VelodyneScan bytes.

struct Writer {
  Bytes bytes;
  bool cdr;
  std::size_t origin;  // CDR aligns from the end of the encapsulation header
  explicit Writer(bool c) : bytes(c ? Bytes{0x00, 0x01, 0x00, 0x00} : Bytes{}), cdr(c),
                            origin(bytes.size()) {}
  void align(std::size_t n) {
    while (cdr && (bytes.size() - origin) % n) bytes.push_back(0);
  }
  void u32(std::uint32_t v) {
    align(4);
    for (int k = 0; k < 4; ++k) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * k)));
  }
  void string(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size() + (cdr ? 1 : 0)));
    bytes.insert(bytes.end(), s.begin(), s.end());
    if (cdr) bytes.push_back(0);
  }
};

Bytes velodyne_scan_bytes(bool cdr, const std::vector<Packet>& packets) {
  Writer w(cdr);
  if (!cdr) w.u32(7);  // seq
  w.u32(1673400471), w.u32(737763166);
  w.string("velodyne");
  w.u32(static_cast<std::uint32_t>(packets.size()));
  for (std::size_t i = 0; i < packets.size(); ++i) {
    w.u32(1673400471), w.u32(static_cast<std::uint32_t>(1000 * i));
    w.bytes.insert(w.bytes.end(), packets[i].begin(), packets[i].end());
  }
  w.align(4);  // as Fast DDS pads the body
  return w.bytes;
}

TEST(VelodyneScanMessage, DecodesCdrAndRos1) {
  const std::vector<Packet> packets = {nth_packet(0), nth_packet(1)};
  for (bool cdr : {true, false}) {
    const Bytes bytes = velodyne_scan_bytes(cdr, packets);
    const VelodyneScan m = decode_velodyne_scan(cdr ? Serialization::Cdr : Serialization::Ros1,
                                                bytes.data(), bytes.size());
    EXPECT_EQ(m.header.stamp_ns, 1673400471737763166);
    EXPECT_EQ(m.header.frame_id, "velodyne");
    ASSERT_EQ(m.packets.size(), 2u);
    EXPECT_EQ(m.packets[1].stamp_ns, 1673400471000001000);
    EXPECT_EQ(m.packets[0].data, packets[0]);
    EXPECT_EQ(m.packets[1].data, packets[1]);
  }
}

// Every prefix shorter than the message's last field throws MessageError; the CDR padding after
// it (2 bytes here) may be missing.
TEST(VelodyneScanMessage, EveryTruncationThrowsMessageError) {
  const std::vector<Packet> packets = {nth_packet(0), nth_packet(1)};
  for (bool cdr : {true, false}) {
    const Serialization format = cdr ? Serialization::Cdr : Serialization::Ros1;
    const Bytes bytes = velodyne_scan_bytes(cdr, packets);
    const std::size_t content = bytes.size() - (cdr ? 2 : 0);
    for (std::size_t n = 0; n < content; ++n) {
      const Bytes prefix(bytes.begin(), bytes.begin() + static_cast<long>(n));
      EXPECT_THROW(decode_velodyne_scan(format, prefix.data(), prefix.size()), MessageError)
          << (cdr ? "CDR" : "ROS 1") << " prefix of " << n << " bytes";
    }
    for (std::size_t n = content; n <= bytes.size(); ++n) {
      EXPECT_NO_THROW(decode_velodyne_scan(format, bytes.data(), n)) << n;
    }
    Bytes longer = bytes;
    longer.insert(longer.end(), 4, 0);
    EXPECT_THROW(decode_velodyne_scan(format, longer.data(), longer.size()), MessageError);
  }
}

TEST(VelodyneScanMessage, RefusesCorruptCountsAndStamps) {
  Bytes bytes = velodyne_scan_bytes(true, {nth_packet(0)});
  Bytes huge = bytes;
  huge[4 + 24] = 0xFF, huge[4 + 27] = 0x7F;  // packet count 0x7F0000FF
  EXPECT_NE(error_of([&] { decode_velodyne_scan(Serialization::Cdr, huge.data(), huge.size()); })
                .find("does not fit"),
            std::string::npos);
  Bytes stamp = bytes;
  stamp[4 + 28 + 7] = 0xFF;  // packet 0 nanoseconds above 1e9
  EXPECT_NE(error_of([&] { decode_velodyne_scan(Serialization::Cdr, stamp.data(), stamp.size()); })
                .find("packet 0: stamp has"),
            std::string::npos);
}

TEST(VelodyneScanMessage, RecordedBlobTruncatedAnywhereThrows) {
  const auto reader = open_bag(kBag);
  BagMessage m;
  ASSERT_TRUE(reader->next(m));
  const std::size_t content = m.data.size() - 2;  // 151 packets end 2 bytes before the padding
  for (std::size_t n = 0; n < content; n += 97) {
    EXPECT_THROW(decode_velodyne_scan(Serialization::Cdr, m.data.data(), n), MessageError) << n;
  }
  EXPECT_THROW(decode_velodyne_scan(Serialization::Cdr, m.data.data(), content - 1), MessageError);
  EXPECT_EQ(decode_velodyne_scan(Serialization::Cdr, m.data.data(), content).packets.size(), 151u);
}

// ---- The PCD field reader the reference comparison uses (core/io/pcd_fields.hpp).

TEST(PcdFields, ReadsAsciiAndRefusesShortBinary) {
  const std::string path = testing::TempDir() + "vlp16_test_fields.pcd";
  const std::string header =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x rgb n\nSIZE 4 1 2\nTYPE F U I\nCOUNT 1 2 1\n"
      "WIDTH 2\nHEIGHT 1\nPOINTS 2\n";
  {
    std::ofstream out(path);
    out << header << "DATA ascii\n1.5 3 4 -7\n\nnan 0 255 12\n";
  }
  const io::PcdFields f = io::read_pcd_fields(path);
  ASSERT_EQ(f.points, 2u);
  EXPECT_EQ(f.names, (std::vector<std::string>{"x", "rgb_0", "rgb_1", "n"}));
  EXPECT_EQ(f.column("x")[0], 1.5);
  EXPECT_TRUE(std::isnan(f.column("x")[1]));
  EXPECT_EQ(f.column("rgb_1")[1], 255);
  EXPECT_EQ(f.column("n")[0], -7);
  EXPECT_THROW(f.column("time"), std::runtime_error);
  {
    std::ofstream out(path, std::ios::binary);
    out << header << "DATA binary\n" << std::string(2 * 8 - 1, '\0');  // one byte short
  }
  EXPECT_THROW(io::read_pcd_fields(path), std::runtime_error);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace colrio::bag
