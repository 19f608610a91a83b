#pragma once
// The back end as the server drives it, live or replaying its journal: the mapper, fed keyframes
// and range batches in one order, updated after every K keyframes fed, where K is the number of
// robots that have sent a keyframe so far times update_keyframes_per_robot. So what each update
// sees depends on the order of the input only, not on when it arrived.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include <colrio/backend/swarm_mapper.hpp>

#include "mapper_settings.hpp"

namespace colrio::server {

/// What was fed, per robot (that sent a keyframe or a range batch) and in all.
struct FedInput {
  struct Robot {
    std::size_t keyframes = 0, clouds = 0, ranges = 0;
  };
  std::map<std::uint16_t, Robot> robots;
  std::size_t keyframes = 0, clouds = 0, range_batches = 0, ranges = 0, updates = 0;
};

class BackendFeed {
 public:
  explicit BackendFeed(const MapperSettings& settings);
  ~BackendFeed();

  /// A keyframe the mapper refuses (backend::SwarmMapper::add_keyframe throws) is logged and
  /// counted as fed: the schedule follows the input, not the mapper's verdict.
  void add_keyframe(backend::MapperKeyframe keyframe);
  /// A keyframe's cloud, after the keyframe; one the mapper refuses is logged and counted as fed.
  void add_cloud(backend::MapperCloud cloud);
  /// One batch's ranges; the mapper places them at the next update.
  void add_ranges(std::uint16_t robot, const std::vector<backend::MapperRange>& ranges);
  /// K keyframes have been fed since the last update.
  bool update_due() const;
  /// update() with its log lines; the live server calls it when update_due(), a replay at the
  /// journal's markers.
  backend::MapperUpdate update();
  backend::MapperUpdate finish();

  const backend::SwarmMapper& mapper() const { return *mapper_; }
  const FedInput& fed() const { return fed_; }
  /// The newest keyframe stamp fed so far (source seconds; 0 before any): the time of the estimate.
  double newest_stamp() const { return newest_stamp_; }

 private:
  void log(const backend::MapperUpdate& u);

  std::uint32_t keyframes_per_robot_;
  std::unique_ptr<backend::SwarmMapper> mapper_;
  FedInput fed_;
  std::size_t keyframe_robots_ = 0;  // robots that have sent a keyframe
  std::size_t since_update_ = 0;     // keyframes fed since the last update
  std::size_t logged_loops_ = 0;
  double newest_stamp_ = 0.0;
};

}  // namespace colrio::server
