#pragma once
// MD5 (RFC 1321), for the ROS 1 message-definition checksums a ROS 1 bag's connections carry
// (ros1_bag_writer.hpp). Not for anything that needs a secure hash.
#include <string>
#include <string_view>

namespace colrio::bag {

/// The 32 lowercase hex digits of the MD5 digest of `bytes`.
std::string md5_hex(std::string_view bytes);

}  // namespace colrio::bag
