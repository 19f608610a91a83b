#include "mission.hpp"

#include <algorithm>
#include <csignal>
#include <sstream>

#include <nlohmann/json.hpp>

using namespace std::chrono_literals;

namespace colrio::test {

std::string simulate_campus(const std::string& dir, double seconds) {
  const std::string dataset = dir + "/ugv3_campus";
  Process sim({COLRIO_SIM, "--scenario", COLRIO_SOURCE_DIR "/deploy/scenarios/ugv3_campus.yaml", "--out", dataset,
               "--duration", std::to_string(seconds), "--quiet"},
              dir + "/sim.log");
  int code = -1;
  return sim.wait(120s, &code) && code == 0 ? dataset : std::string();
}

long wait_for_robots(const std::string& dir, int robots) {
  const bool done = wait_until([&] {
    for (int r = 0; r < robots; ++r)
      if (read_file(dir + "/robot" + std::to_string(r) + "/done.json").empty()) return false;
    return true;
  }, 150s);
  if (!done) return -1;
  long sent = 0;
  for (int r = 0; r < robots; ++r)
    sent += nlohmann::json::parse(read_file(dir + "/robot" + std::to_string(r) + "/done.json"))["keyframes_sent"].get<long>();
  return sent;
}

long journal_lines(const std::string& dir) {
  const std::string j = read_file(dir + "/server/keyframes.csv");
  return std::max(0L, static_cast<long>(std::count(j.begin(), j.end(), '\n')) - 1);
}

Journal read_journal(const std::string& path) {
  Journal j;
  std::string text = read_file(path);
  text.erase(text.find_last_of('\n') == std::string::npos ? 0 : text.find_last_of('\n') + 1);
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::istringstream fields(line);
    std::string robot, session, index;
    std::getline(fields, robot, ',');
    std::getline(fields, session, ',');
    std::getline(fields, index, ',');
    j.indices[std::stoi(robot)].push_back(std::stol(index));
    ++j.sessions[std::stoi(robot)][std::stol(session)];
    ++j.lines;
  }
  return j;
}

std::vector<TumPosition> read_tum_positions(const std::string& path) {
  std::vector<TumPosition> out;
  std::istringstream in(read_file(path));
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    TumPosition p{};
    if (fields >> p.t >> p.x >> p.y >> p.z) out.push_back(p);
  }
  return out;
}

Swarm::Swarm(const std::string& dir, const std::string& dataset, int robot_count,
             const std::vector<std::string>& server_extra, const std::vector<std::string>& robot_extra) {
  const std::string domain = std::to_string(random_domain());
  std::vector<std::string> args{CENTRAL_SERVER, "--domain", domain, "--out", dir + "/server", "--dataset", dataset};
  args.insert(args.end(), server_extra.begin(), server_extra.end());
  server = std::make_unique<Process>(args, dir + "/server.log");
  server_args_ = args;
  server_log_ = dir + "/server.log";
  for (int r = 0; r < robot_count; ++r) {
    const std::string name = "/robot" + std::to_string(r);
    args = {ROBOT_NODE, "--robot-id", std::to_string(r), "--domain", domain, "--dataset", dataset, "--out", dir + name};
    args.insert(args.end(), robot_extra.begin(), robot_extra.end());
    robots.push_back(std::make_unique<Process>(args, dir + name + ".log"));
  }
}

bool Swarm::restart_server(const std::string& log_path) {
  server->signal(SIGKILL);
  if (!server->wait(10s)) return false;
  server = std::make_unique<Process>(server_args_, log_path);
  server_log_ = log_path;
  return true;
}

std::string Swarm::stop(const std::string& dir) {
  server->signal(SIGTERM);
  int code = -1;
  if (!server->wait(60s, &code) || code != 0) return "the server did not stop cleanly:\n" + read_file(server_log_);
  for (auto& r : robots) r->signal(SIGTERM);
  for (std::size_t r = 0; r < robots.size(); ++r) {
    const std::string log = dir + "/robot" + std::to_string(r) + ".log";
    if (!robots[r]->wait(20s, &code) || code != 0) return "robot " + std::to_string(r) + " did not stop cleanly:\n" + read_file(log);
  }
  return "";
}

}  // namespace colrio::test
