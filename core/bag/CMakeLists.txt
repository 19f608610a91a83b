# Recorded robot data without ROS: rosbag2 (sqlite3, MCAP) and ROS 1 bags, CDR and ROS 1 message
# decoding, the sensor messages a robot records, and VLP-16 packets.
colrio_module(bag DEPS colrio_geometry colrio_io)
# Storage libraries (found in the top-level CMakeLists.txt), private to the module.
target_link_libraries(colrio_bag PRIVATE SQLite::SQLite3 BZip2::BZip2 PkgConfig::LZ4 zstd::libzstd_shared)
