// colrio_bench codec: keyframe-cloud codec size, error and speed on PCD scans or on the LiDAR
// sweeps of a dataset directory, voxel-downsampled first (the kind of cloud a keyframe carries).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench_command.hpp"
#include "colrio/codec/cloud_codec.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/io/pcd.hpp"
#include "colrio/lidar/voxel_grid.hpp"

namespace {

using namespace colrio;
using namespace colrio::bench;  // Clock, ms_since, quantile, median


struct Keyframe {
  std::string label;  // for the progress log
  geometry::PointCloud cloud;
};

// The cloud a keyframe carries: voxel centroids when voxel > 0, else the cloud as read.
geometry::PointCloud shape(geometry::PointCloud cloud, double voxel) {
  if (voxel > 0) return lidar::voxel_downsample(cloud, voxel);
  return cloud;
}

// Every `stride`-th LiDAR sweep of one robot (the first one included), at most `count` of them,
// in the LiDAR frame as recorded, shaped on the way (a long dataset never sits in memory).
std::vector<Keyframe> read_dataset_keyframes(const std::string& dir, std::uint32_t robot,
                                             int stride, int count, double voxel) {
  const io::DatasetReader dataset(dir);
  dataset.metadata().robot(robot);  // throws naming the ids present
  io::LidarReader lidar = dataset.lidar(robot);
  std::vector<Keyframe> keyframes;
  io::LidarFrame frame;
  for (std::uint64_t index = 0;
       static_cast<int>(keyframes.size()) < count && lidar.next(frame); ++index) {
    if (index % static_cast<std::uint64_t>(stride) != 0) continue;
    keyframes.push_back({dir + " robot " + std::to_string(robot) + " frame " +
                             std::to_string(index) + " t=" + std::to_string(frame.stamp),
                         shape(frame.cloud, voxel)});
  }
  if (keyframes.empty())
    throw std::runtime_error(dir + ": robot " + std::to_string(robot) + " has no LiDAR frames");
  return keyframes;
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
      "Keyframe cloud codec: bytes, error and speed per keyframe (one keyframe per PCD file, or "
      "every --stride-th LiDAR sweep of one robot of a dataset directory)"};
  app.option_defaults()->always_capture_default();
  app.footer(
      "Give --pcd or --dataset. Prints one JSON object: bytes_per_keyframe_median, "
      "ratio_vs_float32 (against 16 bytes per point), max_error_m (largest per-axis error), "
      "rms_error_m (RMS of the 3D point error), encode_ms_median, decode_ms_median, "
      "points_per_keyframe_median. Dataset sweeps are used in the LiDAR frame, not deskewed.");
  std::vector<std::string> pcds;
  std::string dataset_dir;
  std::uint32_t robot = 0;
  int stride = 10, max_keyframes = 100;
  codec::EncodeOptions options;
  std::string codec_name = "quantized";
  double voxel = 0.2;
  int repeat = 20;
  auto* pcd_option = app.add_option("--pcd", pcds, "PCD files, each encoded as one keyframe cloud")
                         ->check(CLI::ExistingFile);
  auto* dataset_option =
      app.add_option("--dataset", dataset_dir,
                     "dataset directory (docs/DATASET.md), e.g. written by colrio_sim")
          ->check(CLI::ExistingDirectory)
          ->excludes(pcd_option);
  app.add_option("--robot", robot, "robot id in the dataset")->needs(dataset_option);
  app.add_option("--stride", stride,
                 "take every N-th LiDAR sweep of the dataset (10 at 10 Hz and 1-2 m/s: one "
                 "keyframe per 1-2 m)")
      ->check(CLI::Range(1, 1000000))
      ->needs(dataset_option);
  app.add_option("--keyframes", max_keyframes, "at most this many dataset keyframes")
      ->check(CLI::Range(1, 1000000))
      ->needs(dataset_option);
  app.add_option("--step", options.step_m, "quantisation step in metres (quantized codec)")
      ->check(CLI::PositiveNumber);
  app.add_option("--voxel", voxel,
                 "voxel-downsample each cloud first (centroids), metres; 0 = as read")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--codec", codec_name, "quantized, lossless or raw")
      ->check(CLI::IsMember({"quantized", "lossless", "raw"}));
  app.add_flag("--keep-time", options.keep_time,
               "also code the time channel (when the clouds have one and --voxel is 0)");
  app.add_flag("--keep-ring", options.keep_ring,
               "also code the ring channel (when the clouds have one and --voxel is 0)");
  app.add_option("--repeat", repeat, "timed encodes and decodes per keyframe")
      ->check(CLI::Range(1, 10000));
  CLI11_PARSE(app, argc, argv);
  if (pcds.empty() && dataset_dir.empty()) {
    std::cerr << "colrio_bench codec: give --pcd FILE... or --dataset DIR (see --help)\n";
    return 2;
  }
  options.codec = codec_name == "raw"        ? codec::Codec::kRawFloat32
                  : codec_name == "lossless" ? codec::Codec::kLossless
                                             : codec::Codec::kQuantized;

  return bench::run_and_print("codec", [&] {
    std::vector<double> bytes, points, encode_ms, decode_ms;
    double total_bytes = 0, total_points = 0;
    Errors errors;
    std::vector<Keyframe> keyframes;
    if (!dataset_dir.empty()) {
      keyframes = read_dataset_keyframes(dataset_dir, robot, stride, max_keyframes, voxel);
    } else {
      for (const std::string& path : pcds)
        keyframes.push_back({path, shape(io::read_pcd(path), voxel)});
    }
    for (const Keyframe& keyframe : keyframes) {
      const geometry::PointCloud& cloud = keyframe.cloud;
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
      std::cerr << "codec: " << keyframe.label << ": " << cloud.size() << " points -> "
                << blob.size() << " bytes ("
                << static_cast<double>(blob.size()) /
                       static_cast<double>(std::max<std::size_t>(cloud.size(), 1))
                << " B/point)\n";
    }

    nlohmann::json out;
    if (!dataset_dir.empty()) {
      out["dataset"] = dataset_dir;
      out["robot"] = robot;
      out["stride"] = stride;
    }
    out["codec"] = codec_name;
    out["step_m"] = options.codec == codec::Codec::kQuantized ? options.step_m : 0.f;
    out["voxel_m"] = voxel;
    out["keyframes"] = keyframes.size();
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
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("codec",
                     "keyframe cloud codec: bytes, error, speed (--pcd FILE... | --dataset DIR; "
                     "--step M --voxel M)",
                     run_codec);
