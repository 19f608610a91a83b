#pragma once
// A rosbag2 directory: metadata.yaml (any version from Foxy's 4 to Jazzy's 9) names the storage
// and the files of a split bag; the files are opened with their storage's reader and merged into
// one stream in receive-time order. Topics are the union over the files, in first-seen order.
//
// The files come from relative_file_paths, or files[].path when that is absent; they are relative
// to the directory (an absolute path is kept). storage_identifier is sqlite3 (rosbag2_sqlite.hpp)
// or mcap (mcap.hpp). Compressed bags (a compression_format) are refused. path() is the directory;
// the merge is MergedReader's (merged_reader.hpp): ties in file order, indexes counted over the
// whole bag. A listed file that is missing is a BagError naming it; a bad metadata.yaml, one
// naming metadata.yaml and the line.
#include <filesystem>
#include <memory>

#include "colrio/bag/bag_reader.hpp"

namespace colrio::bag {

std::unique_ptr<BagReader> open_rosbag2_directory(const std::filesystem::path& dir);

}  // namespace colrio::bag
