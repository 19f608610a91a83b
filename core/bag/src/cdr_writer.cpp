#include "colrio/bag/cdr_writer.hpp"

#include <limits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {

namespace {
constexpr std::size_t kHeaderSize = 4;
}  // namespace

CdrWriter::CdrWriter(std::vector<std::uint8_t>& out) : out_(out) {
  static constexpr std::uint8_t kCdrLe[kHeaderSize] = {0x00, 0x01, 0x00, 0x00};  // CDR_LE, options 0
  out_.assign(kCdrLe, kCdrLe + kHeaderSize);
}

void CdrWriter::append(const void* data, std::size_t n) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  out_.insert(out_.end(), bytes, bytes + n);
}

void CdrWriter::align(std::size_t n) {
  const std::size_t body = out_.size() - kHeaderSize;
  const std::size_t padded = (body + n - 1) / n * n;
  out_.resize(kHeaderSize + padded, 0);
}

void CdrWriter::write_length(std::size_t count) {
  if (count > std::numeric_limits<std::uint32_t>::max()) {
    throw MessageError("CDR sequence of " + std::to_string(count) +
                       " elements does not fit a uint32 count");
  }
  write(static_cast<std::uint32_t>(count));
}

void CdrWriter::write_string(const std::string& text) {
  write_length(text.size() + 1);
  append(text.data(), text.size());
  out_.push_back(0);
}

}  // namespace colrio::bag
