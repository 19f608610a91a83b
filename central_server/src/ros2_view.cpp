#include "ros2_view.hpp"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>

#include <colrio/bag/messages.hpp>

namespace colrio::server {

namespace {
constexpr const char* kMapTopic = "/colrio/map";
}

Ros2View::Ros2View(eprosima::fastdds::dds::DomainParticipant* participant, qos::Traffic& traffic)
    : participant_(participant), traffic_(traffic), publisher_(qos::create_publisher(participant)) {
  writer(kMapTopic, bag::ros_type::kPointCloud2);  // matched before the first map, so map_wanted() can tell
}

Ros2View::~Ros2View() {
  writers_.clear();
  participant_->delete_publisher(publisher_);
}

Ros2View::RawWriter& Ros2View::writer(const std::string& topic, const char* type) {
  auto& w = writers_[topic];
  if (!w)
    w = std::make_unique<RawWriter>(
        participant_, publisher_, qos::ros2_topic_name(topic), qos::profile::kRos2ViewWriter, traffic_, nullptr,
        eprosima::fastdds::dds::TypeSupport(new qos::RawCdrPubSubType(qos::ros2_type_name(type))));
  return *w;
}

bool Ros2View::map_wanted() const {
  eprosima::fastdds::dds::PublicationMatchedStatus status;
  writers_.at(kMapTopic)->raw()->get_publication_matched_status(status);
  return status.current_count > 0;
}

std::size_t Ros2View::publish(std::vector<ViewMessage>& messages) {
  std::size_t refused = 0;
  for (ViewMessage& m : messages) {
    message_.data.swap(m.cdr);
    if (!writer(m.topic, m.type).write(message_)) ++refused;
    m.cdr.swap(message_.data);  // the recording takes the same bytes after
  }
  return refused;
}

}  // namespace colrio::server
