// central_server: receives keyframes and ranges from any number of robots over DDS, and sends each
// robot its corrections; or, with --replay, reruns the back end on a live run's journal without DDS.
// `central_server --help` lists the flags; a YAML file gives the rest.
#include <malloc.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <colrio/qos/config.hpp>

#include "central_server.hpp"
#include "replay.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

struct Flags {
  std::string config_path;
  int domain = -1;
  std::string out_dir, transport, discovery_server, profiles, link, log_level = "info";
  int max_robots = -1;
  std::string dataset_dir, setup_file, replay_dir, map_format, security_dir, record_path;
  std::vector<std::string> peers;
  bool no_loops = false, no_uwb = false;
};

/// The flags of a live run; --replay refuses each, since the journal's header holds the settings.
std::vector<CLI::Option*> add_live_flags(CLI::App& app, Flags& f) {
  std::vector<CLI::Option*> live;
  live.push_back(app.add_option("-c,--config", f.config_path, "YAML configuration file (see deploy/config/server.yaml)")
                     ->check(CLI::ExistingFile));
  live.push_back(app.add_option("-d,--domain", f.domain, "DDS domain id, 0..232 (overrides dds.domain; default 0)")
                     ->check(CLI::Range(0, 232)));
  live.push_back(app.add_option("--transport", f.transport,
                                "udp | shm_udp | discovery_client (overrides dds.transport; default udp)")
                     ->check(CLI::IsMember({"shm_udp", "udp", "discovery_client"})));
  live.push_back(app.add_option("--discovery-server", f.discovery_server, "host:port of a Fast DDS discovery server"));
  live.push_back(app.add_option("--link", f.link, colrio::qos::kLinkImpairmentHelp));
  live.push_back(app.add_option("--security", f.security_dir, colrio::qos::kSecurityHelp)->check(CLI::ExistingDirectory));
  live.push_back(app.add_option("--peer", f.peers, colrio::qos::kPeerHelp));
  live.push_back(app.add_option("--profiles", f.profiles, "Fast DDS XML QoS profiles (default: qos/colrio_profiles.xml)")
                     ->check(CLI::ExistingFile));
  live.push_back(app.add_option("--max-robots", f.max_robots, "robot ids accepted are 0..N-1 (default 64)")
                     ->check(CLI::Range(1, 65534)));
  live.push_back(app.add_option("--dataset", f.dataset_dir, "dataset directory whose dataset.yaml gives the robots' UWB "
                                "antenna lever arms (calibration only; default: antennas at the body origin)")
                     ->check(CLI::ExistingDirectory));
  live.push_back(app.add_option("--setup", f.setup_file, "a bag's dataset setup file (deploy/datasets/*.yaml) giving "
                                "the robots' UWB antenna lever arms, instead of --dataset")
                     ->check(CLI::ExistingFile));
  live.push_back(app.add_flag("--no-loops", f.no_loops, "no place recognition or loop closures"));
  live.push_back(app.add_flag("--no-uwb", f.no_uwb, "no UWB range factors"));
  return live;
}

colrio::server::ServerConfig live_config(const Flags& f) {
  colrio::server::ServerConfig config;
  config.dds.name = "central_server";
  if (!f.config_path.empty()) config = colrio::server::load_server_config(f.config_path);
  if (f.domain >= 0) config.dds.domain_id = f.domain;
  if (!f.out_dir.empty()) config.out_dir = f.out_dir;
  if (!f.transport.empty()) config.dds.transport = f.transport;
  if (!f.discovery_server.empty()) config.dds.discovery_server = f.discovery_server;
  if (!f.link.empty()) config.dds.impairment = colrio::qos::parse_link_impairment(f.link);
  if (!f.security_dir.empty()) config.dds.security_dir = f.security_dir;
  if (!f.peers.empty()) config.dds.initial_peers = f.peers;
  if (!f.profiles.empty()) config.dds.profiles_file = f.profiles;
  if (f.max_robots > 0) config.limits.max_robots = static_cast<std::uint16_t>(f.max_robots);
  if (!f.dataset_dir.empty()) config.dataset_dir = f.dataset_dir;
  if (!f.setup_file.empty()) config.setup_file = f.setup_file;
  if (f.no_loops) config.loops = false;
  if (f.no_uwb) config.ranges = false;
  if (!f.map_format.empty()) config.map_format = f.map_format;
  if (!f.record_path.empty()) config.record_path = f.record_path;
  return config;
}

}  // namespace

