// colrio_bench codec: keyframe-cloud codec size, error and speed on PCD scans, optionally
// voxel-downsampled first (the kind of cloud a keyframe carries).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <unordered_map>
#include <vector>

#include "bench_command.hpp"
#include "colrio/codec/cloud_codec.hpp"
#include "colrio/io/pcd.hpp"

namespace {

using namespace colrio;
using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : (v[m - 1] + v[m]) / 2;
}

// Centroid voxel filter (as PCL's VoxelGrid): one point per occupied voxel, the mean of its points
// and of their intensities. Only for shaping the benchmark input.
geometry::PointCloud voxel_downsample(const geometry::PointCloud& in, double voxel) {
  struct Cell {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double intensity = 0;
    int count = 0;
  };
  const auto key = [voxel](const Eigen::Vector3f& p) {
    const auto c = [voxel](float v) {
      return static_cast<std::uint64_t>(std::floor(v / voxel) + (1 << 20)) & 0x1FFFFF;
    };
    return c(p.x()) | c(p.y()) << 21 | c(p.z()) << 42;
  };
  std::unordered_map<std::uint64_t, Cell> cells;
  std::vector<std::uint64_t> first_seen;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const std::uint64_t k = key(in.xyz[i]);
    auto [it, inserted] = cells.try_emplace(k);
    if (inserted) first_seen.push_back(k);
    it->second.sum += in.xyz[i].cast<double>();
    if (in.has_intensity()) it->second.intensity += in.intensity[i];
    ++it->second.count;
  }
  geometry::PointCloud out;
  for (std::uint64_t k : first_seen) {
    const Cell& cell = cells[k];
    out.xyz.push_back((cell.sum / cell.count).cast<float>());
    if (in.has_intensity())
      out.intensity.push_back(static_cast<float>(cell.intensity / cell.count));
  }
  return out;
}

struct Errors {
  double max_axis = 0, sum_sq = 0;
  std::size_t points = 0;
};

// Per-axis maximum and 3D squared error of `decoded` point j against input point order[j].
void accumulate_errors(const geometry::PointCloud& input, const geometry::PointCloud& decoded,
                       const std::vector<std::uint32_t>& order, Errors& e) {
  for (std::size_t j = 0; j < decoded.size(); ++j) {
    const Eigen::Vector3d d = decoded.xyz[j].cast<double>() - input.xyz[order[j]].cast<double>();
    e.max_axis = std::max(e.max_axis, d.cwiseAbs().maxCoeff());
    e.sum_sq += d.squaredNorm();
    ++e.points;
  }
}

int run_codec(int argc, char** argv) {
  CLI::App app{
      "Keyframe cloud codec: bytes, error and speed per keyframe (one keyframe per PCD file)"};
  app.option_defaults()->always_capture_default();
  app.footer(
      "Prints one JSON object: bytes_per_keyframe_median, ratio_vs_float32 (against 16 bytes per "
      "point), max_error_m (largest per-axis error), rms_error_m (RMS of the 3D point error), "
      "encode_ms_median, decode_ms_median, points_per_keyframe_median.");
  std::vector<std::string> pcds;
  codec::EncodeOptions options;
  std::string codec_name = "quantized";
  double voxel = 0;
  int repeat = 20;
  app.add_option("--pcd", pcds, "PCD files, each encoded as one keyframe cloud")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--step", options.step_m, "quantisation step in metres (quantized codec)")
      ->check(CLI::PositiveNumber);
  app.add_option("--voxel", voxel,
                 "voxel-downsample each cloud first (centroids), metres; 0 = as read")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--codec", codec_name, "quantized, lossless or raw")
      ->check(CLI::IsMember({"quantized", "lossless", "raw"}));
  app.add_flag("--keep-time", options.keep_time,
               "also code the time channel (when the files have one)");
  app.add_flag("--keep-ring", options.keep_ring,
               "also code the ring channel (when the files have one)");
  app.add_option("--repeat", repeat, "timed encodes and decodes per keyframe")
      ->check(CLI::Range(1, 10000));
  CLI11_PARSE(app, argc, argv);
  options.codec = codec_name == "raw"        ? codec::Codec::kRawFloat32
                  : codec_name == "lossless" ? codec::Codec::kLossless
                                             : codec::Codec::kQuantized;

  std::vector<double> bytes, points, encode_ms, decode_ms;
  double total_bytes = 0, total_points = 0;
  Errors errors;
  try {
    for (const std::string& path : pcds) {
      geometry::PointCloud cloud = io::read_pcd(path);
      if (voxel > 0) cloud = voxel_downsample(cloud, voxel);
      std::vector<std::uint32_t> order;
      std::vector<std::uint8_t> blob;
      geometry::PointCloud decoded;
      for (int r = 0; r < repeat; ++r) {
        const auto t0 = Clock::now();
        blob = codec::encode_cloud(cloud, options, &order);
        const auto t1 = Clock::now();
        decoded = codec::decode_cloud(blob);
        const auto t2 = Clock::now();
        encode_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        decode_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
      }
      accumulate_errors(cloud, decoded, order, errors);
      bytes.push_back(static_cast<double>(blob.size()));
      points.push_back(static_cast<double>(cloud.size()));
      total_bytes += static_cast<double>(blob.size());
      total_points += static_cast<double>(cloud.size());
      std::cerr << "codec: " << path << ": " << cloud.size() << " points -> " << blob.size()
                << " bytes ("
                << static_cast<double>(blob.size()) /
                       static_cast<double>(std::max<std::size_t>(cloud.size(), 1))
                << " B/point)\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "colrio_bench codec: " << e.what() << '\n';
    return 1;
  }

  nlohmann::json out;
  out["codec"] = codec_name;
  out["step_m"] = options.codec == codec::Codec::kQuantized ? options.step_m : 0.f;
  out["voxel_m"] = voxel;
  out["keyframes"] = pcds.size();
  out["points_per_keyframe_median"] = median(points);
  out["bytes_per_keyframe_median"] = median(bytes);
  out["bytes_per_point"] = total_points > 0 ? total_bytes / total_points : 0.0;
  out["ratio_vs_float32"] = total_bytes > 0 ? 16 * total_points / total_bytes : 0.0;
  out["max_error_m"] = errors.max_axis;  // largest per-axis error
  out["rms_error_m"] =
      errors.points ? std::sqrt(errors.sum_sq / static_cast<double>(errors.points)) : 0.0;  // 3D
  out["encode_ms_median"] = median(encode_ms);
  out["decode_ms_median"] = median(decode_ms);
  out["repeat"] = repeat;
  std::cout << out.dump() << std::endl;
  return 0;
}

}  // namespace

COLRIO_BENCH_COMMAND(
    "codec", "keyframe cloud codec: bytes, error, speed (--pcd FILE... [--step M --voxel M])",
    run_codec);
