// Chunk decompression for ROS 1 bags: bz2 (one bzip2 stream) and lz4 (roslz4 writes one standard
// LZ4 frame). The output buffer grows with what the stream really produces, up to one byte past
// the declared size, so a corrupt size field costs no allocation and an overlong stream is caught.
#include <bzlib.h>
#include <lz4frame.h>

#include <algorithm>

#include "ros1_bag_format.hpp"

namespace colrio::bag::ros1 {
namespace {

/// Makes room for more output: doubles `out`, never past `cap`. False when it is at `cap`.
bool grow(std::vector<std::uint8_t>& out, std::size_t cap) {
  if (out.size() >= cap) return false;
  out.resize(std::min(cap, std::max<std::size_t>(out.size() * 2, 1 << 16)));
  return true;
}

void check_size(const char* codec, std::size_t produced, std::uint32_t declared) {
  if (produced != declared) {
    const std::string got =
        produced > declared ? "more than" : std::to_string(produced) + " bytes, not";
    throw FormatError(std::string(codec) + " chunk decompresses to " + got + " the " +
                      std::to_string(declared) + " bytes its header declares");
  }
}

std::string bz2_error(int rc) {
  switch (rc) {
    case BZ_DATA_ERROR: return "corrupt data (BZ_DATA_ERROR)";
    case BZ_DATA_ERROR_MAGIC: return "not bzip2 data (BZ_DATA_ERROR_MAGIC)";
    case BZ_MEM_ERROR: return "out of memory (BZ_MEM_ERROR)";
    default: return "error " + std::to_string(rc);
  }
}

void decompress_bz2(const std::vector<std::uint8_t>& in, std::uint32_t size,
                    std::vector<std::uint8_t>& out) {
  bz_stream stream{};
  if (BZ2_bzDecompressInit(&stream, 0, 0) != BZ_OK) throw FormatError("bz2: cannot initialise");
  struct End { bz_stream* s; ~End() { BZ2_bzDecompressEnd(s); } } end{&stream};
  stream.next_in = const_cast<char*>(reinterpret_cast<const char*>(in.data()));
  stream.avail_in = static_cast<unsigned>(in.size());  // a record's data length is a uint32
  const std::size_t cap = std::size_t{size} + 1;
  out.clear();
  std::size_t produced = 0;
  for (;;) {
    if (produced == out.size() && !grow(out, cap)) check_size("bz2", produced, size);
    stream.next_out = reinterpret_cast<char*>(out.data() + produced);
    stream.avail_out = static_cast<unsigned>(out.size() - produced);
    const int rc = BZ2_bzDecompress(&stream);
    produced = out.size() - stream.avail_out;
    if (rc == BZ_STREAM_END) break;
    if (rc != BZ_OK) throw FormatError("bz2 chunk does not decompress: " + bz2_error(rc));
    if (stream.avail_in == 0 && stream.avail_out != 0) {
      throw FormatError("bz2 chunk ends before its stream does (truncated data)");
    }
  }
  if (stream.avail_in != 0) {
    throw FormatError("bz2 chunk has " + std::to_string(stream.avail_in) +
                      " bytes after the end of its stream");
  }
  check_size("bz2", produced, size);
  out.resize(produced);
}

void decompress_lz4(const std::vector<std::uint8_t>& in, std::uint32_t size,
                    std::vector<std::uint8_t>& out) {
  LZ4F_dctx* context = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&context, LZ4F_VERSION))) {
    throw FormatError("lz4: cannot initialise");
  }
  struct Free { LZ4F_dctx* c; ~Free() { LZ4F_freeDecompressionContext(c); } } free_context{context};
  const std::size_t cap = std::size_t{size} + 1;
  out.clear();
  std::size_t produced = 0, consumed = 0;
  for (;;) {
    if (produced == out.size() && !grow(out, cap)) check_size("lz4", produced, size);
    std::size_t out_room = out.size() - produced, in_left = in.size() - consumed;
    const std::size_t rc = LZ4F_decompress(context, out.data() + produced, &out_room,
                                           in.data() + consumed, &in_left, nullptr);
    if (LZ4F_isError(rc)) {
      throw FormatError(std::string("lz4 chunk does not decompress: ") + LZ4F_getErrorName(rc));
    }
    produced += out_room;
    consumed += in_left;
    if (rc == 0) break;  // the frame is complete
    if (out_room == 0 && in_left == 0) {
      throw FormatError("lz4 chunk ends before its frame does (truncated data)");
    }
  }
  if (consumed != in.size()) {
    throw FormatError("lz4 chunk has " + std::to_string(in.size() - consumed) +
                      " bytes after the end of its frame");
  }
  check_size("lz4", produced, size);
  out.resize(produced);
}

}  // namespace

void decompress_chunk(const std::string& compression, std::vector<std::uint8_t>& in,
                      std::uint32_t uncompressed_size, std::vector<std::uint8_t>& out) {
  if (compression == "none") {
    if (in.size() != uncompressed_size) {
      throw FormatError("uncompressed chunk holds " + std::to_string(in.size()) +
                        " bytes, not the " + std::to_string(uncompressed_size) +
                        " bytes its header declares");
    }
    out.swap(in);
  } else if (compression == "bz2") {
    decompress_bz2(in, uncompressed_size, out);
  } else if (compression == "lz4") {
    decompress_lz4(in, uncompressed_size, out);
  } else {
    throw FormatError("chunk compression '" + compression +
                      "' is not one of none, bz2, lz4");
  }
}

}  // namespace colrio::bag::ros1
