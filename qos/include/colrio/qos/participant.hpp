#pragma once
// colrio_qos: the one place that turns configuration into DDS entities. QoS comes from the XML
// profiles in qos/colrio_profiles.xml, loaded by name; nothing else in the code spells QoS out.
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>

#include "colrio/qos/impaired_transport.hpp"

namespace colrio::qos {

/// Thrown for missing or unreadable profile files, unknown profile names and bad settings.
struct QosError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Profile names in colrio_profiles.xml.
namespace profile {
inline constexpr const char* kKeyframeWriter = "colrio.keyframe.writer";
inline constexpr const char* kKeyframeReader = "colrio.keyframe.reader";
inline constexpr const char* kKeyframeCloudWriter = "colrio.keyframe_cloud.writer";
inline constexpr const char* kKeyframeCloudReader = "colrio.keyframe_cloud.reader";
inline constexpr const char* kReceiptWriter = "colrio.receipt.writer";
inline constexpr const char* kReceiptReader = "colrio.receipt.reader";
inline constexpr const char* kRangeWriter = "colrio.range.writer";
inline constexpr const char* kRangeReader = "colrio.range.reader";
inline constexpr const char* kCorrectionWriter = "colrio.correction.writer";
inline constexpr const char* kCorrectionReader = "colrio.correction.reader";
inline constexpr const char* kStatusWriter = "colrio.status.writer";
inline constexpr const char* kStatusReader = "colrio.status.reader";
inline constexpr const char* kWorldPoseWriter = "colrio.world_pose.writer";
inline constexpr const char* kWorldPoseReader = "colrio.world_pose.reader";
inline constexpr const char* kRos2SensorReader = "colrio.ros2.sensor.reader";
inline constexpr const char* kRos2PlayerWriter = "colrio.ros2.player.writer";
inline constexpr const char* kRos2OutputWriter = "colrio.ros2.output.writer";
inline constexpr const char* kRos2ViewWriter = "colrio.ros2.view.writer";
inline constexpr const char* kRos2ViewReader = "colrio.ros2.view.reader";
}  // namespace profile

/// Topic names. Corrections and receipts use one topic per robot so that each robot receives only
/// its own; each robot publishes its live world pose on a topic of its own.
namespace topic {
inline constexpr const char* kKeyframe = "colrio/keyframe";
inline constexpr const char* kKeyframeCloud = "colrio/keyframe_cloud";
inline constexpr const char* kRange = "colrio/range";
inline constexpr const char* kStatus = "colrio/status";
std::string correction(std::uint16_t robot_id);
std::string receipt(std::uint16_t robot_id);
std::string world_pose(std::uint16_t robot_id);
}  // namespace topic

/// Partitions. A robot publishes in a partition of its own, so that a DDS-Security permission can
/// say "robot i may publish only as robot i", and the server can tell which robot a writer speaks
/// for; the server subscribes to all of them.
namespace partition {
std::string robot(std::uint16_t robot_id);
inline constexpr const char* kEveryRobot = "robot_*";
/// The robot id of a robot's partition name, nullopt for any other name.
std::optional<std::uint16_t> robot_of(const std::string& name);
}  // namespace partition

/// How a process joins the DDS network.
struct ParticipantConfig {
  std::string name = "colrio";                  ///< participant name, shown by DDS tools
  int domain_id = 0;                            ///< 0..232
  std::string profiles_file;                    ///< empty: the default (see default_profiles_file)
  std::string transport = "udp";                ///< udp | shm_udp | discovery_client
  std::string discovery_server = "127.0.0.1:11811";  ///< host:port, for discovery_client
  /// Flow-controller budget of the keyframe cloud writer in kB/s, 0 = unlimited. On by default at the
  /// per-robot uplink budget: without it a reliable writer on a link slower than its bursts
  /// resends faster than the link drains and delivery collapses (docs/QOS.md).
  double keyframe_rate_kBps = 60.0;
  /// When set, every datagram this participant sends over UDPv4 is impaired (even an impairment
  /// of nothing goes through the layer and is counted); unset, the transports are untouched.
  std::optional<LinkImpairment> impairment;
  /// Unicast addresses (IPv4) of the hosts to discover, for radios that drop multicast; empty:
  /// multicast discovery. They replace multicast discovery, so list every host the node must meet.
  std::vector<std::string> initial_peers;
  /// DDS-Security: a directory made by deploy/security/make-certs.sh (empty: security off). With
  /// it, every participant authenticates with its certificate, every topic is access-controlled
  /// and encrypted (docs/SECURITY.md). Needs simple discovery: Fast DDS 2.9 has no secure
  /// discovery server.
  std::string security_dir;
  /// Whose certificate and permissions in security_dir: "server" or security_identity(robot id).
  std::string security_identity;
};

/// --help texts of the flags that set security_dir and initial_peers, the same on every executable.
inline constexpr const char* kSecurityHelp =
    "DDS-Security from this directory (deploy/security/make-certs.sh): authentication, access control by role and "
    "encryption on every topic (overrides dds.security; needs transport udp or shm_udp)";
inline constexpr const char* kPeerHelp =
    "IPv4 address of a host to discover by unicast, repeatable, for radios that drop multicast; replaces multicast "
    "discovery (overrides dds.initial_peers)";

/// The identity (subdirectory of a security directory, and certificate CN) of a robot.
std::string security_identity(std::uint16_t robot_id);

/// The XML file built into this binary's build or install tree.
std::string default_profiles_file();

/// Loads the XML profiles once per process; throws QosError naming the file.
void load_profiles(const std::string& file);

/// Name of the flow controller registered for the keyframe cloud writer (when the rate is limited).
inline constexpr const char* kKeyframeFlowController = "colrio.keyframe.flow";

/// Creates the process's one participant from the profile for config.transport, with the
/// keyframe flow controller, the discovery-server address or initial peers, and security applied.
/// The listener (optional) hears discovery from the start. Throws QosError.
eprosima::fastdds::dds::DomainParticipant* create_participant(
    const ParticipantConfig& config, eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr);

/// A publisher or subscriber in one partition (or the default one when partition is empty).
eprosima::fastdds::dds::Publisher* create_publisher(eprosima::fastdds::dds::DomainParticipant* participant,
                                                     const std::string& partition = "");
eprosima::fastdds::dds::Subscriber* create_subscriber(eprosima::fastdds::dds::DomainParticipant* participant,
                                                       const std::string& partition = "");

/// Deletes the participant and everything it created.
void destroy_participant(eprosima::fastdds::dds::DomainParticipant* participant);

/// The impaired link (and its counters) of a participant that create_participant made with an
/// impairment, or null. A pointer taken stays valid after the participant is destroyed.
std::shared_ptr<ImpairedLink> participant_link(const eprosima::fastdds::dds::DomainParticipant* participant);

/// Writer and reader QoS from a named profile; throws QosError for an unknown name.
eprosima::fastdds::dds::DataWriterQos writer_qos(eprosima::fastdds::dds::Publisher* publisher,
                                                 const std::string& profile_name);
eprosima::fastdds::dds::DataReaderQos reader_qos(eprosima::fastdds::dds::Subscriber* subscriber,
                                                 const std::string& profile_name);

/// True when the participant was created with a limited keyframe rate: the keyframe writer then
/// uses kKeyframeFlowController.
bool keyframe_flow_limited(const ParticipantConfig& config);

}  // namespace colrio::qos
