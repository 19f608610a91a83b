#include "robot_node.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <random>

#include <spdlog/spdlog.h>

#include <colrio/codec/cloud_codec.hpp>
#include <colrio/msgs/convert.hpp>
#include <colrio/qos/node_status.hpp>

#include "keyframe_generator.hpp"

namespace colrio::robot {

namespace dds = eprosima::fastdds::dds;
using namespace std::chrono_literals;

namespace {
std::uint32_t new_session_id() {
  std::random_device device;
  const auto now = static_cast<std::uint64_t>(std::chrono::system_clock::now().time_since_epoch().count());
  std::uint32_t id = device() ^ static_cast<std::uint32_t>(now) ^ static_cast<std::uint32_t>(now >> 32);
  return id == 0 ? 1 : id;
}
}  // namespace

RobotNode::RobotNode(RobotConfig config) : config_(std::move(config)), session_id_(new_session_id()) {
  if (!config_.out_dir.empty()) {
    std::filesystem::create_directories(config_.out_dir);
    corrections_csv_.open(config_.out_dir + "/corrections.csv");
    if (!corrections_csv_) throw std::runtime_error("cannot write to output directory '" + config_.out_dir + "'");
    corrections_csv_ << "robot_id,session_id,version,aligned,poses\n";
  }
  config_.dds.name = "robot_node_" + std::to_string(config_.robot_id);
  participant_ = qos::create_participant(config_.dds);
  publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (!publisher_ || !subscriber_) throw qos::QosError("cannot create publisher or subscriber");
  keyframes_ = std::make_unique<qos::Writer<msgs::Keyframe, msgs::KeyframePubSubType>>(
      participant_, publisher_, qos::topic::kKeyframe, qos::profile::kKeyframeWriter, traffic_,
      qos::keyframe_flow_limited(config_.dds) ? qos::kKeyframeFlowController : nullptr);
  ranges_ = std::make_unique<qos::Writer<msgs::RangeBatch, msgs::RangeBatchPubSubType>>(
      participant_, publisher_, qos::topic::kRange, qos::profile::kRangeWriter, traffic_);
  status_ = std::make_unique<qos::Writer<msgs::NodeStatus, msgs::NodeStatusPubSubType>>(
      participant_, publisher_, qos::topic::kStatus, qos::profile::kStatusWriter, traffic_);
  corrections_ = std::make_unique<qos::Reader<msgs::Correction, msgs::CorrectionPubSubType>>(
      participant_, subscriber_, qos::topic::correction(config_.robot_id), qos::profile::kCorrectionReader,
      traffic_, 16);
  correction_thread_ = std::thread([this] { correction_worker(); });
  // The keyframe writer's liveliness is MANUAL_BY_TOPIC (see qos/colrio_profiles.xml): assert it at
  // a quarter of the 2 s lease, from a thread of its own so a busy source never lets it lapse.
  liveliness_thread_ = std::thread([this] {
    while (!workers_stop_) {
      keyframes_->raw()->assert_liveliness();
      for (int i = 0; i < 5 && !workers_stop_; ++i) std::this_thread::sleep_for(100ms);
    }
  });
  spdlog::info("robot {}: session {}, domain {}, transport {}", config_.robot_id, session_id_,
               config_.dds.domain_id, config_.dds.transport);
}

RobotNode::~RobotNode() {
  workers_stop_ = true;
  if (correction_thread_.joinable()) correction_thread_.join();
  if (liveliness_thread_.joinable()) liveliness_thread_.join();
  corrections_.reset();
  keyframes_.reset();
  ranges_.reset();
  status_.reset();
  qos::destroy_participant(participant_);
}

void RobotNode::correction_worker() {
  qos::Received<msgs::Correction> item;
  while (!workers_stop_) {
    if (!corrections_->pop(item, 100ms)) continue;
    const auto& c = item.msg;
    ++corrections_received_;
    if (corrections_csv_.is_open()) {  // every correction received, also one that is not ours
      corrections_csv_ << c.robot_id() << ',' << c.session_id() << ',' << c.version() << ',' << int(c.aligned())
                       << ',' << c.poses().size() << '\n';
      corrections_csv_.flush();
    }
    if (c.robot_id() != config_.robot_id) {
      ++foreign_corrections_;
      spdlog::error("robot {}: received a correction for robot {}; ignored", config_.robot_id, c.robot_id());
      continue;
    }
    if (c.session_id() != session_id_) continue;  // for an earlier run of this robot
    if (c.aligned() && !msgs::is_valid(c.world_T_odom())) {
      spdlog::warn("robot {}: correction {} has an invalid world_T_odom; ignored", config_.robot_id, c.version());
      continue;
    }
    std::lock_guard<std::mutex> lock(correction_mutex_);
    aligned_ = c.aligned();
    if (aligned_) world_T_odom_ = msgs::to_eigen(c.world_T_odom());
    spdlog::debug("robot {}: correction {} (aligned {})", config_.robot_id, c.version(), c.aligned());
  }
}

void RobotNode::publish_status() {
  msgs::NodeStatus s = qos::make_node_status(config_.robot_id, session_id_, process_, traffic_);
  auto add = [&s](const char* name, std::uint64_t value) { qos::add_counter(s, name, value); };
  add("keyframes_sent", keyframes_sent_);
  add("write_failures", write_failures_);
  add("corrections_received", corrections_received_);
  add("foreign_corrections", foreign_corrections_);
  add("correction_queue", corrections_->queued());
  status_->write(s);
}

void RobotNode::publish_generated(const std::atomic<bool>& stop) {
  const KeyframeGenerator generator(config_.robot_id, config_.generator);
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / config_.generator.rate_hz));
  auto next = std::chrono::steady_clock::now();
  auto next_status = next;
  codec::EncodeOptions raw;
  raw.codec = codec::Codec::kRawFloat32;

  for (std::uint32_t i = 0; i < config_.generator.keyframes && !stop; ++i) {
    const GeneratedKeyframe g = generator.make(i);
    msgs::Keyframe kf;
    kf.schema_version(msgs::KEYFRAME_SCHEMA_VERSION);
    kf.robot_id(config_.robot_id);
    kf.session_id(session_id_);
    kf.index(g.index);
    kf.stamp(g.stamp);
    kf.odom_T_body(msgs::to_msg(g.odom_T_body));
    kf.prev_T_body(msgs::to_msg(g.prev_T_body));
    Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Zero();
    cov.diagonal() << 1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4;
    kf.relative_covariance(msgs::to_msg(cov));
    kf.gravity_body({0.0, 0.0, -1.0});
    kf.cloud(codec::encode_cloud(g.cloud, raw));
    kf.cloud_codec(static_cast<std::uint8_t>(raw.codec));
    kf.cloud_step_m(0.0f);
    kf.cloud_point_count(static_cast<std::uint32_t>(g.cloud.size()));
    if (keyframes_->write(kf)) {
      ++keyframes_sent_;
    } else {
      ++write_failures_;
      spdlog::error("robot {}: keyframe {} could not be written", config_.robot_id, i);
    }

    msgs::RangeBatch batch;
    batch.schema_version(msgs::RANGE_BATCH_SCHEMA_VERSION);
    batch.robot_id(config_.robot_id);
    batch.session_id(session_id_);
    batch.batch_index(i);
    for (const auto& r : g.ranges) {
      msgs::Range range;
      range.stamp(g.stamp);
      range.from_node(config_.robot_id);
      range.to_node(r.peer);
      range.distance_m(r.distance_m);
      range.quality(1.0f);
      range.keyframe_index(i);
      range.keyframe_T_body(msgs::to_msg(Eigen::Isometry3d::Identity()));
      batch.ranges().push_back(range);
    }
    if (!batch.ranges().empty() && !ranges_->write(batch)) ++write_failures_;

    if (std::chrono::steady_clock::now() >= next_status) {
      publish_status();
      next_status += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(config_.status_period_s));
    }
    next += period;
    // Sleep in short steps so a signal stops even a slow generator promptly.
    for (auto now = std::chrono::steady_clock::now(); !stop && now < next; now = std::chrono::steady_clock::now())
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(50ms, next - now));
  }
  spdlog::info("robot {}: published {} keyframes", config_.robot_id, keyframes_sent_.load());
}

void RobotNode::run(const std::atomic<bool>& stop) {
  publish_generated(stop);
  // Stay up: the keyframe writer's transient-local history is how a restarted server recovers.
  while (!stop) {
    publish_status();
    for (int i = 0; i < 20 && !stop; ++i) std::this_thread::sleep_for(std::chrono::duration<double>(config_.status_period_s / 20));
  }
  spdlog::info("robot {}: stopping", config_.robot_id);
}

}  // namespace colrio::robot
