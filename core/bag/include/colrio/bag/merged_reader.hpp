#pragma once
// Several bag readers as one stream: a split rosbag2 bag's files, or bags recorded side by side.
// Messages come in (receive time, reader order): a k-way merge that holds one pending message per
// reader and swaps buffers with the caller, so nothing is copied or reallocated in steady state.
// Topics are the union of the readers' topics in first-seen order (a name in two readers is one
// topic; their types and serialisations must agree); counts are summed, and BagMessage::index is
// counted over the merged stream, so a topic split over files is numbered 0..n-1 throughout.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "colrio/bag/bag_reader.hpp"

namespace colrio::bag {

class MergedReader final : public BagReader {
 public:
  /// `path` is what path() reports (the split bag's directory). Throws BagError for a topic whose
  /// type or serialisation differs between two readers.
  MergedReader(std::filesystem::path path, std::vector<std::unique_ptr<BagReader>> parts);

  const std::vector<TopicInfo>& topics() const override { return topics_; }
  /// Passes each reader the selected names it has; a reader with none of them is not read.
  void select(const std::vector<std::string>& topic_names) override;
  bool next(BagMessage& message) override;
  const std::filesystem::path& path() const override { return path_; }
  /// Over the readers that hold messages (an empty one reports (0, 0) and is ignored).
  std::int64_t start_time_ns() const override { return start_ns_; }
  std::int64_t end_time_ns() const override { return end_ns_; }

 private:
  struct Part {
    std::unique_ptr<BagReader> reader;
    std::vector<std::size_t> topic_map;  // the reader's topic index -> topics_ index
    bool active = true;                  // false when select() left it nothing to read
    BagMessage head;                     // its next message, while it is in the heap
  };

  void add_topics(Part& part);
  bool later(std::size_t a, std::size_t b) const;  // heap order: does part a come after part b?
  void push(std::size_t part);

  std::filesystem::path path_;
  std::vector<Part> parts_;
  std::vector<TopicInfo> topics_;
  std::int64_t start_ns_ = 0, end_ns_ = 0;

  std::vector<std::size_t> heap_;    // parts with a pending head, earliest on top
  std::vector<std::size_t> refill_;  // parts to read a head from before the next message
  bool primed_ = false;
  std::vector<std::uint64_t> next_index_;
};

}  // namespace colrio::bag
