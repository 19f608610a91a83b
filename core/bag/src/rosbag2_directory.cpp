// A rosbag2 directory: metadata.yaml names the storage and the files; each file is opened with its
// storage's reader and the files are merged in receive-time order (merged_reader.hpp).
#include <system_error>

#include <yaml-cpp/yaml.h>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/mcap.hpp"
#include "colrio/bag/merged_reader.hpp"
#include "colrio/bag/rosbag2_directory.hpp"
#include "colrio/bag/rosbag2_sqlite.hpp"

namespace colrio::bag {
namespace {

namespace fs = std::filesystem;

constexpr int kOldestVersion = 4;  // Foxy
constexpr int kNewestVersion = 9;  // Jazzy
constexpr std::uintmax_t kMaxMetadataBytes = 64u << 20;  // far above any real metadata.yaml

struct Rosbag2Metadata {
  std::string storage;  // "sqlite3" or "mcap"
  std::vector<fs::path> files;
};

// Reading metadata.yaml with errors naming the file and the line.
class MetadataFile {
 public:
  explicit MetadataFile(fs::path file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const YAML::Node& node, const std::string& what) const {
    const int line = node.Mark().line;
    throw BagError(file_.string(), (line >= 0 ? "line " + std::to_string(line + 1) + ": " : "") + what);
  }

  YAML::Node load() const {
    std::error_code ec;
    const auto size = fs::file_size(file_, ec);
    if (ec) throw BagError(file_.string(), "cannot read: " + ec.message());
    if (size > kMaxMetadataBytes) throw BagError(file_.string(), "too large for a metadata.yaml");
    try {
      const YAML::Node root = YAML::LoadFile(file_.string());
      if (!root.IsMap() || !root["rosbag2_bagfile_information"].IsMap()) {
        throw BagError(file_.string(), "no map rosbag2_bagfile_information: not a rosbag2 metadata file");
      }
      return root["rosbag2_bagfile_information"];
    } catch (const YAML::Exception& e) {
      throw BagError(file_.string(), std::string("not valid YAML: ") + e.what());
    }
  }

  template <class T>
  T get(const YAML::Node& map, const char* key) const {
    const YAML::Node node = map[key];
    if (!node) fail(map, std::string("no key ") + key);
    try {
      return node.as<T>();
    } catch (const YAML::Exception&) {
      fail(node, std::string(key) + ": not a valid value");
    }
  }

  const fs::path& path() const { return file_; }

 private:
  fs::path file_;
};

// relative_file_paths (every version), or files[].path (version 5 on). Since version 4 the paths
// are relative to the bag directory; an absolute one is kept.
std::vector<fs::path> listed_files(const MetadataFile& file, const YAML::Node& info, const fs::path& dir) {
  std::vector<std::string> names;
  if (info["relative_file_paths"] && !info["relative_file_paths"].IsNull()) {
    names = file.get<std::vector<std::string>>(info, "relative_file_paths");
  } else if (info["files"] && !info["files"].IsNull()) {
    const YAML::Node files = info["files"];
    if (!files.IsSequence()) file.fail(files, "files: not a list");
    for (const auto& entry : files) names.push_back(file.get<std::string>(entry, "path"));
  }
  if (names.empty()) file.fail(info, "lists no files (relative_file_paths or files)");
  std::vector<fs::path> paths;
  for (const auto& name : names) {
    const fs::path listed(name);
    paths.push_back(listed.is_absolute() ? listed : dir / listed);
  }
  return paths;
}

Rosbag2Metadata read_metadata(const fs::path& dir) {
  const MetadataFile file(dir / "metadata.yaml");
  const YAML::Node info = file.load();
  const int version = file.get<int>(info, "version");
  if (version < kOldestVersion || version > kNewestVersion) {
    file.fail(info["version"], "metadata version " + std::to_string(version) + " is not supported (" +
                                   std::to_string(kOldestVersion) + " to " + std::to_string(kNewestVersion) + ")");
  }
  if (info["compression_format"] && !file.get<std::string>(info, "compression_format").empty()) {
    file.fail(info["compression_format"], "compressed bags (compression_format " +
                                              file.get<std::string>(info, "compression_format") +
                                              ") are not supported: decompress with ros2 bag convert");
  }
  Rosbag2Metadata metadata{file.get<std::string>(info, "storage_identifier"), listed_files(file, info, dir)};
  if (metadata.storage != "sqlite3" && metadata.storage != "mcap") {
    file.fail(info["storage_identifier"],
              "storage '" + metadata.storage + "' is not supported (sqlite3 or mcap)");
  }
  for (const auto& listed : metadata.files) {
    std::error_code ec;
    if (!fs::exists(listed, ec)) {
      throw BagError(listed.string(), "listed in " + file.path().string() + " but missing");
    }
  }
  return metadata;
}

}  // namespace

std::unique_ptr<BagReader> open_rosbag2_directory(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw BagError(dir.string(), "not a directory");
  const Rosbag2Metadata metadata = read_metadata(dir);
  std::vector<std::unique_ptr<BagReader>> parts;
  for (const auto& file : metadata.files) {
    parts.push_back(metadata.storage == "mcap" ? open_mcap(file) : open_rosbag2_sqlite(file));
  }
  return std::make_unique<MergedReader>(dir, std::move(parts));
}

}  // namespace colrio::bag
