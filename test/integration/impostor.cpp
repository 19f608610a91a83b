// impostor: a participant holding robot A's certificate (DDS-Security) that tries to act as robot
// B, for the security integration test. It publishes a keyframe claiming robot B in its own
// partition (allowed by its permissions, so the server must refuse the sample), then tries to
// create a writer in B's partition and a reader of B's corrections (access control must refuse
// both). Each line of stdout names an attempt and its outcome.
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include <colrio/msgs/CorrectionPubSubTypes.h>
#include <colrio/msgs/KeyframePubSubTypes.h>
#include <colrio/qos/endpoint.hpp>

#include "raw_keyframe.hpp"

namespace fdds = eprosima::fastdds::dds;
using colrio::msgs::Keyframe;

namespace {

template <class Entity>
void outcome(const char* attempt, const Entity& create) {
  try {
    create();
    std::printf("%s: allowed\n", attempt);
  } catch (const colrio::qos::QosError& e) {
    std::printf("%s: refused (%s)\n", attempt, e.what());
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Holds robot --as's certificate and tries to act as robot --claim (security integration test)"};
  int domain = 0, as = 0, claim = 0;
  std::string security;
  app.add_option("-d,--domain", domain, "DDS domain")->required();
  app.add_option("--security", security, "directory of deploy/security/make-certs.sh")->required();
  app.add_option("--as", as, "the robot whose certificate this participant holds")->required();
  app.add_option("--claim", claim, "the robot it pretends to be")->required();
  CLI11_PARSE(app, argc, argv);

  colrio::qos::ParticipantConfig config;
  config.name = "impostor";
  config.domain_id = domain;
  config.keyframe_rate_kBps = 0.0;
  config.security_dir = security;
  config.security_identity = colrio::qos::security_identity(static_cast<std::uint16_t>(as));
  auto* participant = colrio::qos::create_participant(config);
  colrio::qos::Traffic traffic;
  {
    auto* own = colrio::qos::create_publisher(participant, colrio::qos::partition::robot(static_cast<std::uint16_t>(as)));
    colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> writer(
        participant, own, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);
    fdds::PublicationMatchedStatus matched;
    for (int i = 0; i < 400 && (writer.raw()->get_publication_matched_status(matched), matched.current_count == 0); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (matched.current_count == 0) {
      std::fprintf(stderr, "impostor: no server matched within 20 s\n");
      return 1;
    }
    Keyframe kf = colrio::test::raw_keyframe(static_cast<std::uint16_t>(claim), 4242, 0);
    std::printf("keyframe claiming robot %d in partition robot_%d: written=%d\n", claim, as, writer.write(kf));
    std::fflush(stdout);
    writer.raw()->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(10, 0));

    auto* theirs = colrio::qos::create_publisher(participant, colrio::qos::partition::robot(static_cast<std::uint16_t>(claim)));
    outcome("writer in partition of the claimed robot", [&] {
      colrio::qos::Writer<Keyframe, colrio::msgs::KeyframePubSubType> w(
          participant, theirs, colrio::qos::topic::kKeyframe, colrio::qos::profile::kKeyframeWriter, traffic);
    });
    auto* subscriber = colrio::qos::create_subscriber(participant);
    outcome("reader of the claimed robot's corrections", [&] {
      colrio::qos::Reader<colrio::msgs::Correction, colrio::msgs::CorrectionPubSubType> r(
          participant, subscriber, colrio::qos::topic::correction(static_cast<std::uint16_t>(claim)),
          colrio::qos::profile::kCorrectionReader, traffic, 4);
    });
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  colrio::qos::destroy_participant(participant);
  return 0;
}
