// colrio_bench vlp16: the VLP-16 packet decoder and scan assembly (core/bag/vlp16.hpp) on a bag
// of velodyne_msgs/VelodyneScan, checked point by point against a cloud another decoder made from
// the same packets (tier4/nebula's, ../shared/data/rosbag2/), and timed.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "bench_command.hpp"
#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/bag_reader.hpp"
#include "colrio/bag/messages.hpp"
#include "colrio/bag/vlp16.hpp"
#include "colrio/io/pcd_fields.hpp"

namespace {

using namespace colrio;
using namespace colrio::bench;  // Clock, ms_since, median

// Every VelodyneScan message of the bag's topic (the only such topic when `topic` is empty).
std::vector<bag::VelodyneScan> read_scans(const std::string& path, const std::string& topic) {
  const auto reader = bag::open_bag(path);
  const std::string type = "velodyne_msgs/msg/VelodyneScan";
  long index = topic.empty() ? -1 : reader->find_topic(topic);
  for (std::size_t t = 0; topic.empty() && t < reader->topics().size(); ++t) {
    if (reader->topics()[t].type == type) index = static_cast<long>(t);
  }
  if (index < 0 || reader->topics()[static_cast<std::size_t>(index)].type != type) {
    throw bag::BagError(path, "no " + type + " topic" + (topic.empty() ? "" : " '" + topic + "'"));
  }
  const bag::TopicInfo& info = reader->topics()[static_cast<std::size_t>(index)];
  reader->select({info.name});
  std::vector<bag::VelodyneScan> scans;
  bag::BagMessage m;
  while (reader->next(m)) {
    try {
      scans.push_back(bag::decode_velodyne_scan(info.serialization, m.data.data(), m.data.size()));
    } catch (const bag::MessageError& e) {
      throw bag::BagError(path, e.what(), info.name, m.index);
    }
  }
  return scans;
}

std::vector<bag::Vlp16Scan> assemble(const std::vector<bag::VelodyneScan>& messages,
                                     const bag::Vlp16Options& options, bag::Vlp16Stats* stats) {
  bag::Vlp16ScanAssembler assembler(options);
  std::vector<bag::Vlp16Scan> scans;
  for (const bag::VelodyneScan& m : messages) assembler.add(m, scans);
  assembler.finish(scans);
  if (stats) *stats = assembler.stats();
  return scans;
}

// The scan that ends at a cut in a packet of message `k` (nebula names its cloud after the message
// during which the cloud was completed).
const bag::Vlp16Scan& scan_ending_in(const std::vector<bag::Vlp16Scan>& scans,
                                     const bag::VelodyneScan& message, std::size_t k) {
  for (const bag::Vlp16Scan& scan : scans) {
    if (!scan.ends_at_cut) continue;
    for (const auto& p : message.packets) {
      if (p.stamp_ns == scan.packets.back().stamp_ns) return scan;
    }
  }
  throw std::runtime_error("no scan ends at a cut in message " + std::to_string(k));
}

using PointId = std::pair<std::int64_t, std::uint16_t>;  // packet stamp, slot
PointId identity(const bag::Vlp16Scan& scan, std::size_t i) {
  return {scan.packets[scan.packet[i]].stamp_ns, scan.slot[i]};
}

struct Comparison {
  std::size_t matched = 0, within_1mm = 0;
  double max_error_m = 0, max_time_error_s = 0;
};

// Reference point i is the return `ids` has at i (the reference decoder's order, which the
// NebulaReference model reproduces); it is compared with the same return in `scan`.
Comparison compare(const io::PcdFields& ref, const bag::Vlp16Scan& ids, const bag::Vlp16Scan& scan) {
  if (ids.cloud.size() != ref.points) {
    throw std::runtime_error("the nebula model's scan has " + std::to_string(ids.cloud.size()) +
                             " points, the reference " + std::to_string(ref.points) +
                             ": not the reference's scan or packets");
  }
  std::map<PointId, std::size_t> ours;
  for (std::size_t j = 0; j < scan.cloud.size(); ++j) ours[identity(scan, j)] = j;
  const auto &x = ref.column("x"), &y = ref.column("y"), &z = ref.column("z");
  const auto& time = ref.column("time_stamp");  // ns since the point's packet's first firing
  Comparison c;
  for (std::size_t i = 0; i < ref.points; ++i) {
    const auto found = ours.find(identity(ids, i));
    if (found == ours.end()) continue;
    const std::size_t j = found->second;
    const double error =
        (scan.cloud.xyz[j].cast<double>() - Eigen::Vector3d(x[i], y[i], z[i])).norm();
    const double in_packet = scan.cloud.time[j] - scan.packets[scan.packet[j]].time_s;
    c.max_error_m = std::max(c.max_error_m, error);
    c.max_time_error_s = std::max(c.max_time_error_s, std::abs(in_packet - 1e-9 * time[i]));
    c.within_1mm += error <= 1e-3;
    ++c.matched;
  }
  return c;
}

int run_vlp16(int argc, char** argv) {
  CLI::App app{"VLP-16 packets -> scans: agreement with a reference cloud, and decoding speed"};
  app.option_defaults()->always_capture_default();
  app.footer(
      "Prints one JSON object: points (our scan), reference_points, matched_points (same packet "
      "and slot), max_error_m (3D), max_time_error_s (time since the packet's first firing, the "
      "reference's time_stamp), decode_ms_per_packet (median over --repeat decodings of every "
      "packet, scan assembly included). The reference's configuration is used: ranges 0.3-300 m, "
      "azimuths 0-359 deg, cut at 0 deg.");
  std::string bag_path, reference, topic, model = "nebula";
  int message = -1, repeat = 20;
  app.add_option("--bag", bag_path, "bag with velodyne_msgs/VelodyneScan")->required();
  app.add_option("--reference", reference, "reference PCD (x y z time_stamp)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--topic", topic, "VelodyneScan topic (default: the only one)");
  app.add_option("--message", message,
                 "0-based VelodyneScan message in which the reference's scan ends (-1: the last)");
  app.add_option("--model", model,
                 "firing model: nebula (the reference decoder's) or manual (the VLP-16 manual's)")
      ->check(CLI::IsMember({"nebula", "manual"}));
  app.add_option("--repeat", repeat, "timed decodings of all packets")->check(CLI::Range(1, 10000));
  CLI11_PARSE(app, argc, argv);

  return bench::run_and_print("vlp16", [&] {
    const std::vector<bag::VelodyneScan> messages = read_scans(bag_path, topic);
    if (messages.empty()) throw std::runtime_error(bag_path + ": no VelodyneScan messages");
    const std::size_t k = message < 0 ? messages.size() - 1 : static_cast<std::size_t>(message);
    if (k >= messages.size()) throw std::runtime_error("--message beyond the bag's messages");
    bag::Vlp16Options options;
    options.min_range_m = 0.3;
    options.max_range_m = 300.0;
    options.fov_end_deg = 359.0;
    options.firing_model = bag::Vlp16FiringModel::NebulaReference;
    const auto ids_scans = assemble(messages, options, nullptr);
    if (model == "manual") options.firing_model = bag::Vlp16FiringModel::Manual;
    bag::Vlp16Stats stats;
    const auto scans = assemble(messages, options, &stats);
    const io::PcdFields ref = io::read_pcd_fields(reference);
    const bag::Vlp16Scan& scan = scan_ending_in(scans, messages[k], k);
    const Comparison c = compare(ref, scan_ending_in(ids_scans, messages[k], k), scan);

    std::vector<double> ms_per_packet;
    for (int r = 0; r < repeat; ++r) {
      const auto t0 = Clock::now();
      assemble(messages, options, nullptr);
      ms_per_packet.push_back(ms_since(t0) / static_cast<double>(stats.packets));
    }
    std::cerr << "vlp16: " << messages.size() << " messages, " << stats.packets << " packets, "
              << scans.size() << " scans; compared the one ending in message " << k << "\n";
    nlohmann::json out;
    out["model"] = model;
    out["points"] = scan.cloud.size();
    out["reference_points"] = ref.points;
    out["matched_points"] = c.matched;
    out["points_within_1mm"] = c.within_1mm;
    out["max_error_m"] = c.max_error_m;
    out["max_time_error_s"] = c.max_time_error_s;
    out["decode_ms_per_packet"] = median(ms_per_packet);
    out["packets"] = stats.packets;
    out["lost_packets"] = stats.lost;
    out["reordered_packets"] = stats.reordered;
    out["scans"] = scans.size();
    out["repeat"] = repeat;
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("vlp16",
                     "VLP-16 packet decoding vs a reference cloud, and speed (--bag DIR "
                     "--reference PCD)",
                     run_vlp16);
