#include "central_server.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iomanip>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <colrio/backend/swarm_mapper.hpp>
#include <colrio/bag/dataset_setup.hpp>
#include <colrio/io/dataset.hpp>
#include <colrio/io/pcd.hpp>
#include <colrio/io/trajectory.hpp>
#include <colrio/msgs/convert.hpp>
#include <colrio/place/descriptor_message.hpp>
#include <colrio/qos/node_status.hpp>
#include <colrio/qos/traffic_report.hpp>

namespace colrio::server {

namespace dds = eprosima::fastdds::dds;
using namespace std::chrono_literals;

namespace {
// Poses per correction: the newest keyframes only. The robot uses the newest as a prior and
// world_T_odom for the rest, so a longer list would only grow the downlink with the mission.
constexpr std::size_t kCorrectionPoses = 16;
}  // namespace

CentralServer::CentralServer(ServerConfig config) : config_(std::move(config)) {
  backend::SwarmMapperConfig mapper;
  mapper.loops = config_.loops;
  mapper.ranges = config_.ranges;
  if (config_.uwb_min_quality) mapper.min_quality = static_cast<float>(*config_.uwb_min_quality);
  // Calibration only: antenna lever arms and the LiDAR's origin, from a dataset or a bag's setup.
  std::vector<io::RobotInfo> calibrated;
  if (!config_.dataset_dir.empty() && !config_.setup_file.empty())
    throw std::runtime_error("give the robots' calibration by a dataset or by a setup file, not both");
  if (!config_.dataset_dir.empty()) calibrated = io::read_metadata(config_.dataset_dir).robots;
  if (!config_.setup_file.empty())
    for (const auto& robot : bag::read_setup(config_.setup_file).robots) calibrated.push_back(robot.info);
  for (const auto& robot : calibrated) config_.antennas[static_cast<std::uint16_t>(robot.id)] = robot.antenna;
  if (!calibrated.empty()) mapper.verification.sensor_origin = calibrated.front().body_T_lidar.translation();
  mapper.antennas = config_.antennas;
  mapper_ = std::make_unique<backend::SwarmMapper>(mapper);
  std::filesystem::create_directories(config_.out_dir);
  journal_.open(config_.out_dir + "/keyframes.csv");
  status_csv_.open(config_.out_dir + "/status.csv");
  nodes_csv_.open(config_.out_dir + "/nodes.csv");
  if (!journal_ || !status_csv_ || !nodes_csv_)
    throw std::runtime_error("cannot write to output directory '" + config_.out_dir + "'");
  journal_ << "robot_id,session_id,index,stamp,cloud_bytes,points,transit_ms\n";
  status_csv_ << "uptime_s,topic,bytes_sent,samples_sent,bytes_received,samples_received\n";
  nodes_csv_ << "server_uptime_s,node_id,session_id,node_uptime_s,cpu_percent,rss_bytes,topic,bytes_sent,"
                "samples_sent,bytes_received,samples_received\n";

  participant_ = qos::create_participant(config_.dds);
  publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (!publisher_ || !subscriber_) throw qos::QosError("cannot create publisher or subscriber");

  status_ = std::make_unique<qos::Writer<msgs::NodeStatus, msgs::NodeStatusPubSubType>>(
      participant_, publisher_, qos::topic::kStatus, qos::profile::kStatusWriter, traffic_);
  node_status_ = std::make_unique<qos::Reader<msgs::NodeStatus, msgs::NodeStatusPubSubType>>(
      participant_, subscriber_, qos::topic::kStatus, qos::profile::kStatusReader, traffic_, 256);
  ranges_ = std::make_unique<qos::Reader<msgs::RangeBatch, msgs::RangeBatchPubSubType>>(
      participant_, subscriber_, qos::topic::kRange, qos::profile::kRangeReader, traffic_, config_.queue_capacity);
  keyframes_ = std::make_unique<qos::Reader<msgs::Keyframe, msgs::KeyframePubSubType>>(
      participant_, subscriber_, qos::topic::kKeyframe, qos::profile::kKeyframeReader, traffic_,
      config_.queue_capacity, [this](const dds::LivelinessChangedStatus& s) {
        std::lock_guard<std::mutex> lock(events_mutex_);
        if (events_.size() < 1024)
          events_.push_back({s.last_publication_handle, s.alive_count_change, s.not_alive_count_change});
      });

  keyframe_thread_ = std::thread([this] { keyframe_worker(); });
  range_thread_ = std::thread([this] { range_worker(); });
  backend_thread_ = std::thread([this] { backend_worker(); });
  spdlog::info("central_server: domain {}, transport {}, output '{}'", config_.dds.domain_id,
               config_.dds.transport, config_.out_dir);
}

CentralServer::~CentralServer() {
  workers_stop_ = true;
  if (keyframe_thread_.joinable()) keyframe_thread_.join();
  if (range_thread_.joinable()) range_thread_.join();
  if (backend_thread_.joinable()) backend_thread_.join();
  keyframes_.reset();
  ranges_.reset();
  node_status_.reset();
  status_.reset();
  corrections_.clear();
  qos::destroy_participant(participant_);
}

void CentralServer::reject(const char* what, std::uint16_t robot, std::uint32_t index, const Problem& problem) {
  ++rejections_[static_cast<std::size_t>(problem.reason)];
  spdlog::warn("rejected {} robot={} index={} reason={}: {}", what, robot, index, to_string(problem.reason),
               problem.detail);
}

void CentralServer::keyframe_worker() {
  qos::Received<msgs::Keyframe> item;
  while (!workers_stop_) {
    if (!keyframes_->pop(item, 100ms)) continue;
    const auto& kf = item.msg;
    backend::MapperKeyframe m;
    if (!accept_keyframe(item, m.cloud)) continue;

    // For the back-end: the cloud (decoded once, by the validation) and the descriptor, which a
    // keyframe may lack or carry in another shape; then it is kept aside from place recognition.
    m.robot = kf.robot_id();
    m.session = kf.session_id();
    m.index = kf.index();
    m.stamp = kf.stamp();
    m.odom_T_body = msgs::to_eigen(kf.odom_T_body());
    m.relative_covariance = Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(kf.relative_covariance().data());
    if (!kf.descriptor().empty()) {
      codec::QuantizedDescriptor d;
      d.rows = kf.descriptor_rows();
      d.cols = kf.descriptor_cols();
      d.scale = kf.descriptor_scale();
      d.values = kf.descriptor();
      std::string error;
      m.descriptor = place::try_from_message(d, place::ScanContextParams{}, &error);
      if (!m.descriptor) spdlog::warn("robot {} keyframe {}: descriptor kept aside: {}", m.robot, m.index, error);
    }
    std::lock_guard<std::mutex> backend_lock(backend_mutex_);
    backend_keyframes_.push_back(std::move(m));
  }
}

bool CentralServer::accept_keyframe(const qos::Received<msgs::Keyframe>& item, geometry::PointCloud& cloud) {
  const auto& kf = item.msg;
  auto problem = validate(kf, config_.limits, &cloud);
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (!problem) problem = store_.insert(kf);
  if (problem) {
    reject("keyframe", kf.robot_id(), kf.index(), *problem);
    return false;
  }
  writer_robot_[item.publication] = kf.robot_id();
  RobotState& robot = robots_[kf.robot_id()];
  const bool joined = !robot.joined;
  robot.joined = true;
  if (joined) {
    spdlog::info("robot {} joined (session {})", kf.robot_id(), kf.session_id());
  } else if (!robot.alive) {
    spdlog::info("robot {} is back (session {})", kf.robot_id(), kf.session_id());
  } else if (robot.session_id != kf.session_id()) {
    spdlog::info("robot {} started a new session {}", kf.robot_id(), kf.session_id());
  }
  if (joined || robot.session_id != kf.session_id()) robot.correction_due = true;
  robot.alive = true;
  robot.session_id = kf.session_id();
  journal_ << kf.robot_id() << ',' << kf.session_id() << ',' << kf.index() << ',' << std::setprecision(17)
           << kf.stamp() << ',' << kf.cloud().size() << ',' << kf.cloud_point_count() << ','
           << std::setprecision(6) << static_cast<double>(item.transit_ns) * 1e-6 << '\n';
  journal_.flush();  // the journal must survive a SIGKILL
  return true;
}

void CentralServer::range_worker() {
  qos::Received<msgs::RangeBatch> item;
  while (!workers_stop_) {
    if (!ranges_->pop(item, 100ms)) continue;
    const auto problem = validate(item.msg, config_.limits);
    std::lock_guard<std::mutex> lock(state_mutex_);
    if (problem) {
      reject("range batch", item.msg.robot_id(), item.msg.batch_index(), *problem);
      continue;
    }
    ++range_batches_;
    range_count_ += item.msg.ranges().size();
    robots_[item.msg.robot_id()].ranges_accepted += item.msg.ranges().size();
    std::lock_guard<std::mutex> backend_lock(backend_mutex_);
    for (const auto& r : item.msg.ranges()) {
      backend::MapperRange m;
      m.robot = item.msg.robot_id();
      m.session = item.msg.session_id();
      m.peer = r.to_node();
      m.stamp = r.stamp();
      m.distance = r.distance_m();
      m.quality = r.quality();
      m.keyframe_index = r.keyframe_index();
      m.keyframe_T_body = msgs::to_eigen(r.keyframe_T_body());
      backend_ranges_.push_back(m);
    }
  }
}

void CentralServer::feed_mapper(std::deque<backend::MapperKeyframe>& keyframes,
                                std::deque<backend::MapperRange>& ranges) {
  for (auto& kf : keyframes) {
    try {
      mapper_->add_keyframe(std::move(kf));
    } catch (const std::exception& e) {
      spdlog::warn("back-end: keyframe not added: {}", e.what());
    }
  }
  for (const auto& r : ranges) mapper_->add_range(r);
  keyframes.clear();
  ranges.clear();
}

void CentralServer::backend_worker() {
  auto next = std::chrono::steady_clock::now();
  std::deque<backend::MapperKeyframe> keyframes;
  std::deque<backend::MapperRange> ranges;
  std::size_t logged_loops = 0;
  while (!workers_stop_) {
    std::this_thread::sleep_for(20ms);
    if (std::chrono::steady_clock::now() < next) continue;
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(config_.update_period_s));
    {
      std::lock_guard<std::mutex> lock(backend_mutex_);
      keyframes.swap(backend_keyframes_);
      ranges.swap(backend_ranges_);
    }
    if (keyframes.empty() && ranges.empty()) continue;
    feed_mapper(keyframes, ranges);
    const backend::MapperUpdate u = mapper_->update();
    for (const auto robot : u.newly_aligned) spdlog::info("back-end: robot {} joined the world frame", robot);
    const auto& c = mapper_->counters();
    for (const std::string& line : u.alignment_log) spdlog::info("back-end: {}", line);
    const std::size_t loops = c.intra_accepted + c.inter_accepted;
    if (loops != logged_loops || u.solve_ms > 500.0) {
      spdlog::info("back-end: {} keyframes, loops intra {} / inter {} accepted, {} / {} rejected, {} GNC outliers, "
                   "{} ranges ({} GNC outliers), solve {:.0f} ms, loops {:.0f} ms",
                   c.keyframes, c.intra_accepted, c.inter_accepted, c.intra_rejected, c.inter_rejected,
                   c.gnc_loop_outliers, c.ranges_added, c.gnc_range_outliers, u.solve_ms, u.loops_ms);
      logged_loops = loops;
    }
    auto estimates = mapper_->estimates();
    std::lock_guard<std::mutex> lock(backend_mutex_);
    estimates_ = std::move(estimates);
    ++estimates_version_;
  }
}

