#include "colrio/bag/ros1_wire.hpp"

namespace colrio::bag {

void Ros1Reader::require(std::size_t n, const char* what) const {
  if (n > end_ - pos_) {
    throw MessageError(std::string("ROS 1 message truncated: ") + what + " of " +
                       std::to_string(n) + " bytes at offset " + std::to_string(pos_) + " with " +
                       std::to_string(end_ - pos_) + " left");
  }
}

std::string Ros1Reader::read_string() {
  const std::uint32_t length = read<std::uint32_t>();
  require(length, "a string");
  std::string s(reinterpret_cast<const char*>(data_ + pos_), length);
  pos_ += length;
  return s;
}

std::uint32_t Ros1Reader::read_length(std::size_t min_element_size) {
  const std::uint32_t count = read<std::uint32_t>();
  if (min_element_size > 0 && count > (end_ - pos_) / min_element_size) {
    throw MessageError("ROS 1 array of " + std::to_string(count) + " elements at offset " +
                       std::to_string(pos_) + " does not fit the " +
                       std::to_string(end_ - pos_) + " bytes left");
  }
  return count;
}

const std::uint8_t* Ros1Reader::read_bytes(std::size_t n) {
  require(n, "a byte run");
  const std::uint8_t* p = data_ + pos_;
  pos_ += n;
  return p;
}

}  // namespace colrio::bag
