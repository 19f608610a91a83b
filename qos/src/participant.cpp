#include "colrio/qos/participant.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/rtps/flowcontrol/FlowControllerDescriptor.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include "colrio/qos/security_files.hpp"

namespace colrio::qos {

namespace dds = eprosima::fastdds::dds;

std::string topic::correction(std::uint16_t robot_id) {
  return "colrio/correction/" + std::to_string(robot_id);
}

std::string topic::receipt(std::uint16_t robot_id) { return "colrio/receipt/" + std::to_string(robot_id); }

std::string topic::world_pose(std::uint16_t robot_id) { return "colrio/world_pose/" + std::to_string(robot_id); }

std::string partition::robot(std::uint16_t robot_id) { return "robot_" + std::to_string(robot_id); }

std::optional<std::uint16_t> partition::robot_of(const std::string& name) {
  constexpr std::size_t prefix = 6;  // "robot_"
  if (name.size() <= prefix || name.size() > prefix + 5 || name.compare(0, prefix, "robot_") != 0) return std::nullopt;
  std::uint32_t id = 0;
  for (std::size_t i = prefix; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9' || (i == prefix && name[i] == '0' && name.size() > prefix + 1)) return std::nullopt;
    id = id * 10 + static_cast<std::uint32_t>(name[i] - '0');
  }
  if (id > 0xFFFF) return std::nullopt;
  return static_cast<std::uint16_t>(id);
}

std::string security_identity(std::uint16_t robot_id) { return partition::robot(robot_id); }

std::string default_profiles_file() {
  // An installed executable (cmake --install, deploy/install.cmake) finds the profiles installed
  // beside it; one in the build tree, the source's.
  std::error_code error;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) {
    const auto installed = exe.parent_path().parent_path() / "share" / "colrio" / "colrio_profiles.xml";
    if (std::filesystem::is_regular_file(installed, error)) return installed.string();
  }
  return COLRIO_QOS_PROFILES_FILE;
}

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

std::string participant_profile(const std::string& transport, bool secure) {
  if (transport == "shm_udp" || transport == "udp" || transport == "discovery_client")
    return "colrio.participant." + transport + (secure ? ".secure" : "");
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

void apply_initial_peers(dds::DomainParticipantQos& qos, const std::vector<std::string>& peers) {
  auto& list = qos.wire_protocol().builtin.initialPeersList;
  list.clear();
  for (const auto& peer : peers) {
    eprosima::fastrtps::rtps::Locator_t locator;
    locator.kind = LOCATOR_KIND_UDPv4;
    if (!eprosima::fastrtps::rtps::IPLocator::isIPv4(peer) || !eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, peer))
      throw QosError("initial peer '" + peer + "' is not an IPv4 address");
    locator.port = 0;  // Fast DDS fills in the discovery ports of the first participants of the domain
    list.push_back(locator);
  }
}

// The DDS-Security built-in plugins on every participant: PKI-DH authentication, access control by
// signed governance and permissions, AES-GCM-GMAC encryption (what is protected is the
// governance's choice: deploy/security/make-certs.sh writes it).
void apply_security(dds::DomainParticipantQos& qos, const ParticipantConfig& config) {
  if (config.security_identity.empty()) throw QosError("DDS-Security: no identity given for this participant");
  namespace fs = std::filesystem;
  const fs::path dir = fs::absolute(config.security_dir);
  const fs::path own = dir / config.security_identity;
  auto file = [](const fs::path& path) { return "file://" + path.string(); };
  auto& properties = qos.properties().properties();
  auto set = [&properties](const std::string& name, const std::string& value) {
    properties.emplace_back(name, value);
  };
  check_security_files(config.security_dir, config.security_identity);
  set("dds.sec.auth.plugin", "builtin.PKI-DH");
  set("dds.sec.auth.builtin.PKI-DH.identity_ca", file(dir / "ca.pem"));
  set("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(own / "cert.pem"));
  set("dds.sec.auth.builtin.PKI-DH.private_key", file(own / "key.pem"));
  set("dds.sec.access.plugin", "builtin.Access-Permissions");
  set("dds.sec.access.builtin.Access-Permissions.permissions_ca", file(dir / "ca.pem"));
  set("dds.sec.access.builtin.Access-Permissions.governance", file(dir / "governance.p7s"));
  set("dds.sec.access.builtin.Access-Permissions.permissions", file(own / "permissions.p7s"));
  set("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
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

dds::DomainParticipant* create_participant(const ParticipantConfig& config, dds::DomainParticipantListener* listener) {
  if (config.domain_id < 0 || config.domain_id > 232)
    throw QosError("DDS domain " + std::to_string(config.domain_id) + " is outside 0..232");
  if (!std::isfinite(config.keyframe_rate_kBps) || config.keyframe_rate_kBps < 0.0)
    throw QosError("keyframe rate must be a non-negative number of kB/s");
  load_profiles(config.profiles_file.empty() ? default_profiles_file() : config.profiles_file);

  auto* factory = dds::DomainParticipantFactory::get_instance();
  const bool secure = !config.security_dir.empty();
  if (secure && config.transport == "discovery_client")
    throw QosError("DDS-Security needs simple discovery (transport udp or shm_udp, with dds.initial_peers where "
                   "multicast does not pass): Fast DDS 2.9 has no secure discovery server");
  const std::string profile = participant_profile(config.transport, secure);
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK)
    throw QosError("participant profile '" + profile + "' is missing from the QoS profiles");
  qos.name(config.name);
  if (config.transport == "discovery_client") apply_discovery_server(qos, config.discovery_server);
  if (!config.initial_peers.empty()) {
    if (config.transport == "discovery_client")
      throw QosError("initial peers and a discovery server do not combine: the server is the one peer of a client");
    apply_initial_peers(qos, config.initial_peers);
  }
  if (!config.security_dir.empty()) apply_security(qos, config);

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

  dds::DomainParticipant* participant =
      factory->create_participant(config.domain_id, qos, listener, dds::StatusMask::none());
  if (!participant)
    throw QosError("cannot create DDS participant '" + config.name + "' in domain " +
                   std::to_string(config.domain_id) + " with profile '" + profile + "'" +
                   (config.security_dir.empty()
                        ? std::string()
                        : " and DDS-Security from '" + config.security_dir + "' as " + config.security_identity +
                              ": its files are signed by ca.pem, so the governance or the permissions may not parse, "
                              "may have expired or may not name this certificate's subject"));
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

dds::Publisher* create_publisher(dds::DomainParticipant* participant, const std::string& partition) {
  dds::PublisherQos qos = participant->get_default_publisher_qos();
  if (!partition.empty()) qos.partition().push_back(partition.c_str());
  dds::Publisher* publisher = participant->create_publisher(qos);
  if (!publisher) throw QosError("cannot create a publisher in partition '" + partition + "'");
  return publisher;
}

dds::Subscriber* create_subscriber(dds::DomainParticipant* participant, const std::string& partition) {
  dds::SubscriberQos qos = participant->get_default_subscriber_qos();
  if (!partition.empty()) qos.partition().push_back(partition.c_str());
  dds::Subscriber* subscriber = participant->create_subscriber(qos);
  if (!subscriber) throw QosError("cannot create a subscriber in partition '" + partition + "'");
  return subscriber;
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
