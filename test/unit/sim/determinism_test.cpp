// Same scenario and seed give byte-identical datasets (whatever the thread count); a different
// seed changes the noise but not the world (ground truth is identical); `realism: none` gives the
// bytes of a scenario without the key.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "colrio/sim/scenario.hpp"
#include "colrio/sim/simulator.hpp"

using namespace colrio::sim;
namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("colrio_sim_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(dir);
  return dir;
}

}  // namespace

TEST(Determinism, SameSeedSameBytesDifferentSeedDifferentNoise) {
  const Simulation sim(load_scenario(std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/ugv3_campus.yaml"));
  SimulationOptions options;
  options.duration = 0.6;
  options.threads = 2;
  const fs::path a = temp_dir("a"), b = temp_dir("b"), c = temp_dir("c");
  sim.write_dataset(a, options);
  options.threads = 1;
  sim.write_dataset(b, options);
  options.seed = 12345;
  sim.write_dataset(c, options);

  std::size_t files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a)) {
    if (!entry.is_regular_file()) continue;
    ++files;
    const fs::path rel = fs::relative(entry.path(), a);
    const std::string bytes_a = slurp(entry.path());
    EXPECT_EQ(bytes_a, slurp(b / rel)) << rel << " differs between runs with the same seed";
    const std::string bytes_c = slurp(c / rel);
    if (rel.parent_path() == "ground_truth") {
      EXPECT_EQ(bytes_a, bytes_c) << rel << ": the seed must not change the world or the motion";
    } else if (rel.extension() == ".bin") {
      EXPECT_NE(bytes_a, bytes_c) << rel << ": a different seed must change the noise";
    }
  }
  EXPECT_EQ(files, 1u + 4u * sim.robot_count());
  for (const auto& d : {a, b, c}) fs::remove_all(d);
}

TEST(Determinism, RealismNoneGivesTheBytesOfAScenarioWithoutTheKey) {
  const std::string campus = std::string(COLRIO_SOURCE_DIR) + "/deploy/scenarios/ugv3_campus.yaml";
  SimulationOptions options;
  options.duration = 0.4;
  const fs::path a = temp_dir("plain"), b = temp_dir("none");
  Simulation(load_scenario(campus)).write_dataset(a, options);
  Simulation(load_scenario(campus, std::string("none"))).write_dataset(b, options);
  std::size_t files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a)) {
    if (!entry.is_regular_file()) continue;
    ++files;
    EXPECT_EQ(slurp(entry.path()), slurp(b / fs::relative(entry.path(), a))) << entry.path();
  }
  EXPECT_EQ(files, 1u + 4u * 3u);
  fs::remove_all(a);
  fs::remove_all(b);
}
