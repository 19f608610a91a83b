#include "colrio/bag/bag_reader.hpp"

#include <system_error>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "colrio/bag/ros1_bag.hpp"
#include "colrio/bag/rosbag2_directory.hpp"
#include "colrio/bag/rosbag2_sqlite.hpp"

namespace colrio::bag {

long BagReader::find_topic(const std::string& name) const {
  const auto& all = topics();
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (all[i].name == name) return static_cast<long>(i);
  }
  return -1;
}

std::unique_ptr<BagReader> open_bag(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    if (!std::filesystem::exists(path / "metadata.yaml", ec)) {
      throw BagError(path.string(), "a directory without metadata.yaml is not a rosbag2 bag");
    }
    return open_rosbag2_directory(path);
  }
  if (!std::filesystem::exists(path, ec)) throw BagError(path.string(), "no such file or directory");
  const std::string ext = path.extension().string();
  if (ext == ".db3") return open_rosbag2_sqlite(path);
  if (ext == ".mcap") return open_mcap(path);
  if (ext == ".bag") return open_ros1_bag(path);
  throw BagError(path.string(),
                 "not a bag: expected a rosbag2 directory, a .db3, .mcap or ROS 1 .bag file");
}

}  // namespace colrio::bag