void CentralServer::handle_liveliness_events() {
  std::deque<LivelinessEvent> events;
  {
    std::lock_guard<std::mutex> lock(events_mutex_);
    events.swap(events_);
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  for (const auto& e : events) {
    const auto it = writer_robot_.find(e.writer);
    spdlog::debug("liveliness: writer {} alive {:+d} not alive {:+d}", it == writer_robot_.end() ? -1 : int(it->second),
                  e.alive_change, e.not_alive_change);
    if (it == writer_robot_.end()) continue;  // a writer that has sent nothing yet
    RobotState& robot = robots_[it->second];
    // A lost lease raises not_alive; a writer whose participant vanished is removed (alive -1).
    if ((e.not_alive_change > 0 || e.alive_change < 0) && robot.alive) {
      robot.alive = false;
      spdlog::info("robot {} left ({})", it->second, e.not_alive_change > 0 ? "liveliness lost" : "writer gone");
    } else if (e.alive_change > 0 && !robot.alive) {
      robot.alive = true;
      spdlog::info("robot {} is back (liveliness regained)", it->second);
    }
  }
}

void CentralServer::publish_corrections() {
  std::vector<msgs::Correction> due;
  {
    // Lock order everywhere: state, then back-end (the workers take them so).
    std::lock_guard<std::mutex> lock(state_mutex_);
    std::lock_guard<std::mutex> backend_lock(backend_mutex_);
    if (estimates_version_ != published_version_) {  // new estimates: every joined robot gets one
      published_version_ = estimates_version_;
      for (auto& [id, robot] : robots_) robot.correction_due = robot.correction_due || robot.joined;
    }
    for (auto& [id, robot] : robots_) {
      if (!robot.joined || !robot.correction_due) continue;
      robot.correction_due = false;
      msgs::Correction c;
      c.schema_version(msgs::CORRECTION_SCHEMA_VERSION);
      c.robot_id(id);
      c.session_id(robot.session_id);
      c.version(++robot.correction_version);
      c.aligned(false);  // until the back-end has placed this session in the world frame
      c.world_T_odom(msgs::to_msg(Eigen::Isometry3d::Identity()));
      for (const auto& e : estimates_) {
        if (e.robot != id || e.session != robot.session_id) continue;
        c.aligned(e.aligned);
        c.world_T_odom(msgs::to_msg(e.world_T_odom));
        const std::size_t first = e.indices.size() > kCorrectionPoses ? e.indices.size() - kCorrectionPoses : 0;
        for (std::size_t i = first; i < e.indices.size(); ++i) {
          msgs::KeyframePose p;
          p.index(e.indices[i]);
          p.world_T_body(msgs::to_msg(e.world_T_body[i]));
          c.poses().push_back(p);
        }
      }
      due.push_back(std::move(c));
    }
  }
  for (auto& c : due) {
    auto& writer = corrections_[c.robot_id()];
    if (!writer)
      writer = std::make_unique<qos::Writer<msgs::Correction, msgs::CorrectionPubSubType>>(
          participant_, publisher_, qos::topic::correction(c.robot_id()), qos::profile::kCorrectionWriter, traffic_);
    if (!writer->write(c)) spdlog::warn("correction for robot {} could not be written", c.robot_id());
  }
}

void CentralServer::publish_status() {
  msgs::NodeStatus s = qos::make_node_status(msgs::SERVER_NODE_ID, 0, process_, traffic_);
  for (const auto& t : traffic_.snapshot())
    status_csv_ << std::fixed << std::setprecision(3) << s.uptime_s() << ',' << t.topic << ',' << t.bytes_sent
                << ',' << t.samples_sent << ',' << t.bytes_received << ',' << t.samples_received << '\n';
  status_csv_.flush();
  auto add = [&s](const std::string& name, std::uint64_t value) { qos::add_counter(s, name, value); };
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    add("keyframes", store_.total_keyframes());
    add("range_batches", range_batches_);
    add("ranges", range_count_);
    std::uint64_t alive = 0;
    for (const auto& [id, r] : robots_) alive += r.alive ? 1 : 0;
    add("robots_alive", alive);
    add("robots_known", store_.robots().size());
    for (std::size_t i = 0; i < rejections_.size(); ++i)
      if (rejections_[i]) add(std::string("rejected.") + to_string(static_cast<Rejection>(i)), rejections_[i]);
  }
  add("keyframe_queue", keyframes_->queued());
  qos::add_link_counters(s, qos::participant_link(participant_).get());
  status_->write(s);
}

