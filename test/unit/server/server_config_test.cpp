#include <gtest/gtest.h>

#include <fstream>

#include <colrio/qos/config.hpp>

#include "server_config.hpp"

namespace {
std::string write_temp(const std::string& text) {
  const std::string path = ::testing::TempDir() + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_server_config.yaml";
  std::ofstream(path) << text;
  return path;
}
std::string error_of(const std::string& yaml) {
  try {
    colrio::server::load_server_config(write_temp(yaml));
  } catch (const colrio::qos::ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ServerConfig, ReadsEveryKey) {
  const auto c = colrio::server::load_server_config(write_temp(
      "dds: {domain: 4, transport: discovery_client, discovery_server: '10.0.0.2:11811'}\n"
      "out_dir: /tmp/x\nstatus_period_s: 0.5\nclock_warn_ms: 5\nqueue_capacity: 8\n"
      "limits: {max_robots: 10, max_cloud_points: 1000, max_cloud_bytes: 2000, max_descriptor_bytes: 30,"
      " max_ranges_per_batch: 40}\n"
      "backend: {uwb_max_rssi_gap_db: 7.5, map_format: ply, calibrate_noise: true}\n"));
  EXPECT_EQ(c.dds.domain_id, 4);
  EXPECT_EQ(c.dds.transport, "discovery_client");
  EXPECT_EQ(c.dds.discovery_server, "10.0.0.2:11811");
  EXPECT_EQ(c.out_dir, "/tmp/x");
  EXPECT_DOUBLE_EQ(c.status_period_s, 0.5);
  EXPECT_DOUBLE_EQ(c.clock_warn_ms, 5.0);
  EXPECT_EQ(c.queue_capacity, 8u);
  EXPECT_EQ(c.limits.max_robots, 10);
  EXPECT_EQ(c.limits.max_cloud_points, 1000u);
  EXPECT_EQ(c.limits.max_cloud_bytes, 2000u);
  EXPECT_EQ(c.limits.max_descriptor_bytes, 30u);
  EXPECT_EQ(c.limits.max_ranges_per_batch, 40u);
  EXPECT_DOUBLE_EQ(c.uwb_max_rssi_gap_db.value_or(0.0), 7.5);
  EXPECT_EQ(c.map_format, "ply");
  EXPECT_TRUE(c.calibrate_noise);
  EXPECT_FALSE(colrio::server::load_server_config(write_temp("out_dir: x\n")).uwb_max_rssi_gap_db);
}

TEST(ServerConfig, ErrorsNameTheKey) {
  EXPECT_NE(error_of("limits: {max_robots: 0}\n").find("limits.max_robots"), std::string::npos);
  EXPECT_NE(error_of("limits: {max_robots: 70000}\n").find("limits.max_robots"), std::string::npos);
  EXPECT_NE(error_of("limits: {max_robot: 3}\n").find("unknown key"), std::string::npos);
  EXPECT_NE(error_of("status_period_s: 0\n").find("status_period_s"), std::string::npos);
  EXPECT_NE(error_of("clock_warn_ms: -1\n").find("clock_warn_ms"), std::string::npos);
  EXPECT_NE(error_of("queue_capacity: -1\n").find("queue_capacity"), std::string::npos);
  EXPECT_NE(error_of("out_dir: [a]\n").find("out_dir"), std::string::npos);
  EXPECT_NE(error_of("backend: {uwb_max_rssi_gap_db: -1}\n").find("backend.uwb_max_rssi_gap_db"), std::string::npos);
  EXPECT_NE(error_of("backend: {uwb_max_rssi_gap_db: .nan}\n").find("backend.uwb_max_rssi_gap_db"), std::string::npos);
  EXPECT_NE(error_of("backend: {uwb_min_quality: 0.6}\n").find("replaced by backend.uwb_max_rssi_gap_db"), std::string::npos);
  const std::string format = error_of("backend: {map_format: las}\n");
  EXPECT_NE(format.find("backend.map_format': map format 'las' is not one of pcd | pcd-compressed | ply"),
            std::string::npos) << format;
  EXPECT_EQ(error_of("out_dir: here\n"), "");
}

TEST(ServerConfig, UpdatesByKeyframesPerRobot) {
  EXPECT_EQ(colrio::server::load_server_config(write_temp("out_dir: x\n")).update_keyframes_per_robot, 1u);
  EXPECT_EQ(colrio::server::load_server_config(write_temp("backend: {update_keyframes_per_robot: 3}\n"))
                .update_keyframes_per_robot, 3u);
  EXPECT_NE(error_of("backend: {update_keyframes_per_robot: 0}\n").find("backend.update_keyframes_per_robot"),
            std::string::npos);
  // The key it replaced is an unknown key that says what replaced it.
  const std::string replaced = error_of("backend: {update_period_s: 1.0}\n");
  EXPECT_NE(replaced.find("key 'backend.update_period_s': unknown key"), std::string::npos) << replaced;
  EXPECT_NE(replaced.find("replaced by backend.update_keyframes_per_robot"), std::string::npos) << replaced;
  EXPECT_EQ(error_of("backend: {update_perod_s: 1.0}\n").find("replaced"), std::string::npos);
}

TEST(ServerConfig, TheDeployedFileLoads) {
  const auto c = colrio::server::load_server_config(COLRIO_SOURCE_DIR "/deploy/config/server.yaml");
  EXPECT_EQ(c.update_keyframes_per_robot, 1u);
}
