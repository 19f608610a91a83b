// k-way merge of bag readers by (receive time, reader order), with a binary heap of part indexes.
#include "colrio/bag/merged_reader.hpp"

#include <algorithm>
#include <limits>

#include "colrio/bag/bag_error.hpp"

namespace colrio::bag {

MergedReader::MergedReader(std::filesystem::path path, std::vector<std::unique_ptr<BagReader>> parts)
    : path_(std::move(path)) {
  std::int64_t start = std::numeric_limits<std::int64_t>::max();
  std::int64_t end = std::numeric_limits<std::int64_t>::min();
  for (auto& reader : parts) {
    parts_.push_back(Part{std::move(reader), {}, true, {}});
    Part& part = parts_.back();
    add_topics(part);
    if (part.reader->start_time_ns() == 0 && part.reader->end_time_ns() == 0) continue;  // empty
    start = std::min(start, part.reader->start_time_ns());
    end = std::max(end, part.reader->end_time_ns());
  }
  if (start <= end) start_ns_ = start, end_ns_ = end;
  next_index_.assign(topics_.size(), 0);
}

void MergedReader::add_topics(Part& part) {
  for (const TopicInfo& topic : part.reader->topics()) {
    const long known = find_topic(topic.name);
    if (known < 0) {
      part.topic_map.push_back(topics_.size());
      topics_.push_back(topic);
      continue;
    }
    TopicInfo& merged = topics_[static_cast<std::size_t>(known)];
    if (merged.type != topic.type || merged.serialization != topic.serialization) {
      const auto first = std::find_if(parts_.begin(), parts_.end(), [&](const Part& p) {
        return p.reader->find_topic(topic.name) >= 0;
      });
      throw BagError(path_.string(),
                     "the topic is " + merged.type + " in " + first->reader->path().string() +
                         " but " + topic.type + " in " + part.reader->path().string() +
                         (merged.type == topic.type ? " (a different serialisation)" : ""),
                     topic.name);
    }
    merged.message_count += topic.message_count;
    part.topic_map.push_back(static_cast<std::size_t>(known));
  }
}

void MergedReader::select(const std::vector<std::string>& topic_names) {
  for (const auto& name : topic_names) {
    if (find_topic(name) < 0) throw BagError(path_.string(), "no such topic in the bag", name);
  }
  for (Part& part : parts_) {
    std::vector<std::string> own;
    for (const auto& name : topic_names) {
      if (part.reader->find_topic(name) >= 0) own.push_back(name);
    }
    part.active = topic_names.empty() || !own.empty();
    if (part.active) part.reader->select(own);
  }
  primed_ = false;  // start over
}

bool MergedReader::later(std::size_t a, std::size_t b) const {
  const std::int64_t ta = parts_[a].head.receive_time_ns, tb = parts_[b].head.receive_time_ns;
  return ta != tb ? ta > tb : a > b;
}

void MergedReader::push(std::size_t part) {
  if (!parts_[part].reader->next(parts_[part].head)) return;
  heap_.push_back(part);
  std::push_heap(heap_.begin(), heap_.end(), [this](std::size_t a, std::size_t b) { return later(a, b); });
}

// A part is read again only on the call after its message was handed out, and leaves `refill_`
// only once read: an error in its next message neither swallows the message already returned nor
// drops the part from the merge (a caller that skips the error goes on with it).
bool MergedReader::next(BagMessage& message) {
  if (!primed_) {
    heap_.clear();
    refill_.clear();
    for (std::size_t i = parts_.size(); i-- > 0;) {
      if (parts_[i].active) refill_.push_back(i);
    }
    next_index_.assign(topics_.size(), 0);
    primed_ = true;
  }
  while (!refill_.empty()) {
    push(refill_.back());
    refill_.pop_back();
  }
  if (heap_.empty()) return false;
  std::pop_heap(heap_.begin(), heap_.end(), [this](std::size_t a, std::size_t b) { return later(a, b); });
  const std::size_t part = heap_.back();
  heap_.pop_back();
  BagMessage& head = parts_[part].head;
  message.topic = parts_[part].topic_map[head.topic];
  message.receive_time_ns = head.receive_time_ns;
  message.index = next_index_[message.topic]++;
  std::swap(message.data, head.data);  // the caller's old buffer becomes the part's next one
  refill_.push_back(part);
  return true;
}

}  // namespace colrio::bag