// Every node's own traffic counters over time (robots count what they send and receive), so
// reports can plot uplink and downlink per robot. Best effort: a lost status only thins the curve.
void CentralServer::record_node_statuses() {
  qos::Received<msgs::NodeStatus> item;
  while (node_status_->pop(item, std::chrono::milliseconds(0))) {
    const auto& s = item.msg;
    if (s.schema_version() != msgs::NODE_STATUS_SCHEMA_VERSION || s.node_id() == msgs::SERVER_NODE_ID) continue;
    for (const auto& t : s.traffic())
      nodes_csv_ << std::fixed << std::setprecision(3) << process_.uptime_s() << ',' << s.node_id() << ','
                 << s.session_id() << ',' << s.uptime_s() << ',' << s.cpu_percent() << ',' << s.rss_bytes() << ','
                 << t.topic() << ',' << t.bytes_sent() << ',' << t.samples_sent() << ',' << t.bytes_received() << ','
                 << t.samples_received() << '\n';
  }
  nodes_csv_.flush();
}

void CentralServer::run(const std::atomic<bool>& stop) {
  auto next_status = std::chrono::steady_clock::now();
  while (!stop) {
    handle_liveliness_events();
    publish_corrections();
    record_node_statuses();
    if (std::chrono::steady_clock::now() >= next_status) {
      publish_status();
      next_status += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(config_.status_period_s));
    }
    std::this_thread::sleep_for(50ms);
  }
  if (const auto link = qos::participant_link(participant_))
    spdlog::info("central_server: impaired link: {}", qos::describe_link(*link));
  spdlog::info("central_server: stopping");
  workers_stop_ = true;
  keyframe_thread_.join();
  range_thread_.join();
  backend_thread_.join();
  // The last keyframes and ranges the workers took in, then the final update and whole-graph solve.
  feed_mapper(backend_keyframes_, backend_ranges_);
  mapper_->finish();
  write_outputs();
}

