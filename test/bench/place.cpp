// colrio_bench place [--dataset DIR | --scenario FILE --duration S]: Scan Context++ place
// recognition as the server runs it. Keyframes every --spacing metres of true motion (LiDAR
// frames moved into the body frame), each robot's descriptor encoded into the message form and
// decoded again, then in arrival order: query the database, insert the keyframe. Prints the
// median costs and, from ground truth, recall at top-k and precision at the threshold. A second
// stage fills a database with --scale synthetic keyframes to time insertion and query at size.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "../unit/place/sim_keyframes.hpp"
#include "bench_command.hpp"
#include "colrio/io/dataset.hpp"
#include "colrio/place/descriptor_message.hpp"
#include "colrio/place/place_database.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

namespace {

using namespace colrio;
using namespace colrio::bench;  // Clock, ms_since, quantile, median


// Statistics of possibly empty samples: null rather than a made-up 0.
nlohmann::json quantile_or_null(const std::vector<double>& v, double q) {
  return v.empty() ? nlohmann::json(nullptr) : nlohmann::json(quantile(v, q));
}

// What the server keeps of one keyframe for this benchmark.
struct Record {
  std::uint32_t robot = 0, index = 0;
  double stamp = 0.0;
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();  // truth
  place::PlaceKeyframe keyframe;
};

struct Costs {
  std::vector<double> descriptor_ms, augmentation_ms, message_ms;
};

Record describe(place::testing::SimKeyframe&& kf, const place::ScanContextParams& params,
                const std::vector<float>& offsets, Costs& costs) {
  Record r;
  r.robot = kf.robot;
  r.index = kf.index;
  r.stamp = kf.stamp;
  r.world_T_body = kf.world_T_body;
  auto t0 = Clock::now();
  const place::ScanContext robot_side = place::ScanContext::from_cloud(kf.cloud, params);
  costs.descriptor_ms.push_back(ms_since(t0));
  t0 = Clock::now();
  // Robot encodes, server decodes: the database sees what the message carries.
  place::ScanContext server_side = place::from_message(place::to_message(robot_side), params);
  costs.message_ms.push_back(ms_since(t0));
  t0 = Clock::now();
  r.keyframe.augmentations = place::augment_laterally(kf.cloud, params, offsets);  // the server has the cloud
  costs.augmentation_ms.push_back(ms_since(t0));
  r.keyframe.key = {kf.robot, kf.index};
  r.keyframe.stamp = kf.stamp;
  r.keyframe.descriptor = std::move(server_side);
  return r;
}

// Keyframes from a dataset directory: LiDAR frames with ground truth at mid-sweep.
void read_dataset(const std::string& dir, double spacing, const place::ScanContextParams& params,
                  const std::vector<float>& offsets, std::vector<Record>& out, Costs& costs) {
  io::DatasetReader reader(dir);
  for (const io::RobotInfo& robot : reader.metadata().robots) {
    const io::Trajectory truth = reader.ground_truth(robot.id);
    if (truth.empty()) throw std::runtime_error(dir + ": robot " + std::to_string(robot.id) + " has no ground truth");
    io::LidarReader lidar = reader.lidar(robot.id);
    io::LidarFrame frame;
    std::size_t t = 0;
    std::uint32_t index = 0;
    Eigen::Vector3d last = Eigen::Vector3d::Constant(1e300);
    while (lidar.next(frame)) {
      const double mid = frame.stamp + 0.5 * frame.duration;
      while (t + 1 < truth.size() && std::abs(truth.stamps[t + 1] - mid) <= std::abs(truth.stamps[t] - mid)) ++t;
      const Eigen::Isometry3d& world_T_body = truth.poses[t];
      if ((world_T_body.translation() - last).norm() < spacing) continue;
      last = world_T_body.translation();
      place::testing::SimKeyframe kf;
      kf.robot = robot.id;
      kf.index = index++;
      kf.stamp = frame.end_time();
      kf.world_T_body = world_T_body;
      kf.cloud = place::testing::to_body_frame(frame.cloud, robot.body_T_lidar);
      out.push_back(describe(std::move(kf), params, offsets, costs));
    }
  }
}

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

// Precision and recall of the top-k lists at one threshold (lists already sorted by distance).
struct Score {
  int revisit_queries = 0, recalled = 0, matches = 0, correct = 0;
};

int run_place(int argc, char** argv) {
  CLI::App app{"colrio_bench place: Scan Context++ descriptor, query and insertion costs, and recall/precision "
               "against ground truth, on a dataset directory or a scenario rendered on the fly"};
  std::string dataset, scenario;
  double duration = 0.0, spacing = 1.0, revisit_radius = 5.0;
  int top_k = 3, scale = 5000;
  bool no_augmentation = false;
  place::QueryOptions options;
  app.add_option("--dataset", dataset, "dataset directory written by colrio_sim");
  app.add_option("--scenario", scenario, "scenario YAML, rendered without writing a dataset");
  app.add_option("--duration", duration, "seconds of the scenario from t = 0 (default: all)")->check(CLI::PositiveNumber);
  app.add_option("--spacing", spacing, "metres of true motion between keyframes")->check(CLI::PositiveNumber);
  app.add_option("--threshold", options.max_distance, "descriptor distance accepted as a match")->check(CLI::Range(0.0, 1.0));
  app.add_option("--top-k", top_k, "candidates per query")->check(CLI::Range(1, 100));
  app.add_option("--revisit-radius", revisit_radius, "metres: a candidate this close to the query is a true revisit")
      ->check(CLI::PositiveNumber);
  app.add_option("--exclude-recent", options.exclude_recent, "same-robot keyframes skipped around the query");
  app.add_option("--exclude-window", options.exclude_window_s, "seconds: same-robot keyframes skipped around the query");
  app.add_option("--scale", scale, "synthetic keyframes for the insertion/query scaling stage (0: skip)")
      ->check(CLI::Range(0, 1000000));
  app.add_flag("--no-augmentation", no_augmentation, "no lateral augmentation in the database");
  CLI11_PARSE(app, argc, argv);
  if (dataset.empty() == scenario.empty()) {
    std::fprintf(stderr, "colrio_bench place: give exactly one of --dataset DIR or --scenario FILE\n");
    return 2;
  }
  options.max_candidates = top_k;

  return bench::run_and_print("place", [&] {
    const place::ScanContextParams params;
    const std::vector<float> offsets = no_augmentation ? std::vector<float>{} : place::default_lateral_offsets();
    std::vector<Record> records;
    Costs costs;
    std::string source;
    if (!dataset.empty()) {
      source = dataset;
      read_dataset(dataset, spacing, params, offsets, records, costs);
    } else {
      const sim::Simulation sim(sim::load_scenario(scenario));
      source = sim.scenario().name;
      const double end = duration > 0.0 ? duration : sim.default_duration();
      for (std::size_t robot = 0; robot < sim.robot_count(); ++robot)
        place::testing::for_each_keyframe(sim, robot, 0.0, end, spacing, [&](place::testing::SimKeyframe&& kf) {
          records.push_back(describe(std::move(kf), params, offsets, costs));
          if (records.size() % 200 == 0) std::fprintf(stderr, "place: %zu keyframes described\n", records.size());
        });
    }
    place::testing::sort_by_arrival(records);
    std::fprintf(stderr, "place: %zu keyframes, querying and inserting in arrival order\n", records.size());

    // Online run: query with everything inserted so far, then insert. Queries keep candidates up
    // to the largest swept threshold; smaller thresholds are prefixes of the same lists.
    const std::vector<float> sweep{0.10f, 0.15f, 0.20f, 0.25f, 0.30f, 0.35f, 0.40f};
    place::QueryOptions wide = options;
    wide.max_distance = 1.0f;  // every checked candidate, so that new places show their best distance too
    place::PlaceDatabase db(params);
    std::vector<double> query_ms, insert_ms, yaw_errors_deg;
    std::vector<Score> scores(sweep.size() + 1);  // the last one at --threshold
    std::vector<double> best_distance_revisit, best_distance_new_place;
    for (std::size_t i = 0; i < records.size(); ++i) {
      const Record& q = records[i];
      auto t0 = Clock::now();
      const auto candidates = db.query(*q.keyframe.descriptor, q.keyframe.key, q.stamp, wide);
      query_ms.push_back(ms_since(t0));

      // Ground truth: is there an allowed keyframe within the radius among those inserted?
      bool has_revisit = false;
      double nearest = 1e300;
      for (std::size_t j = 0; j < i; ++j) {
        const Record& c = records[j];
        if (!place::candidate_allowed(q.keyframe.key, q.stamp, c.keyframe.key, c.stamp, options)) continue;
        nearest = std::min(nearest, (c.world_T_body.translation() - q.world_T_body.translation()).norm());
      }
      has_revisit = nearest <= revisit_radius;
      const auto truth_of = [&](const place::PlaceCandidate& c) -> const Record& {
        for (std::size_t j = 0; j < i; ++j)
          if (records[j].keyframe.key == c.key) return records[j];
        throw std::logic_error("candidate not among the inserted keyframes");
      };
      const auto correct = [&](const place::PlaceCandidate& c) {
        return (truth_of(c).world_T_body.translation() - q.world_T_body.translation()).norm() <= revisit_radius;
      };
      const float best = candidates.empty() ? 1.0f : candidates.front().distance;  // empty: no neighbour allowed
      (has_revisit ? best_distance_revisit : best_distance_new_place).push_back(best);
      for (std::size_t s = 0; s < scores.size(); ++s) {
        const float threshold = s < sweep.size() ? sweep[s] : options.max_distance;
        Score& score = scores[s];
        score.revisit_queries += has_revisit;
        bool recalled = false;
        for (const auto& c : candidates)
          if (c.distance <= threshold && correct(c)) recalled = true;
        score.recalled += has_revisit && recalled;
        if (!candidates.empty() && candidates.front().distance <= threshold) {
          ++score.matches;
          score.correct += correct(candidates.front());
        }
      }
      if (!candidates.empty() && candidates.front().distance <= options.max_distance && correct(candidates.front())) {
        const Eigen::Isometry3d truth = truth_of(candidates.front()).world_T_body.inverse() * q.world_T_body;
        yaw_errors_deg.push_back(std::abs(std::remainder(candidates.front().yaw - yaw_of(truth), 2.0 * M_PI)) * 180.0 / M_PI);
      }

      t0 = Clock::now();
      db.insert(q.keyframe);
      insert_ms.push_back(ms_since(t0));
    }

    nlohmann::json out;
    out["source"] = source;
    out["keyframes"] = records.size();
    out["database_size"] = db.size();
    out["database_entries"] = db.entries();
    out["lateral_offsets_m"] = offsets;
    out["descriptor_ms_median"] = median(costs.descriptor_ms);
    out["augmentation_ms_median"] = median(costs.augmentation_ms);
    out["message_round_trip_ms_median"] = median(costs.message_ms);
    out["query_ms_median"] = median(query_ms);
    out["query_ms_p90"] = quantile(query_ms, 0.9);
    out["insert_ms_median"] = median(insert_ms);
    out["insert_ms_max"] = quantile(insert_ms, 1.0);
    out["threshold"] = options.max_distance;
    out["top_k"] = top_k;
    out["revisit_radius_m"] = revisit_radius;
    const auto ratio = [](int a, int b) { return b == 0 ? nlohmann::json(nullptr) : nlohmann::json(double(a) / b); };
    const Score& chosen = scores.back();
    out["queries_with_revisit"] = chosen.revisit_queries;
    out["recall_at_k"] = ratio(chosen.recalled, chosen.revisit_queries);
    out["precision"] = ratio(chosen.correct, chosen.matches);
    out["matches"] = chosen.matches;
    out["false_matches"] = chosen.matches - chosen.correct;
    out["yaw_error_deg_median"] = quantile_or_null(yaw_errors_deg, 0.5);
    out["yaw_error_deg_p90"] = quantile_or_null(yaw_errors_deg, 0.9);
    out["best_distance_median_revisit"] = quantile_or_null(best_distance_revisit, 0.5);
    out["best_distance_p10_new_place"] = quantile_or_null(best_distance_new_place, 0.1);
    nlohmann::json table = nlohmann::json::array();
    for (std::size_t s = 0; s < sweep.size(); ++s)
      table.push_back({{"threshold", sweep[s]},
                       {"recall_at_k", ratio(scores[s].recalled, scores[s].revisit_queries)},
                       {"precision", ratio(scores[s].correct, scores[s].matches)},
                       {"matches", scores[s].matches}});
    out["sweep"] = table;

    if (scale > 0 && !records.empty()) {
      // A long mission: the run's descriptors and augmentations cycled with 10% noise on every
      // occupied bin, so the ring keys spread like real ones (random matrices would not), from
      // ten robots, queried every tenth keyframe. The same queries also run as a brute-force
      // ring-key search, to show what the tree saves.
      std::mt19937 rng(1);
      std::normal_distribution<float> noise(1.0f, 0.1f);
      const auto perturbed = [&](const place::ScanContext& d) {
        std::vector<float> v = d.values();
        for (float& x : v) x = std::max(0.0f, x * noise(rng));
        return place::ScanContext::from_row_major(d.rings(), d.sectors(), std::move(v));
      };
      place::PlaceDatabase big(params);
      std::vector<float> ring_keys;  // for the brute-force comparison
      std::vector<double> big_insert_ms, big_query_ms, brute_ms;
      for (int i = 0; i < scale; ++i) {
        const Record& r = records[static_cast<std::size_t>(i) % records.size()];
        place::PlaceKeyframe k;
        k.key = {static_cast<std::uint32_t>(i % 10), static_cast<std::uint32_t>(i / 10)};
        k.stamp = i;
        k.descriptor = perturbed(*r.keyframe.descriptor);
        for (const auto& a : r.keyframe.augmentations) k.augmentations.push_back({a.lateral_offset, perturbed(a.descriptor)});
        if (i % 10 == 0 && i > 0) {
          auto t0 = Clock::now();
          big.query(*k.descriptor, k.key, k.stamp, options);
          big_query_ms.push_back(ms_since(t0));
          t0 = Clock::now();
          const std::vector<float>& q = k.descriptor->ring_key();
          std::vector<std::pair<float, std::size_t>> d(ring_keys.size() / q.size());
          for (std::size_t e = 0; e < d.size(); ++e) {
            float sum = 0.0f;
            for (std::size_t j = 0; j < q.size(); ++j) sum += (ring_keys[e * q.size() + j] - q[j]) * (ring_keys[e * q.size() + j] - q[j]);
            d[e] = {sum, e};
          }
          const std::size_t k_nn = std::min(d.size(), static_cast<std::size_t>(options.ring_key_neighbours));
          std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k_nn), d.end());
          brute_ms.push_back(ms_since(t0));
        }
        ring_keys.insert(ring_keys.end(), k.descriptor->ring_key().begin(), k.descriptor->ring_key().end());
        for (const auto& a : k.augmentations)
          ring_keys.insert(ring_keys.end(), a.descriptor.ring_key().begin(), a.descriptor.ring_key().end());
        auto t0 = Clock::now();
        big.insert(std::move(k));
        big_insert_ms.push_back(ms_since(t0));
      }
      const std::vector<double> last_tenth(big_query_ms.end() - static_cast<std::ptrdiff_t>(big_query_ms.size() / 10),
                                           big_query_ms.end());
      const std::vector<double> brute_last_tenth(brute_ms.end() - static_cast<std::ptrdiff_t>(brute_ms.size() / 10),
                                                 brute_ms.end());
      out["scale"] = {{"keyframes", big.size()},
                      {"entries", big.entries()},
                      {"insert_ms_median", median(big_insert_ms)},
                      {"insert_ms_mean", std::accumulate(big_insert_ms.begin(), big_insert_ms.end(), 0.0) / scale},
                      {"insert_ms_max", quantile(big_insert_ms, 1.0)},
                      {"query_ms_median", median(big_query_ms)},
                      {"query_ms_median_last_tenth", median(last_tenth)},
                      {"brute_force_ring_key_knn_ms_median_last_tenth", median(brute_last_tenth)}};
    }
    return out;
  });
}

}  // namespace

COLRIO_BENCH_COMMAND("place", "Scan Context++ place recognition: costs, recall and precision", run_place);
