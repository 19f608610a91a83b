// central_server: receives keyframes and ranges from any number of robots over DDS, and sends each
// robot its corrections. `central_server --help` lists the flags; a YAML file gives the rest.
#include <atomic>
#include <csignal>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <colrio/qos/config.hpp>

#include "central_server.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"CoLRIO-DDS central server: validates every robot's keyframes and ranges, detects and\n"
               "verifies loop closures, adds UWB range factors, solves one robust pose graph (PCM, GNC),\n"
               "publishes one correction topic per robot, and on shutdown (SIGINT/SIGTERM) writes\n"
               "robot_<id>.tum trajectories (world frame), graph.g2o, map.pcd and summary.json;\n"
               "keyframes.csv, status.csv and nodes.csv (every robot's reported traffic) as it runs."};
  std::string config_path;
  int domain = -1;
  std::string out_dir, transport, discovery_server, profiles, link, log_level = "info";
  int max_robots = -1;
  std::string dataset_dir, setup_file;
  bool no_loops = false, no_uwb = false;
  app.add_option("-c,--config", config_path, "YAML configuration file (see deploy/config/server.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("-d,--domain", domain, "DDS domain id, 0..232 (overrides dds.domain; default 0)")
      ->check(CLI::Range(0, 232));
  app.add_option("-o,--out", out_dir, "output directory (overrides out_dir; default ./server_out)");
  app.add_option("--transport", transport, "udp | shm_udp | discovery_client (overrides dds.transport; default udp)")
      ->check(CLI::IsMember({"shm_udp", "udp", "discovery_client"}));
  app.add_option("--discovery-server", discovery_server, "host:port of a Fast DDS discovery server");
  app.add_option("--link", link, colrio::qos::kLinkImpairmentHelp);
  app.add_option("--profiles", profiles, "Fast DDS XML QoS profiles (default: qos/colrio_profiles.xml)")
      ->check(CLI::ExistingFile);
  app.add_option("--max-robots", max_robots, "robot ids accepted are 0..N-1 (default 64)")->check(CLI::Range(1, 65534));
  app.add_option("--dataset", dataset_dir, "dataset directory whose dataset.yaml gives the robots' UWB antenna "
                 "lever arms (calibration only; default: antennas at the body origin)")->check(CLI::ExistingDirectory);
  app.add_option("--setup", setup_file, "a bag's dataset setup file (deploy/datasets/*.yaml) giving the robots' UWB "
                 "antenna lever arms, instead of --dataset")->check(CLI::ExistingFile);
  app.add_flag("--no-loops", no_loops, "no place recognition or loop closures");
  app.add_flag("--no-uwb", no_uwb, "no UWB range factors");
  app.add_option("--log-level", log_level, "trace | debug | info | warn | error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  CLI11_PARSE(app, argc, argv);
  spdlog::set_default_logger(spdlog::stderr_color_mt("colrio"));  // logs on stderr, stdout stays free
  spdlog::set_level(spdlog::level::from_str(log_level));
  spdlog::set_pattern("[%H:%M:%S.%e] [central_server] [%l] %v");

  try {
    colrio::server::ServerConfig config;
    config.dds.name = "central_server";
    if (!config_path.empty()) config = colrio::server::load_server_config(config_path);
    if (domain >= 0) config.dds.domain_id = domain;
    if (!out_dir.empty()) config.out_dir = out_dir;
    if (!transport.empty()) config.dds.transport = transport;
    if (!discovery_server.empty()) config.dds.discovery_server = discovery_server;
    if (!link.empty()) config.dds.impairment = colrio::qos::parse_link_impairment(link);
    if (!profiles.empty()) config.dds.profiles_file = profiles;
    if (max_robots > 0) config.limits.max_robots = static_cast<std::uint16_t>(max_robots);
    if (!dataset_dir.empty()) config.dataset_dir = dataset_dir;
    if (!setup_file.empty()) config.setup_file = setup_file;
    if (no_loops) config.loops = false;
    if (no_uwb) config.ranges = false;

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    colrio::server::CentralServer server(config);
    server.run(g_stop);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
