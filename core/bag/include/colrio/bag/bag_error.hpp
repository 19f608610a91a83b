#pragma once
// The one exception the bag module throws: for a bad file, a bad record or a message that does not
// decode. Its text names the file, and where known the topic and the message's index in it, so a
// user can find the offending record in a multi-gigabyte bag.
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace colrio::bag {

class BagError : public std::runtime_error {
 public:
  /// "FILE: WHAT", or "FILE: topic TOPIC, message INDEX: WHAT" when the record is known.
  BagError(const std::string& file, const std::string& what, const std::string& topic = {},
           std::optional<std::uint64_t> index = std::nullopt);

  const std::string& file() const { return file_; }
  const std::string& topic() const { return topic_; }
  std::optional<std::uint64_t> index() const { return index_; }

 private:
  std::string file_, topic_;
  std::optional<std::uint64_t> index_;
};

/// A message body that does not decode (truncated, wrong encapsulation, a field out of range).
/// Decoders throw it without knowing where the bytes came from; the caller rethrows it as a
/// BagError naming the file, topic and index.
class MessageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace colrio::bag
