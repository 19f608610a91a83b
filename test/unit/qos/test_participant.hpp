#pragma once
// The test process's one participant, as in robot_node and central_server.
#include <fastdds/dds/domain/DomainParticipant.hpp>

#include <colrio/qos/config.hpp>
#include <colrio/qos/participant.hpp>

namespace colrio::qos::testing {

inline eprosima::fastdds::dds::DomainParticipant* participant() {
  static eprosima::fastdds::dds::DomainParticipant* p = [] {
    ParticipantConfig config;
    config.name = "qos_test";
    config.domain_id = 231;  // outside reserve_dds_domain()'s range: nothing else publishes here
    config.transport = "udp";
    config.keyframe_rate_kBps = 500.0;
    return create_participant(config);
  }();
  return p;
}

}  // namespace colrio::qos::testing
