#include "colrio/bag/cdr.hpp"

#include <algorithm>
#include <cstdio>

namespace colrio::bag {

CdrReader::CdrReader(const std::uint8_t* data, std::size_t size) : body_(data + 4) {
  if (size < 4) {
    throw MessageError("CDR blob of " + std::to_string(size) +
                       " bytes has no 4-byte encapsulation header");
  }
  if (data[0] != 0x00 || data[1] > 0x01) {
    const unsigned id = (unsigned{data[0]} << 8) | data[1];
    const char* name = id == 0x0002 || id == 0x0003 ? " (PL_CDR, parameter list)"
                       : id >= 0x0006 && id <= 0x000b ? " (XCDR2)"
                                                      : "";
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%04x", id);
    throw MessageError(std::string("unsupported CDR encapsulation ") + hex + name +
                       ": only CDR_BE (0x0000) and CDR_LE (0x0001) are read");
  }
  little_endian_ = data[1] == 0x01;
  end_ = size - 4;
}

void CdrReader::require(std::size_t n, const char* what) const {
  if (n > end_ - pos_) {
    throw MessageError(std::string("CDR body truncated: ") + what + " of " + std::to_string(n) +
                       " bytes at offset " + std::to_string(pos_ + 4) + " with " +
                       std::to_string(end_ - pos_) + " left");
  }
}

void CdrReader::align(std::size_t n) {
  const std::size_t padded = (pos_ + n - 1) / n * n;
  // Padding past the end is only an error if something is read there.
  pos_ = std::min(padded, end_);
}

std::string CdrReader::read_string() {
  const std::uint32_t length = read<std::uint32_t>();
  if (length == 0) return {};  // some writers send 0 for an empty string instead of 1 + NUL
  require(length, "a string");
  const auto* chars = reinterpret_cast<const char*>(body_ + pos_);
  if (chars[length - 1] != '\0') {
    throw MessageError("CDR string at offset " + std::to_string(pos_ + 4) +
                       " has no terminating NUL");
  }
  pos_ += length;
  return std::string(chars, length - 1);
}

std::uint32_t CdrReader::read_length(std::size_t min_element_size) {
  const std::uint32_t count = read<std::uint32_t>();
  if (min_element_size > 0 && count > (end_ - pos_) / min_element_size) {
    throw MessageError("CDR sequence of " + std::to_string(count) + " elements at offset " +
                       std::to_string(pos_ + 4) + " does not fit the " +
                       std::to_string(end_ - pos_) + " bytes left");
  }
  return count;
}

const std::uint8_t* CdrReader::read_bytes(std::size_t n) {
  require(n, "a byte run");
  const std::uint8_t* p = body_ + pos_;
  pos_ += n;
  return p;
}

}  // namespace colrio::bag
