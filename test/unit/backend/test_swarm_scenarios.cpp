// Issue #5's scenarios for the server's back-end (SwarmMapper), fed as central_server feeds it:
//   tunnel3:     no false inter-robot loop survives among tunnels of identical segments;
//   ugv3_campus: every robot joins the world frame, and the joint estimate fits the truth;
//   archway3:    UWB alignment joins the robots before any inter-robot loop.
//
// What a robot sends (robot_node.cpp) is modelled from the simulator:
// - Keyframes 1 m apart (the odometry's keyframe distance; its 0.2 rad turn rule would add a few
//   only at tunnel3's U-turn and junction: the largest turn between two keyframes is printed).
//   The cloud is the sweep in the body frame at the odometry's 0.5 m scan voxel (robot_node's
//   default scan_voxel), quantised at 1 cm (cloud_step_m) and decoded as the server decodes it;
//   the Scan Context descriptor is computed from that same cloud (robot_node takes it from the
//   odometry's cloud) and travels quantised. The sweep is not deskewed, so the
//   keyframe's time and true pose are those of mid-sweep; it arrives at the end of the sweep.
// - Odometry in the robot's own frame: gravity-aligned, at its first pose with its heading (what
//   the LiDAR-inertial odometry starts in; nothing tells the server the world frame). Each
//   keyframe step is the true motion with an error (OdometryNoise), composed, so the error drifts.
//   relative_covariance is robot_node's noise model of the step.
// - UWB: the simulator's ranges of every pair (bias per pair, noise, NLOS, dropouts, signal), each
//   sent by its measuring robot unthinned, tagged with the latest keyframe at or before it and the
//   body pose at its time relative to that keyframe; ranges before the robot's first keyframe are
//   dropped (RangeTagger). A range arrives with the odometry frame after it.
// Every second of simulated time the test adds what arrived, keyframes first, then calls update():
// about the server's cadence (central_server updates after one keyframe per robot it knows,
// update_keyframes_per_robot, and these robots take about one a second), with the mapper configured
// as the server does from the dataset: antenna lever arms, and the LiDAR origin for the verifier.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "../place/sim_keyframes.hpp"
#include "colrio/backend/swarm_mapper.hpp"
#include "colrio/codec/cloud_codec.hpp"
#include "colrio/eval/alignment.hpp"
#include "colrio/lidar/voxel_grid.hpp"
#include "colrio/place/descriptor_message.hpp"
#include "colrio/place/scan_context.hpp"
#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"
#include "colrio/sim/uwb.hpp"