int main(int argc, char** argv) {
  // Each back-end solve allocates and frees its scratch (Ceres, SuiteSparse) from several threads.
  // By glibc's defaults that memory stays resident after the solve: an arena per thread (up to 8 per
  // core) and an mmap threshold that rises after each large free, so later large blocks come from
  // the arenas and are kept there. Two arenas and a fixed threshold give large blocks back when
  // freed: server RSS at the end of uav10_rings 120 s 261 -> 177 MB, 150 -> 85-108 kB per
  // keyframe, CPU per keyframe no higher (docs/BENCHMARKS.md, "Memory"). Set before any thread starts.
  mallopt(M_ARENA_MAX, 2);
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
  CLI::App app{"CoLRIO-DDS central server: validates every robot's keyframes and ranges, detects and\n"
               "verifies loop closures, adds UWB range factors, solves one robust pose graph (PCM, GNC),\n"
               "publishes one correction topic per robot, and on shutdown (SIGINT/SIGTERM) writes\n"
               "robot_<id>.tum trajectories (world frame), graph.g2o, ranges.csv, map.pcd (or map.ply) and\n"
               "summary.json; keyframes.csv, clouds.csv, status.csv, memory.csv, nodes.csv (every robot's traffic) and\n"
               "backend_journal.bin (the back end's input, for --replay) and world_root.json (the robot whose\n"
               "frame is the world) as it runs. Without --security it publishes the swarm for rviz2 and\n"
               "Foxglove as ROS 2 topics: rt/colrio/map (PointCloud2, transient local), rt/colrio/graph\n"
               "(MarkerArray), rt/colrio/robot_<id>/path (nav_msgs/Path) and .../pose (PoseStamped).\n"
               "The back end updates after every K keyframes it takes in\n"
               "(K = robots so far x backend.update_keyframes_per_robot). Restarted on its output directory,\n"
               "it resumes backend_journal.bin (the same back end, world robot and recording as before) and\n"
               "takes what it missed from the robots' writer histories; without a journal written with its\n"
               "settings it waits up to backend.restart_root_wait_s for the last run's world robot\n"
               "(world_root.json) so the world frame stays the same.\n"
               "\n"
               "central_server --replay DIR --out OUT reruns the back end on DIR/backend_journal.bin\n"
               "without DDS: the tool a developer uses to bisect a mission."};
  Flags f;
  const auto live = add_live_flags(app, f);
  app.add_option("-o,--out", f.out_dir, "output directory (overrides out_dir; default ./server_out)");
  auto* replay = app.add_option("--replay", f.replay_dir,
      "DIR: rerun the back end on DIR/backend_journal.bin, a live server's output directory, without DDS\n"
      "(no participant): its keyframes and range batches in the journal's order, updates where the\n"
      "live server's were, the settings from the journal's header. Writes robot_<id>.tum, graph.g2o,\n"
      "ranges.csv, the map and summary.json (no traffic, link or uptime: live only) to --out, which\n"
      "must be given and differ from DIR. The tool a developer uses to bisect a mission: replay a\n"
      "journal (or a copy cut short) with and without a change. Takes no other flag but --map-format,\n"
      "--record and --log-level.")
      ->check(CLI::ExistingDirectory);
  for (auto* option : live) replay->excludes(option);
  app.add_option("--map-format", f.map_format,
                 "the merged map written on shutdown: pcd (binary, map.pcd; default), pcd-compressed (map.pcd)\n"
                 "or ply (map.ply), the last two through pcl::io (overrides backend.map_format)")
      ->check(CLI::IsMember({"pcd", "pcd-compressed", "ply"}));
  app.add_option("--record", f.record_path,
                 "FILE.mcap: record the swarm view (every robot's pose after every update; its path, the merged\n"
                 "map, loop and range edges as visualization_msgs/MarkerArray every view.period_s) as ROS 2 CDR messages in MCAP,\n"
                 "which Foxglove opens as is; a --replay records the same file as its live run (overrides record)");
  app.add_option("--log-level", f.log_level, "trace | debug | info | warn | error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  CLI11_PARSE(app, argc, argv);
  if (!f.replay_dir.empty() && f.out_dir.empty()) {
    std::fprintf(stderr, "--replay needs --out: the directory the replay writes its outputs to\n");
    return 2;
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("colrio"));  // logs on stderr, stdout stays free
  spdlog::set_level(spdlog::level::from_str(f.log_level));
  spdlog::set_pattern("[%H:%M:%S.%e] [central_server] [%l] %v");

  try {
    if (!f.replay_dir.empty()) {
      colrio::server::replay_journal(f.replay_dir, f.out_dir,
                                     colrio::server::parse_map_format(f.map_format.empty() ? "pcd" : f.map_format),
                                     f.record_path);
      return 0;
    }
    const colrio::server::ServerConfig config = live_config(f);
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
