// Runs every file of the fuzzer's seed corpus (test/fuzz/corpus/codec) through the decoder, so CI
// exercises it without libFuzzer. Files named valid_* must decode; every other file must be
// rejected with DecodeError (never another exception, never a crash).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "colrio/codec/cloud_codec.hpp"

namespace colrio::codec {
namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(CodecFuzzCorpus, EveryFileDecodesOrIsRejected) {
  const fs::path dir = fs::path(COLRIO_SOURCE_DIR) / "test/fuzz/corpus/codec";
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  std::size_t valid = 0, corrupt = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    const std::vector<std::uint8_t> blob = read_bytes(entry.path());
    if (name.rfind("valid_", 0) == 0) {
      ++valid;
      const BlobInfo info = inspect_blob(blob.data(), blob.size());
      const geometry::PointCloud cloud = decode_cloud(blob);
      EXPECT_EQ(cloud.size(), info.point_count);
      EXPECT_EQ(cloud.has_intensity(), info.has_intensity && info.point_count > 0);
      EXPECT_TRUE(cloud.consistent());
    } else {
      ++corrupt;
      EXPECT_THROW(decode_cloud(blob), DecodeError);
    }
  }
  EXPECT_GE(valid, 3u);
  EXPECT_GE(corrupt, 3u);
}

}  // namespace
}  // namespace colrio::codec