namespace colrio::backend {
namespace {

constexpr double kKeyframeSpacing = 1.0;  // m, OdometryConfig::keyframe_distance
constexpr double kScanVoxel = 0.5;        // m, DatasetSourceConfig::scan_voxel
constexpr float kCloudStep = 0.01f;       // m, DatasetSourceConfig::cloud_step_m
constexpr double kUpdatePeriod = 1.0;     // s, about a keyframe period of each robot (see the top)

/// The odometry's error per keyframe step, drawn in the body frame after the true motion.
/// Measured on the campus (docs/BENCHMARKS.md, graph-check): keyframe-to-keyframe errors of
/// 3.0 mm and 0.33 mrad RMS per axis. Roll and pitch do not drift (the odometry is gravity-aligned),
/// the heading does; and a constant scale error per robot (the speed estimate is off) makes the
/// position drift systematic. Together they give 0.1-0.5 % drift over 100 m (each test prints its
/// robots'), at or above what the odometry drifts on the campus and tunnel3 (0.05-0.2 %,
/// docs/BENCHMARKS.md, LiDAR-inertial odometry).
struct OdometryNoise {
  double translation_sigma_m = 0.003;  ///< per axis and keyframe
  double yaw_sigma_rad = 0.00033;      ///< per keyframe: a random walk of the heading
  double max_scale_error = 0.003;      ///< per robot, uniform in [-max, max]
};

/// robot_node's noise model of a keyframe step (RobotNode::publish_keyframe).
Matrix6d step_covariance(const Eigen::Isometry3d& prev_T_body) {
  const double distance = prev_T_body.translation().norm();
  const double angle = Eigen::AngleAxisd(prev_T_body.linear()).angle();
  Matrix6d cov = Matrix6d::Zero();
  cov.diagonal().head<3>().setConstant(std::pow(2e-4 + 2e-3 * angle + 2e-4 * distance, 2));
  cov.diagonal().tail<3>().setConstant(std::pow(2e-3 + 3e-3 * distance, 2));
  return cov;
}

Eigen::Isometry3d pose_of(const sim::MotionState& s) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = s.orientation.toRotationMatrix();
  T.translation() = s.position;
  return T;
}

/// The gravity-aligned frame at `first` with its heading: where a robot's odometry starts.
Eigen::Isometry3d odometry_origin(const Eigen::Isometry3d& first) {
  const Eigen::Matrix3d& R = first.linear();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(std::atan2(R(1, 0), R(0, 0)), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = first.translation();
  return T;
}

struct SentKeyframe {
  double arrival = 0.0;  ///< end of the sweep
  MapperKeyframe message;
};

struct SentRange {
  double arrival = 0.0;
  MapperRange message;
};

/// One robot's run as the tests judge it: true and odometry poses of its keyframes.
struct RobotRun {
  std::uint16_t id = 0;
  std::vector<double> stamps;
  std::vector<Eigen::Isometry3d> truth, odometry;
  double path_m = 0.0;
  double scale_error = 0.0;
  double max_turn_rad = 0.0;  ///< largest true rotation between consecutive keyframes
};

struct UpdateRecord {
  double time = 0.0;
  MapperUpdate update;
  MapperCounters counters;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// A scenario's first `duration` seconds as the server sees them.
class Mission {
 public:
  /// `first`: the robot whose first keyframe reaches the server first (the robots start together,
  /// the order among them is the network's) and so gives the world frame.
  /// `signal`: whether the radios report their signal fields (io::UwbSignal). `realism`: a
  /// preset in place of the scenario's (sim::load_scenario).
  Mission(const std::string& scenario, double duration, std::uint16_t first = 0, const OdometryNoise& noise = {},
          std::uint32_t seed = 5, bool signal = true, const std::optional<std::string>& realism = {})
      : sim_(sim::load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/" + scenario, realism)),
        duration_(duration),
        signal_(signal) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    for (std::size_t r = 0; r < sim_.robot_count(); ++r) render_robot(r, noise, seed);
    std::stable_sort(keyframes_.begin(), keyframes_.end(), [first](const SentKeyframe& a, const SentKeyframe& b) {
      if (a.arrival != b.arrival) return a.arrival < b.arrival;
      return (a.message.robot != first) < (b.message.robot != first);
    });
    simulate_ranges();
    render_s_ = seconds_since(t0);
    render_cpu_s_ = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  }

  SwarmMapperConfig server_config() const {
    SwarmMapperConfig c;  // CentralServer's: defaults, calibration from the dataset
    for (const auto& robot : sim_.scenario().robots) c.antennas[static_cast<std::uint16_t>(robot.id)] = robot.antenna;
    c.verification.sensor_origin = sim_.scenario().robots.front().stated_body_T_lidar.translation();
    return c;
  }

  /// Every kUpdatePeriod: adds what has arrived (keyframes first), then update(); until all is in.
  std::vector<UpdateRecord> run(SwarmMapper& mapper) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    std::vector<UpdateRecord> records;
    std::size_t k = 0, r = 0;
    for (double now = kUpdatePeriod; k < keyframes_.size() || r < ranges_.size(); now += kUpdatePeriod) {
      for (; k < keyframes_.size() && keyframes_[k].arrival <= now; ++k) mapper.add_keyframe(std::move(keyframes_[k].message));
      for (; r < ranges_.size() && ranges_[r].arrival <= now; ++r) mapper.add_range(ranges_[r].message);
      UpdateRecord record{now, mapper.update(), {}};
      record.counters = mapper.counters();
      records.push_back(std::move(record));
    }
    mapper.finish();  // as the server at shutdown: the final whole-graph GNC-TLS
    keyframes_.clear();
    map_s_ = seconds_since(t0);
    map_cpu_s_ = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    return records;
  }

  const std::vector<double>& range_errors() const { return range_errors_; }

  const RobotRun& robot(std::uint16_t id) const {
    for (const RobotRun& r : robots_)
      if (r.id == id) return r;
    throw std::out_of_range("no robot " + std::to_string(id));
  }

  void print_summary(const char* name) const {
    std::size_t keyframes = 0;
    for (const RobotRun& r : robots_) keyframes += r.stamps.size();
    std::printf("%s: %.0f s simulated, %zu keyframes, %zu ranges sent; rendering %.1f s (CPU %.1f s), mapper %.1f s "
                "(CPU %.1f s)\n",
                name, duration_, keyframes, ranges_sent_, render_s_, render_cpu_s_, map_s_, map_cpu_s_);
    for (const RobotRun& r : robots_) {
      const Eigen::Isometry3d origin = odometry_origin(r.truth.front());
      const double end_error = ((origin * r.odometry.back()).translation() - r.truth.back().translation()).norm();
      // The front end alone: the odometry rigidly fitted to its own truth.
      Eigen::Matrix3Xd source(3, r.stamps.size()), target(3, r.stamps.size());
      for (std::size_t i = 0; i < r.stamps.size(); ++i)
        source.col(i) = r.odometry[i].translation(), target.col(i) = r.truth[i].translation();
      const eval::Similarity3 fit = eval::umeyama(source, target, /*with_scale=*/false);
      double sum = 0.0;
      for (std::size_t i = 0; i < r.stamps.size(); ++i) sum += (fit.apply(Eigen::Vector3d(source.col(i))) - target.col(i)).squaredNorm();
      std::printf("  robot %u: %zu keyframes over %.0f m (largest turn between two %.3f rad), odometry scale error "
                  "%+.2f %%, off by %.2f m at the end (%.2f %% of the path), rmse %.3f m fitted to its own truth\n",
                  r.id, r.stamps.size(), r.path_m, r.max_turn_rad, 100.0 * r.scale_error, end_error,
                  100.0 * end_error / std::max(r.path_m, 1.0), std::sqrt(sum / static_cast<double>(r.stamps.size())));
    }
  }

 private:
  void render_robot(std::size_t r, const OdometryNoise& noise, std::uint32_t seed) {
    const auto& spec = sim_.scenario().robots[r];
    const double half_sweep = 0.5 * sim_.lidar(r).period();
    std::seed_seq seeds{seed, spec.id};
    std::mt19937 rng(seeds);
    std::normal_distribution<double> unit(0.0, 1.0);
    const double scale = 1.0 + std::uniform_real_distribution<double>(-noise.max_scale_error, noise.max_scale_error)(rng);
    RobotRun run;
    run.id = static_cast<std::uint16_t>(spec.id);
    run.scale_error = scale - 1.0;
    const place::ScanContextParams params;
    codec::EncodeOptions codec;
    codec.codec = codec::Codec::kQuantized;
    codec.step_m = kCloudStep;
    place::testing::for_each_keyframe(sim_, r, 0.0, duration_, kKeyframeSpacing, [&](place::testing::SimKeyframe&& kf) {
      Eigen::Isometry3d odom = Eigen::Isometry3d::Identity();
      Eigen::Isometry3d prev_T_body = Eigen::Isometry3d::Identity();
      if (run.truth.empty()) {
        odom = odometry_origin(kf.world_T_body).inverse() * kf.world_T_body;
      } else {
        const Eigen::Isometry3d step = run.truth.back().inverse() * kf.world_T_body;
        prev_T_body = step;
        prev_T_body.translation() *= scale;
        prev_T_body.translation() += noise.translation_sigma_m * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
        prev_T_body.linear() = prev_T_body.linear() *
                               Eigen::AngleAxisd(noise.yaw_sigma_rad * unit(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix();
        odom = run.odometry.back() * prev_T_body;
        run.path_m += step.translation().norm();
        run.max_turn_rad = std::max(run.max_turn_rad, Eigen::AngleAxisd(step.linear()).angle());
      }
      SentKeyframe sent;
      sent.arrival = kf.stamp;
      MapperKeyframe& m = sent.message;
      m.robot = run.id;
      m.session = 1;
      m.index = kf.index;
      m.stamp = kf.stamp - half_sweep;
      m.odom_T_body = odom;
      m.relative_covariance = step_covariance(prev_T_body);
      const geometry::PointCloud cloud = lidar::voxel_downsample(kf.cloud, kScanVoxel);
      m.descriptor = place::try_from_message(place::to_message(place::ScanContext::from_cloud(cloud, params)), params);
      m.cloud = codec::decode_cloud(codec::encode_cloud(cloud, codec));
      run.stamps.push_back(m.stamp);
      run.truth.push_back(kf.world_T_body);
      run.odometry.push_back(odom);
      keyframes_.push_back(std::move(sent));
    });
    robots_.push_back(std::move(run));
  }

  void simulate_ranges() {
    sim_.uwb(sim_.scenario().seed).run(0.0, duration_, [&](const sim::UwbMeasurement& u) {
      const RobotRun& from = robots_[u.measurer];
      if (from.stamps.empty() || u.range.t < from.stamps.front()) return;  // before the first keyframe
      const std::size_t k =
          static_cast<std::size_t>(std::upper_bound(from.stamps.begin(), from.stamps.end(), u.range.t) - from.stamps.begin()) - 1;
      const double period = sim_.lidar(u.measurer).period();
      SentRange sent;
      sent.arrival = std::ceil(u.range.t / period - 1e-9) * period;
      MapperRange& m = sent.message;
      m.robot = from.id;
      m.session = 1;
      m.peer = static_cast<std::uint16_t>(u.range.peer);
      m.stamp = u.range.t;
      m.distance = static_cast<float>(u.range.range);  // Range.distance_m is a float
      if (signal_) m.signal = u.range.signal;
      m.keyframe_index = static_cast<std::uint32_t>(k);
      // The odometry's motion since the keyframe, which is the true one (its error is per keyframe).
      m.keyframe_T_body = from.truth[k].inverse() * pose_of(sim_.trajectory(u.measurer).state(u.range.t));
      ranges_.push_back(sent);
      const std::size_t peer = robot_index(u.range.peer);
      const sim::MotionState a = sim_.trajectory(u.measurer).state(u.range.t), b = sim_.trajectory(peer).state(u.range.t);
      const Eigen::Vector3d pa = a.position + a.orientation * sim_.scenario().robots[u.measurer].antenna;
      const Eigen::Vector3d pb = b.position + b.orientation * sim_.scenario().robots[peer].antenna;
      range_errors_.push_back(m.distance - (pa - pb).norm());
    });
    std::stable_sort(ranges_.begin(), ranges_.end(),
                     [](const SentRange& a, const SentRange& b) { return a.arrival < b.arrival; });
    ranges_sent_ = ranges_.size();
  }

  std::size_t robot_index(std::uint32_t id) const {
    for (std::size_t r = 0; r < sim_.robot_count(); ++r)
      if (sim_.scenario().robots[r].id == id) return r;
    throw std::out_of_range("no robot " + std::to_string(id));
  }

  sim::Simulation sim_;
  double duration_;
  bool signal_;
  std::vector<double> range_errors_;  ///< of every range sent: measured minus true distance
  std::vector<RobotRun> robots_;
  std::vector<SentKeyframe> keyframes_;
  std::vector<SentRange> ranges_;
  std::size_t ranges_sent_ = 0;
  double render_s_ = 0.0, render_cpu_s_ = 0.0, map_s_ = 0.0, map_cpu_s_ = 0.0;
};

/// The aligned robots' keyframe estimates against the truth under one rigid transform for all.
struct JointError {
  std::size_t keyframes = 0;
  double rmse_m = 0.0, max_m = 0.0;
  std::map<std::uint16_t, double> rmse_by_robot;
  std::map<std::uint16_t, double> mean_height_error_by_robot;  ///< m, estimate minus truth
};

JointError joint_error(const Mission& mission, const std::vector<TrajectoryEstimate>& estimates) {
  std::vector<Eigen::Vector3d> est, truth;
  std::vector<std::uint16_t> robot;
  for (const TrajectoryEstimate& e : estimates) {
    if (!e.aligned) continue;
    const RobotRun& run = mission.robot(e.robot);
    for (std::size_t i = 0; i < e.indices.size(); ++i) {
      est.push_back(e.world_T_body[i].translation());
      truth.push_back(run.truth.at(e.indices[i]).translation());
      robot.push_back(e.robot);
    }
  }
  JointError out;
  out.keyframes = est.size();
  if (est.size() < 3) return out;
  Eigen::Matrix3Xd source(3, est.size()), target(3, est.size());
  for (std::size_t i = 0; i < est.size(); ++i) source.col(i) = est[i], target.col(i) = truth[i];
  const eval::Similarity3 fit = eval::umeyama(source, target, /*with_scale=*/false);
  std::map<std::uint16_t, std::pair<double, std::size_t>> by_robot;
  std::map<std::uint16_t, double> height_sum;
  double sum = 0.0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const double e = (fit.apply(est[i]) - truth[i]).norm();
    sum += e * e;
    out.max_m = std::max(out.max_m, e);
    by_robot[robot[i]].first += e * e;
    height_sum[robot[i]] += (fit.apply(est[i]) - truth[i]).z();
    ++by_robot[robot[i]].second;
  }
  out.rmse_m = std::sqrt(sum / static_cast<double>(est.size()));
  for (const auto& [id, s] : by_robot) {
    out.rmse_by_robot[id] = std::sqrt(s.first / static_cast<double>(s.second));
    out.mean_height_error_by_robot[id] = height_sum[id] / static_cast<double>(s.second);
  }
  return out;
}

/// The loop factors of the graph that GNC kept (weight > 0), held against the truth; those it
/// weighted zero are printed.
struct LoopCheck {
  std::size_t inter = 0, intra = 0, inter_false = 0, intra_false = 0;
  double inter_max_error_m = 0.0;
};

LoopCheck check_loops(const Mission& mission, const SwarmMapper& mapper, double false_beyond_m) {
  const std::vector<TrajectoryEstimate> estimates = mapper.estimates();  // in trajectory (key) order
  LoopCheck out;
  for (const auto& [id, entry] : mapper.graph().factors()) {
    const auto* b = std::get_if<BetweenFactor>(&entry.factor);
    if (!b) continue;
    const std::size_t ta = static_cast<std::size_t>(b->from >> 32), tb = static_cast<std::size_t>(b->to >> 32);
    const auto ia = static_cast<std::uint32_t>(b->from & 0xffffffffu), ib = static_cast<std::uint32_t>(b->to & 0xffffffffu);
    const bool inter = ta != tb;
    if (!inter && (ia + 1 == ib || ib + 1 == ia)) continue;  // odometry
    const RobotRun& ra = mission.robot(estimates.at(ta).robot);
    const RobotRun& rb = mission.robot(estimates.at(tb).robot);
    const Eigen::Isometry3d truth = ra.truth.at(ia).inverse() * rb.truth.at(ib);
    const double error = (truth.translation() - b->measured.translation()).norm();
    const bool wrong = error > false_beyond_m;
    if (entry.weight <= 0.0) {  // GNC's outliers are not part of the result; shown for the record
      std::printf("  loop weighted zero by GNC: robot %u keyframe %u (true position %.1f %.1f) to robot %u keyframe %u "
                  "(%.1f %.1f): %.3f m from the truth\n",
                  ra.id, ia, ra.truth.at(ia).translation().x(), ra.truth.at(ia).translation().y(), rb.id, ib,
                  rb.truth.at(ib).translation().x(), rb.truth.at(ib).translation().y(), error);
      continue;
    }
    if (inter) {
      ++out.inter;
      out.inter_false += wrong;
      out.inter_max_error_m = std::max(out.inter_max_error_m, error);
    } else {
      ++out.intra;
      out.intra_false += wrong;
    }
    if (wrong)
      std::printf("  false %s-robot loop: robot %u keyframe %u (true position %.1f %.1f) to robot %u keyframe %u: "
                  "off by %.2f m, weight %.2f\n",
                  inter ? "inter" : "intra", ra.id, ia, ra.truth.at(ia).translation().x(),
                  ra.truth.at(ia).translation().y(), rb.id, ib, error, entry.weight);
  }
  return out;
}

// A range this far from the true antenna distance is bad (the measure): line-of-sight ranges
// are within a pair's bias (0.1 m) and 2 sigma of noise; a blocked one reads 0.3 to 2 m long.
constexpr double kBadRangeM = 0.3;

/// How the bad ranges fared: every range the radios sent, held against the true antenna distance,
/// and the range factors of the final graph, held against the true poses (a range is frame-free):
/// those GNC kept (weight > 0.5) and those it weighted down.
struct RangeOutcome {
  std::size_t sent = 0, sent_bad = 0;
  std::vector<double> kept, down;  ///< |error at the truth| of each factor
  static std::size_t bad(const std::vector<double>& errors) {
    return static_cast<std::size_t>(std::count_if(errors.begin(), errors.end(), [](double e) { return e > kBadRangeM; }));
  }
  std::size_t kept_bad() const { return bad(kept); }
  std::size_t down_bad() const { return bad(down); }
  /// Of the bad ranges sent, the share that did not end up as a kept factor.
  double rejection_recall() const {
    return sent_bad ? 1.0 - static_cast<double>(kept_bad()) / static_cast<double>(sent_bad) : 1.0;
  }
  /// Of the factors GNC weighted down, the share that were bad.
  double gnc_precision() const {
    return down.empty() ? 1.0 : static_cast<double>(down_bad()) / static_cast<double>(down.size());
  }
};

RangeOutcome range_outcome(const Mission& mission, const SwarmMapper& mapper) {
  RangeOutcome out;
  out.sent = mission.range_errors().size();
  for (const double e : mission.range_errors()) out.sent_bad += std::abs(e) > kBadRangeM;
  const std::vector<TrajectoryEstimate> estimates = mapper.estimates();
  const auto truth_of = [&](Key key) {
    return mission.robot(estimates.at(static_cast<std::size_t>(key >> 32)).robot)
        .truth.at(static_cast<std::uint32_t>(key & 0xffffffffu));
  };
  for (const auto& [id, entry] : mapper.graph().factors()) {
    const auto* f = std::get_if<RangeFactor>(&entry.factor);
    if (!f) continue;
    (entry.weight > 0.5 ? out.kept : out.down).push_back(std::abs(f->error(truth_of(f->from), truth_of(f->to))));
  }
  return out;
}

void print_range_factors(const RangeOutcome& r) {
  const auto describe = [](std::vector<double> v) {
    if (v.empty()) return std::string("none");
    std::sort(v.begin(), v.end());
    char text[128];
    std::snprintf(text, sizeof text, "%zu, |error at truth| median %.3f m, p90 %.3f m, max %.3f m", v.size(),
                  v[v.size() / 2], v[v.size() * 9 / 10], v.back());
    return std::string(text);
  };
  std::printf("  range factors kept by GNC: %s; weighted zero: %s\n", describe(r.kept).c_str(), describe(r.down).c_str());
  std::printf("  ranges more than %.1f m off: %zu of %zu sent, %zu kept in the graph (rejection recall %.3f); of the "
              "factors GNC weighted down %zu of %zu (precision %.2f)\n",
              kBadRangeM, r.sent_bad, r.sent, r.kept_bad(), r.rejection_recall(), r.down_bad(), r.down.size(),
              r.gnc_precision());
}

void print_counters(const MapperCounters& c) {
  std::string rejections;
  for (const auto& [why, n] : c.verification_rejections) rejections += " " + why + " " + std::to_string(n);
  std::printf("  counters: %zu candidates, %zu verified (rejected:%s), loops intra %zu / inter %zu accepted, "
              "%zu / %zu rejected, %zu waiting, GNC loop outliers %zu; alignments by loops %zu (vetoed %zu), by "
              "ranges %zu of %zu attempts; ranges received %zu, added %zu, likely NLOS %zu, inconsistent %zu "
              "(untested %zu), gated %zu, GNC outliers %zu\n  last loop alignment: %s\n  last range alignment: %s\n",
              c.candidates, c.verified, rejections.c_str(), c.intra_accepted, c.inter_accepted, c.intra_rejected,
              c.inter_rejected, c.inter_waiting, c.gnc_loop_outliers, c.alignments, c.alignments_vetoed_by_ranges,
              c.range_alignments, c.range_alignment_attempts, c.ranges_received, c.ranges_added, c.ranges_likely_nlos,
              c.ranges_inconsistent, c.ranges_untested, c.ranges_gated, c.gnc_range_outliers, c.last_alignment.c_str(),
              c.last_range_alignment.c_str());
}

void print_joins(const std::vector<UpdateRecord>& records) {
  for (std::size_t i = 0; i < records.size(); ++i) {
    const std::size_t attempts_before = i > 0 ? records[i - 1].counters.range_alignment_attempts : 0;
    if (records[i].counters.range_alignment_attempts != attempts_before)
      std::printf("  t = %.0f s: range alignment attempt %zu: %s\n", records[i].time,
                  records[i].counters.range_alignment_attempts, records[i].counters.last_range_alignment.c_str());
    for (const std::string& line : records[i].update.alignment_log)
      if (line.rfind("range-guided", 0) == 0) std::printf("  t = %.0f s: %s\n", records[i].time, line.c_str());
    for (const std::uint16_t robot : records[i].update.newly_aligned) {
      const MapperCounters& before = i > 0 ? records[i - 1].counters : MapperCounters{};
      const MapperCounters& after = records[i].counters;
      std::printf("  t = %.0f s: robot %u joined (alignments by loops +%zu, by ranges +%zu; inter-robot loops "
                  "accepted before: %zu)\n",
                  records[i].time, robot, after.alignments - before.alignments,
                  after.range_alignments - before.range_alignments, before.inter_accepted);
    }
  }
}

/// A mission run through the server's mapper, with what the tests judge.
struct Outcome {
  std::unique_ptr<Mission> mission;
  std::unique_ptr<SwarmMapper> mapper;
  std::vector<UpdateRecord> records;
  LoopCheck loops;
  JointError error;
  RangeOutcome ranges;
};

// A loop whose translation is this far from the truth is false: the accepted true loops are off by
// centimetres (largest here 0.05-0.10 m), an alias by a tunnel segment (12 m) or a street.
constexpr double kFalseLoopM = 0.5;

Outcome run_mission(const char* name, const std::string& scenario, double duration, std::uint16_t first,
                    bool signal = true, const std::optional<std::string>& realism = {}) {
  Outcome o;
  o.mission = std::make_unique<Mission>(scenario, duration, first, OdometryNoise{}, 5, signal, realism);
  o.mapper = std::make_unique<SwarmMapper>(o.mission->server_config());
  o.records = o.mission->run(*o.mapper);
  o.mission->print_summary(name);
  print_joins(o.records);
  print_counters(o.mapper->counters());
  o.ranges = range_outcome(*o.mission, *o.mapper);
  print_range_factors(o.ranges);
  o.loops = check_loops(*o.mission, *o.mapper, kFalseLoopM);
  o.error = joint_error(*o.mission, o.mapper->estimates());
  std::printf("  loops in the graph (weight > 0): %zu inter-robot (%zu false, largest error %.3f m), %zu intra (%zu "
              "false); %zu aligned keyframes against the truth under one rigid transform: rmse %.3f m, max %.3f m\n",
              o.loops.inter, o.loops.inter_false, o.loops.inter_max_error_m, o.loops.intra, o.loops.intra_false,
              o.error.keyframes, o.error.rmse_m, o.error.max_m);
  for (const auto& [id, e] : o.error.rmse_by_robot)
    std::printf("  robot %u: rmse %.3f m, mean height error %+.3f m\n", id, e, o.error.mean_height_error_by_robot.at(id));
  return o;
}

bool aligned(const SwarmMapper& mapper, std::uint16_t robot) {
  for (const TrajectoryEstimate& e : mapper.estimates())
    if (e.robot == robot) return e.aligned;
  return false;
}

// Bounds on the joint estimate. The odometry alone is off by 0.2-0.8 m at the windows' ends
// (printed per robot), and nothing absolute corrects the world robot's own drift, so errors of a
// few decimetres are the physics; a wrong frame (an alias one 12 m tunnel segment along, a mirror
// of a range-only fit, another street) is off by metres to tens of metres.
constexpr double kJointRmseM = 0.4, kJointMaxM = 1.0;

// tunnel3, first 140 s (ground truth, positions within 4 m of another robot's earlier path):
// crawler1 and crawler2 pass each other's path in the junction chamber at t = 34-70 s; crawler2
// then drives west along the east tunnel, where crawler0 drove from t = 0, from t = 103 s (every
// segment alike: Scan Context aliases everywhere), and passes crawler0 at t = 126 s. UWB: crawler0
// and crawler1 in line of sight along the east tunnel for t < 17 s, crawler0 and crawler2 from
// t = 90 s; crawler1 and crawler2 only around the junction (elsewhere NLOS, dropped by their signal gap).
// The world moves to crawler1 and crawler2 (consistent loops at the junction). crawler0 shares
// only the straight east tunnel with them: its range alignment fixes its place along the axis but
// is weak across it and ambiguous, and its place candidates alias. It joins by range-guided loops
// (SwarmMapperConfig::guided_verifications): the loops verified where one of the alignment's
// minima puts it are consistent, where the other puts it they are not.
TEST(SwarmScenarios, Tunnel3NoFalseInterRobotLoopSurvives) {
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome o = run_mission("tunnel3", "tunnel3.yaml", 140.0, 1);
  const MapperCounters& c = o.mapper->counters();
  // The verification was exercised on the aliases: most candidates were refused as degenerate.
  EXPECT_GT(c.verified, 300u);
  ASSERT_TRUE(c.verification_rejections.count("degenerate"));
  EXPECT_GT(c.verification_rejections.at("degenerate"), c.verified / 2);
  // True loops were accepted (the junction), none false.
  EXPECT_TRUE(aligned(*o.mapper, 2)) << c.last_alignment;
  EXPECT_TRUE(aligned(*o.mapper, 0)) << c.last_range_alignment;
  EXPECT_EQ(c.range_guided_alignments, 1u);
  EXPECT_EQ(o.error.keyframes, c.keyframes);  // all of them aligned
  EXPECT_GT(o.loops.inter, 0u);
  EXPECT_EQ(o.loops.inter_false, 0u);
  EXPECT_EQ(o.loops.intra_false, 0u);
  EXPECT_LT(o.error.rmse_m, kJointRmseM);
  EXPECT_LT(o.error.max_m, kJointMaxM);
  std::printf("tunnel3 test: %.1f s\n", seconds_since(t0));
}

// ugv3_campus, first 140 s: ugv2 drives ugv0's street x = -60 from t = 96 s (ugv0 was there at
// t = 29-60 s); ugv1 drives ugv2's street x = 0 from t = 112 s (ugv2 was there at t = 0-20 s).
// The next meeting (ugv0 and ugv1, t = 147 s) is left out. UWB in line of sight: ugv0 with ugv1 and
// with ugv2 for the first 15 s, ugv0 and ugv1 again from t = 120 s; the buildings block the rest.
TEST(SwarmScenarios, Campus3EveryRobotJoinsTheWorldFrame) {
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome o = run_mission("ugv3_campus", "ugv3_campus.yaml", 140.0, 0);
  const MapperCounters& c = o.mapper->counters();
  for (const std::uint16_t robot : {0, 1, 2}) EXPECT_TRUE(aligned(*o.mapper, robot)) << "robot " << robot;
  EXPECT_EQ(o.error.keyframes, c.keyframes);  // all of them aligned
  EXPECT_EQ(o.loops.inter_false, 0u);
  EXPECT_LT(o.error.rmse_m, kJointRmseM);
  EXPECT_LT(o.error.max_m, kJointMaxM);
  // Most ranges are blocked by the buildings; their radio's signal gap keeps them out (1 of 1681 kept).
  EXPECT_GT(o.ranges.sent_bad, 1000u);
  EXPECT_GT(o.ranges.rejection_recall(), 0.99);
  std::printf("ugv3_campus test: %.1f s\n", seconds_since(t0));
}

// The same with radios that report no signal fields (many do not, or their driver drops them):
// nothing flags the blocked ranges, so the chi-square gate, the range alignment's consistency and
// GNC alone must keep them out of the result.
TEST(SwarmScenarios, Campus3WithoutSignalFieldsTheBlockedRangesStayOut) {
  const Outcome o = run_mission("ugv3_campus, radios without signal fields", "ugv3_campus.yaml", 140.0, 0, false);
  const MapperCounters& c = o.mapper->counters();
  EXPECT_EQ(c.ranges_likely_nlos, 0u);
  for (const std::uint16_t robot : {0, 1, 2}) EXPECT_TRUE(aligned(*o.mapper, robot)) << "robot " << robot;
  EXPECT_EQ(o.error.keyframes, c.keyframes);
  EXPECT_EQ(o.loops.inter_false, 0u);
  EXPECT_LT(o.error.rmse_m, kJointRmseM);
  EXPECT_LT(o.error.max_m, kJointMaxM);
  EXPECT_GT(o.ranges.sent_bad, 100u);  // the buildings block most ranges: there is something to reject
  EXPECT_GT(o.ranges.rejection_recall(), 0.99);
}

// The same campus in its hard preset (sim::hard_realism()): people and vehicles on and between
// the streets, in the clouds and blocking ranges, porous tree crowns, a stated LiDAR extrinsic
// that is off, ground vibration. (The odometry is modelled here, so the LiDAR clock offset and the
// IMU errors reach only the missions that run the front end.)
TEST(SwarmScenarios, HardCampus3EveryRobotJoinsAndNoFalseLoopIsAccepted) {
  const Outcome o = run_mission("ugv3_campus, realism hard", "ugv3_campus.yaml", 140.0, 0, true, "hard");
  const MapperCounters& c = o.mapper->counters();
  for (const std::uint16_t robot : {0, 1, 2}) EXPECT_TRUE(aligned(*o.mapper, robot)) << "robot " << robot;
  EXPECT_EQ(o.error.keyframes, c.keyframes);
  EXPECT_GT(o.loops.inter, 0u);
  EXPECT_EQ(o.loops.inter_false, 0u);
  EXPECT_EQ(o.loops.intra_false, 0u);
  EXPECT_LT(o.error.rmse_m, kJointRmseM);
  EXPECT_LT(o.error.max_m, kJointMaxM);
}

// archway3, first 145 s: the robots drive nearly straight across open ground, out of each other's
// 80 m UWB range until t = 60 s (rover2 with rover0 and rover1) and t = 90 s (rover0 with
// rover1), then in line of sight. Their paths cross once each: rover2 crosses rover0's at
// t = 119-122 s (rover0 was there at t = 108 s), rover1 crosses rover0's at t = 136-142 s (rover0
// at t = 130 s). One run for both tests.
const Outcome& archway() {
  static const Outcome o = run_mission("archway3", "archway3.yaml", 145.0, 0);
  return o;
}

TEST(SwarmScenarios, Archway3EveryRobotJoinsAndFitsTheTruth) {
  const Outcome& o = archway();
  for (const std::uint16_t robot : {0, 1, 2}) EXPECT_TRUE(aligned(*o.mapper, robot)) << "robot " << robot;
  EXPECT_EQ(o.loops.inter_false, 0u);
  EXPECT_LT(o.error.rmse_m, kJointRmseM);
  EXPECT_LT(o.error.max_m, kJointMaxM);
}

TEST(SwarmScenarios, Archway3RangesJoinTheRobotsBeforeAnyInterRobotLoop) {
  const Outcome& o = archway();
  std::size_t first_loop = o.records.size();  // the update that accepted the first inter-robot loop
  for (std::size_t i = 0; i < o.records.size() && first_loop == o.records.size(); ++i)
    if (o.records[i].counters.inter_accepted > 0) first_loop = i;
  ASSERT_LT(first_loop, o.records.size()) << "no inter-robot loop in the window: the order says nothing";
  std::printf("archway3: first inter-robot loop accepted at t = %.0f s\n", o.records[first_loop].time);
  for (const std::uint16_t robot : {1, 2}) {
    std::size_t joined = o.records.size();
    for (std::size_t i = 0; i < o.records.size() && joined == o.records.size(); ++i)
      for (const std::uint16_t r : o.records[i].update.newly_aligned)
        if (r == robot) joined = i;
    ASSERT_LT(joined, o.records.size()) << "robot " << robot << " never joined";
    const MapperCounters& before = joined > 0 ? o.records[joined - 1].counters : MapperCounters{};
    const MapperCounters& after = o.records[joined].counters;
    // That update's joins came from ranges only (each join counts once, by loops or by ranges).
    EXPECT_GE(after.range_alignments - before.range_alignments, 1u) << "robot " << robot;
    EXPECT_EQ(after.alignments, before.alignments)
        << "robot " << robot << " joined at t = " << o.records[joined].time << " s by loops: " << after.last_alignment;
    EXPECT_EQ(before.inter_accepted, 0u) << "robot " << robot << " joined after the first inter-robot loop";
  }
}

// The robot that reaches the server first gives the world frame; the network decides which. The
// tests above each take one order; here the others. With crawler0 or crawler2 first, crawler0's
// range-guided loops at t = 134 s still fit with different frames; the retry after it drove on
// takes one at t = 143 s, so tunnel3 runs 150 s here.
void expect_every_robot_joins(const char* name, const std::string& scenario, double duration,
                              std::initializer_list<std::uint16_t> firsts) {
  for (const std::uint16_t first : firsts) {
    SCOPED_TRACE(std::string(name) + ", robot " + std::to_string(first) + " first");
    const Outcome o = run_mission(name, scenario, duration, first);
    const MapperCounters& c = o.mapper->counters();
    for (const std::uint16_t robot : {0, 1, 2})
      EXPECT_TRUE(aligned(*o.mapper, robot)) << "robot " << robot << ": " << c.last_alignment << "; "
                                             << c.last_range_alignment;
    EXPECT_EQ(o.error.keyframes, c.keyframes);
    EXPECT_EQ(o.loops.inter_false, 0u);
    EXPECT_EQ(o.loops.intra_false, 0u);
    EXPECT_LT(o.error.rmse_m, kJointRmseM);
    EXPECT_LT(o.error.max_m, kJointMaxM);
  }
}

TEST(SwarmScenarios, Tunnel3EveryRobotJoinsWhicheverComesFirst) {
  expect_every_robot_joins("tunnel3", "tunnel3.yaml", 150.0, {0, 2});
}
TEST(SwarmScenarios, Campus3EveryRobotJoinsWhicheverComesFirst) {
  expect_every_robot_joins("ugv3_campus", "ugv3_campus.yaml", 140.0, {1, 2});
}
TEST(SwarmScenarios, Archway3EveryRobotJoinsWhicheverComesFirst) {
  expect_every_robot_joins("archway3", "archway3.yaml", 145.0, {1, 2});
}

}  // namespace
}  // namespace colrio::backend
