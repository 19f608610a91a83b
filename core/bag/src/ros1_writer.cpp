#include "colrio/bag/ros1_writer.hpp"

#include <limits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {

void Ros1Writer::write_length(std::size_t count) {
  if (count > std::numeric_limits<std::uint32_t>::max()) {
    throw MessageError("ROS 1 array of " + std::to_string(count) +
                       " elements does not fit a uint32 count");
  }
  write(static_cast<std::uint32_t>(count));
}

void Ros1Writer::write_string(const std::string& text) {
  write_length(text.size());
  append(text.data(), text.size());
}

}  // namespace colrio::bag