void CentralServer::write_outputs() {
  std::lock_guard<std::mutex> lock(state_mutex_);
  nlohmann::json summary;
  summary["keyframes"] = store_.total_keyframes();
  summary["range_batches"] = range_batches_;
  summary["ranges"] = range_count_;
  nlohmann::json rejected = nlohmann::json::object();
  for (std::size_t i = 0; i < rejections_.size(); ++i)
    if (rejections_[i]) rejected[to_string(static_cast<Rejection>(i))] = rejections_[i];
  summary["rejected"] = rejected;
  summary["traffic"] = qos::traffic_json(traffic_);
  summary["link"] = qos::link_json(qos::participant_link(participant_).get());
  summary["uptime_s"] = process_.uptime_s();
  const auto estimates = mapper_->estimates();
  const auto& mc = mapper_->counters();
  nlohmann::json odometry_scales = nlohmann::json::object();  // robot id -> scale
  for (const auto& [robot, scale] : mc.odometry_information_scale) odometry_scales[std::to_string(robot)] = scale;
  summary["backend"] = {{"loops",
                         {{"candidates", mc.candidates},
                          {"verified", mc.verified},
                          {"skipped_near_loop", mc.skipped_near_loop},
                          {"verification_rejections", mc.verification_rejections},
                          {"intra_accepted", mc.intra_accepted},
                          {"intra_rejected", mc.intra_rejected},
                          {"inter_accepted", mc.inter_accepted},
                          {"inter_rejected", mc.inter_rejected},
                          {"inter_waiting", mc.inter_waiting},
                          {"gnc_outliers", mc.gnc_loop_outliers}}},
                        {"ranges",
                         {{"received", mc.ranges_received},
                          {"added", mc.ranges_added},
                          {"low_quality", mc.ranges_low_quality},
                          {"too_short", mc.ranges_too_short},
                          {"invalid", mc.ranges_invalid},
                          {"gated", mc.ranges_gated},
                          {"thinned", mc.ranges_thinned},
                          {"unsampled", mc.ranges_unsampled},
                          {"unplaceable", mc.ranges_unplaceable},
                          {"waiting", mc.ranges_waiting},
                          {"waiting_for_alignment", mc.ranges_waiting_for_alignment},
                          {"gnc_outliers", mc.gnc_range_outliers}}},
                        {"keyframes_without_descriptor", mc.keyframes_without_descriptor},
                        {"alignments", mc.alignments},
                        {"range_alignments", mc.range_alignments},
                        {"range_guided_alignments", mc.range_guided_alignments},
                        {"alignments_vetoed_by_ranges", mc.alignments_vetoed_by_ranges},
                        {"world_moves", mc.world_moves},
                        {"range_alignment_attempts", mc.range_alignment_attempts},
                        {"solves", mc.solves},
                        {"whole_graph_solves", mc.whole_graph_solves},
                        {"odometry_information_scale", odometry_scales},
                        {"loop_information_scale", mc.loop_information_scale},
                        {"noise_calibration_failures", mc.noise_calibration_failures}};
  nlohmann::json biases = nlohmann::json::object();  // "a-b": metres, what a range of the pair reads too long
  for (const auto& [pair, bias] : mapper_->range_biases())
    biases[std::to_string(pair.first) + "-" + std::to_string(pair.second)] = bias;
  summary["backend"]["ranges"]["biases_m"] = biases;
  summary["robots"] = nlohmann::json::object();
  for (const auto id : store_.robots()) {
    // One TUM file per robot: the back-end's estimate of every keyframe of every session, in the
    // world frame for aligned sessions (else in that session's odometry frame), in time order.
    io::Trajectory trajectory;
    nlohmann::json sessions = nlohmann::json::array();
    bool aligned = true;
    for (const auto& e : estimates) {
      if (e.robot != id) continue;
      sessions.push_back({{"session_id", e.session}, {"keyframes", e.indices.size()}, {"aligned", e.aligned}});
      aligned = aligned && e.aligned;
      trajectory.stamps.insert(trajectory.stamps.end(), e.stamps.begin(), e.stamps.end());
      trajectory.poses.insert(trajectory.poses.end(), e.world_T_body.begin(), e.world_T_body.end());
    }
    std::vector<std::size_t> order(trajectory.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return trajectory.stamps[a] < trajectory.stamps[b]; });
    io::Trajectory sorted;
    for (const auto i : order) {
      sorted.stamps.push_back(trajectory.stamps[i]);
      sorted.poses.push_back(trajectory.poses[i]);
    }
    const std::string path = config_.out_dir + "/robot_" + std::to_string(id) + ".tum";
    try {
      io::write_tum(path, sorted);
    } catch (const std::exception& e) {
      spdlog::error("cannot write trajectory '{}': {}", path, e.what());
    }
    const auto r = robots_.find(id);
    summary["robots"][std::to_string(id)] = {{"keyframes", store_.keyframe_count(id)},
                                             {"sessions", sessions},
                                             {"aligned", aligned},
                                             {"alive", r != robots_.end() && r->second.alive},
                                             {"ranges", r != robots_.end() ? r->second.ranges_accepted : 0}};
  }
  try {
    mapper_->write_g2o(config_.out_dir + "/graph.g2o");
    mapper_->write_ranges_csv(config_.out_dir + "/ranges.csv");
    io::write_pcd(config_.out_dir + "/map.pcd", mapper_->merged_map(config_.map_voxel_m));
  } catch (const std::exception& e) {
    spdlog::error("cannot write the graph or the map: {}", e.what());
  }
  std::ofstream(config_.out_dir + "/summary.json") << summary.dump(2) << '\n';
  spdlog::info("central_server: wrote {} trajectories and summary.json to '{}'", store_.robots().size(),
               config_.out_dir);
}

}  // namespace colrio::server
