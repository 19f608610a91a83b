#include "colrio/qos/participant.hpp"

#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/rtps/flowcontrol/FlowControllerDescriptor.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

namespace colrio::qos {

namespace dds = eprosima::fastdds::dds;

std::string topic::correction(std::uint16_t robot_id) {
  return "colrio/correction/" + std::to_string(robot_id);
}

std::string topic::world_pose(std::uint16_t robot_id) { return "colrio/world_pose/" + std::to_string(robot_id); }

std::string default_profiles_file() { return COLRIO_QOS_PROFILES_FILE; }

void load_profiles(const std::string& file) {
  static std::mutex mutex;
  static std::string loaded;
  std::lock_guard<std::mutex> lock(mutex);
  if (loaded == file) return;
  if (!loaded.empty())
    throw QosError("QoS profiles already loaded from '" + loaded + "'; cannot also load '" + file + "'");
  if (!std::ifstream(file).good()) throw QosError("QoS profiles file '" + file + "' cannot be read");
  if (dds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(file) !=
      ReturnCode_t::RETCODE_OK)
    throw QosError("QoS profiles file '" + file + "' is not valid Fast DDS XML (see the log above)");
  loaded = file;
}

bool keyframe_flow_limited(const ParticipantConfig& config) { return config.keyframe_rate_kBps > 0.0; }

namespace {

std::string participant_profile(const std::string& transport) {
  if (transport == "shm_udp" || transport == "udp" || transport == "discovery_client")
    return "colrio.participant." + transport;
  throw QosError("unknown transport '" + transport + "' (expected shm_udp, udp or discovery_client)");
}

void apply_discovery_server(dds::DomainParticipantQos& qos, const std::string& address) {
  const auto colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size())
    throw QosError("discovery server '" + address + "' is not host:port");
  const std::string host = address.substr(0, colon);
  int port = 0;
  try {
    std::size_t used = 0;
    port = std::stoi(address.substr(colon + 1), &used);
    if (used != address.size() - colon - 1) port = -1;
  } catch (const std::exception&) {
    port = -1;
  }
  if (port <= 0 || port > 65535) throw QosError("discovery server '" + address + "': bad port");

  eprosima::fastrtps::rtps::Locator_t locator;
  locator.kind = LOCATOR_KIND_UDPv4;
  if (!eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, host))
    throw QosError("discovery server '" + address + "': '" + host + "' is not an IPv4 address");
  locator.port = static_cast<std::uint32_t>(port);

  auto& servers = qos.wire_protocol().builtin.discovery_config.m_DiscoveryServers;
  if (servers.empty())
    throw QosError("participant profile for discovery_client lists no discovery server");
  servers.front().metatrafficUnicastLocatorList.clear();
  servers.front().metatrafficUnicastLocatorList.push_back(locator);
}

// Links of the participants create_participant impaired, until destroy_participant.
std::mutex links_mutex;
std::map<const dds::DomainParticipant*, std::shared_ptr<ImpairedLink>> links;

// Wraps the profile's UDPv4 user transports in the impairment layer. Builtin transports would
// bypass it, and shared memory carries same-host traffic around it: both are errors.
std::shared_ptr<ImpairedLink> apply_impairment(dds::DomainParticipantQos& qos, const LinkImpairment& impairment,
                                               const std::string& profile) {
  std::shared_ptr<ImpairedLink> link;
  try {
    link = std::make_shared<ImpairedLink>(impairment);
  } catch (const LinkImpairmentError& e) {
    throw QosError(e.what());
  }
  auto& transports = qos.transport();
  if (transports.use_builtin_transports)
    throw QosError("participant profile '" + profile + "' uses the builtin transports; link impairment needs "
                   "UDPv4 user transports only");
  int wrapped = 0;
  for (auto& descriptor : transports.user_transports) {
    if (const auto udp = std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(descriptor)) {
      // The layer tells UDPv4's sending sockets apart by their bound address, which holds only
      // without an interface whitelist (with one, unicast datagrams could pass unimpaired).
      if (!udp->interfaceWhiteList.empty())
        throw QosError("participant profile '" + profile + "' whitelists interfaces, which link impairment "
                       "does not support");
      descriptor = impaired_transport(descriptor, link);
      ++wrapped;
    } else {
      throw QosError("participant profile '" + profile + "' has a transport other than UDPv4, which link "
                     "impairment would not cover (use transport udp or discovery_client)");
    }
  }
  if (wrapped == 0) throw QosError("participant profile '" + profile + "' has no UDPv4 transport to impair");
  return link;
}

}  // namespace

