// Chunk decompression for the MCAP reader: "" (stored), "lz4" (one LZ4 frame, lz4frame.h) and
// "zstd" (zstd.h). The output buffer is sized by the chunk's uncompressed_size, which the caller
// has already bounded; a stream that would write more, or less, is refused rather than trusted.
#include <lz4frame.h>
#include <zstd.h>

#include <cstring>
#include <memory>

#include "colrio/bag/mcap_records.hpp"

namespace colrio::bag::mcap {
namespace {

std::string size_mismatch(const char* compression, std::uint64_t produced, std::uint64_t stated) {
  return std::string(compression) + " chunk decompresses to " + std::to_string(produced) +
         " bytes, its uncompressed_size says " + std::to_string(stated);
}

struct Lz4ContextDeleter {
  void operator()(LZ4F_dctx* context) const { LZ4F_freeDecompressionContext(context); }
};

void decompress_lz4(const std::uint8_t* data, std::size_t size, std::vector<std::uint8_t>& out) {
  LZ4F_dctx* raw = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION))) {
    throw RecordError("lz4: cannot create a decompression context");
  }
  std::unique_ptr<LZ4F_dctx, Lz4ContextDeleter> context(raw);
  std::size_t consumed = 0, produced = 0, hint = 1;
  std::uint8_t overflow = 0;  // written to only when the stream holds more than stated
  while (hint != 0) {
    if (consumed == size) throw RecordError("lz4 chunk: the frame is cut off");
    const bool full = produced == out.size();
    std::uint8_t* dst = full ? &overflow : out.data() + produced;
    std::size_t dst_size = full ? 1 : out.size() - produced, src_size = size - consumed;
    hint = LZ4F_decompress(context.get(), dst, &dst_size, data + consumed, &src_size, nullptr);
    if (LZ4F_isError(hint)) {
      throw RecordError(std::string("lz4 chunk does not decompress: ") + LZ4F_getErrorName(hint));
    }
    if (full && dst_size > 0) {
      throw RecordError("lz4 chunk decompresses to more than its uncompressed_size (" +
                        std::to_string(out.size()) + " bytes)");
    }
    if (src_size == 0 && dst_size == 0)
      throw RecordError("lz4 chunk: the decoder makes no progress");
    consumed += src_size;
    produced += dst_size;
  }
  if (consumed != size) {
    throw RecordError("lz4 chunk: " + std::to_string(size - consumed) +
                      " bytes after the end of the frame");
  }
  if (produced != out.size()) throw RecordError(size_mismatch("lz4", produced, out.size()));
}

void decompress_zstd(const std::uint8_t* data, std::size_t size, std::vector<std::uint8_t>& out) {
  std::uint8_t empty = 0;  // zstd wants a valid pointer even for an empty output
  const std::size_t produced =
      ZSTD_decompress(out.empty() ? &empty : out.data(), out.size(), data, size);
  if (ZSTD_isError(produced)) {
    throw RecordError(std::string("zstd chunk does not decompress into its uncompressed_size (") +
                      std::to_string(out.size()) + " bytes): " + ZSTD_getErrorName(produced));
  }
  if (produced != out.size()) throw RecordError(size_mismatch("zstd", produced, out.size()));
}

}  // namespace

void decompress_chunk(const std::string& compression, const std::uint8_t* data, std::size_t size,
                      std::uint64_t uncompressed_size, std::vector<std::uint8_t>& out) {
  if (compression != "" && compression != "lz4" && compression != "zstd") {
    throw RecordError("unsupported chunk compression \"" + compression +
                      "\" (this reader knows \"\", \"lz4\" and \"zstd\")");
  }
  if (compression.empty() && size != uncompressed_size) {
    throw RecordError(size_mismatch("uncompressed", size, uncompressed_size));
  }
  out.resize(static_cast<std::size_t>(uncompressed_size));
  if (compression.empty()) {
    if (size > 0) std::memcpy(out.data(), data, size);
  } else if (compression == "lz4") {
    decompress_lz4(data, size, out);
  } else {
    decompress_zstd(data, size, out);
  }
}

}  // namespace colrio::bag::mcap
