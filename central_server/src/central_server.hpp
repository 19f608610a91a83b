#pragma once
// The server process around core: DDS entities created once, a keyframe worker and a range
// worker fed by bounded queues, and a main loop that handles robots coming and going, publishes
// corrections and status, and writes the outputs on shutdown.
#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include <colrio/msgs/CorrectionPubSubTypes.h>
#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/msgs/NodeStatusPubSubTypes.h>
#include <colrio/msgs/RangeBatchPubSubTypes.h>
#include <colrio/qos/endpoint.hpp>
#include <colrio/qos/process_stats.hpp>

#include "keyframe_store.hpp"
#include "server_config.hpp"

namespace colrio::backend {
class SwarmMapper;
struct MapperKeyframe;
struct MapperRange;
struct TrajectoryEstimate;
}

namespace colrio::server {

class CentralServer {
 public:
  explicit CentralServer(ServerConfig config);
  ~CentralServer();

  /// Runs until stop is set (by a signal handler), then writes the outputs.
  void run(const std::atomic<bool>& stop);

 private:
  struct RobotState {
    bool joined = false;  ///< has sent an accepted keyframe
    bool alive = false;
    std::uint32_t session_id = 0;
    std::uint32_t correction_version = 0;
    bool correction_due = false;
    std::uint64_t ranges_accepted = 0;
  };
  struct LivelinessEvent {
    eprosima::fastdds::dds::InstanceHandle_t writer;
    int alive_change = 0;
    int not_alive_change = 0;
  };

  void keyframe_worker();
  /// Validates (decoding the cloud into `cloud`), stores and journals a keyframe, and follows its
  /// robot joining or coming back; false (and counted) if it is rejected.
  bool accept_keyframe(const qos::Received<msgs::Keyframe>& item, geometry::PointCloud& cloud);
  void range_worker();
  /// Owns the mapper: takes decoded keyframes and ranges from the workers, updates the graph
  /// every update_period_s, and leaves the estimates for the corrections.
  void backend_worker();
  /// Hands keyframes and ranges to the mapper (a bad keyframe is logged and skipped) and empties both.
  void feed_mapper(std::deque<backend::MapperKeyframe>& keyframes, std::deque<backend::MapperRange>& ranges);
  void handle_liveliness_events();
  void publish_corrections();
  void publish_status();
  void record_node_statuses();
  void reject(const char* what, std::uint16_t robot, std::uint32_t index, const Problem& problem);
  void write_outputs();

  ServerConfig config_;
  qos::Traffic traffic_;
  qos::ProcessStats process_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::unique_ptr<qos::Reader<msgs::Keyframe, msgs::KeyframePubSubType>> keyframes_;
  std::unique_ptr<qos::Reader<msgs::RangeBatch, msgs::RangeBatchPubSubType>> ranges_;
  std::unique_ptr<qos::Writer<msgs::NodeStatus, msgs::NodeStatusPubSubType>> status_;
  std::unique_ptr<qos::Reader<msgs::NodeStatus, msgs::NodeStatusPubSubType>> node_status_;
  std::map<std::uint16_t, std::unique_ptr<qos::Writer<msgs::Correction, msgs::CorrectionPubSubType>>> corrections_;

  std::atomic<bool> workers_stop_{false};
  std::thread keyframe_thread_, range_thread_, backend_thread_;

  // Back-end input (filled by the workers) and output (read by publish_corrections).
  std::mutex backend_mutex_;
  std::deque<backend::MapperKeyframe> backend_keyframes_;
  std::deque<backend::MapperRange> backend_ranges_;
  std::vector<backend::TrajectoryEstimate> estimates_;
  std::uint64_t estimates_version_ = 0, published_version_ = 0;
  std::unique_ptr<backend::SwarmMapper> mapper_;  // used by backend_worker only, then write_outputs

  mutable std::mutex state_mutex_;  // guards everything below
  KeyframeStore store_;
  std::map<std::uint16_t, RobotState> robots_;
  std::map<eprosima::fastdds::dds::InstanceHandle_t, std::uint16_t> writer_robot_;
  std::array<std::uint64_t, static_cast<std::size_t>(Rejection::kCount)> rejections_{};
  std::uint64_t range_batches_ = 0, range_count_ = 0;
  std::ofstream journal_, status_csv_, nodes_csv_;

  std::mutex events_mutex_;
  std::deque<LivelinessEvent> events_;  // bounded: a handful of writers change state at a time
};

}  // namespace colrio::server