dds::DomainParticipant* create_participant(const ParticipantConfig& config) {
  if (config.domain_id < 0 || config.domain_id > 232)
    throw QosError("DDS domain " + std::to_string(config.domain_id) + " is outside 0..232");
  if (!std::isfinite(config.keyframe_rate_kBps) || config.keyframe_rate_kBps < 0.0)
    throw QosError("keyframe rate must be a non-negative number of kB/s");
  load_profiles(config.profiles_file.empty() ? default_profiles_file() : config.profiles_file);

  auto* factory = dds::DomainParticipantFactory::get_instance();
  const std::string profile = participant_profile(config.transport);
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK)
    throw QosError("participant profile '" + profile + "' is missing from the QoS profiles");
  qos.name(config.name);
  if (config.transport == "discovery_client") apply_discovery_server(qos, config.discovery_server);

  if (keyframe_flow_limited(config)) {
    // Fast DDS 2.9 cannot read flow controllers from XML. A 100 ms period keeps bursts short.
    auto flow = std::make_shared<eprosima::fastdds::rtps::FlowControllerDescriptor>();
    flow->name = kKeyframeFlowController;
    flow->scheduler = eprosima::fastdds::rtps::FlowControllerSchedulerPolicy::FIFO;
    flow->period_ms = 100;
    const double bytes = config.keyframe_rate_kBps * 1000.0 * 0.1;
    flow->max_bytes_per_period = static_cast<std::int32_t>(std::max(1.0, std::min(bytes, 2.0e9)));
    qos.flow_controllers().push_back(flow);
  }

  std::shared_ptr<ImpairedLink> link;
  if (config.impairment) link = apply_impairment(qos, *config.impairment, profile);

  dds::DomainParticipant* participant = factory->create_participant(config.domain_id, qos);
  if (!participant)
    throw QosError("cannot create DDS participant '" + config.name + "' in domain " +
                   std::to_string(config.domain_id) + " with profile '" + profile + "'");
  if (link) {
    std::lock_guard<std::mutex> lock(links_mutex);
    links[participant] = std::move(link);
  }
  return participant;
}

void destroy_participant(dds::DomainParticipant* participant) {
  if (!participant) return;
  participant->delete_contained_entities();
  // Deleting the participant shuts its transports down (the impaired link's worker stops there,
  // before the send resources it uses are destroyed).
  dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
  std::lock_guard<std::mutex> lock(links_mutex);
  links.erase(participant);
}

std::shared_ptr<ImpairedLink> participant_link(const dds::DomainParticipant* participant) {
  std::lock_guard<std::mutex> lock(links_mutex);
  const auto it = links.find(participant);
  return it == links.end() ? nullptr : it->second;
}

dds::DataWriterQos writer_qos(dds::Publisher* publisher, const std::string& profile_name) {
  dds::DataWriterQos qos;
  if (publisher->get_datawriter_qos_from_profile(profile_name, qos) != ReturnCode_t::RETCODE_OK)
    throw QosError("data writer profile '" + profile_name + "' is missing from the QoS profiles");
  return qos;
}

dds::DataReaderQos reader_qos(dds::Subscriber* subscriber, const std::string& profile_name) {
  dds::DataReaderQos qos;
  if (subscriber->get_datareader_qos_from_profile(profile_name, qos) != ReturnCode_t::RETCODE_OK)
    throw QosError("data reader profile '" + profile_name + "' is missing from the QoS profiles");
  return qos;
}

}  // namespace colrio::qos
