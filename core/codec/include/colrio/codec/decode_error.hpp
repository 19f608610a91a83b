#pragma once
// The one exception a decoder throws for bytes that do not form a valid blob (truncated, corrupt,
// oversized, unknown version). Receivers catch it per message and drop that message.
#include <stdexcept>

namespace colrio::codec {

class DecodeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace colrio::codec
