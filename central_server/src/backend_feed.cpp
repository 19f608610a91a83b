#include "backend_feed.hpp"

#include <algorithm>
#include <cmath>

#include <spdlog/spdlog.h>

namespace colrio::server {

BackendFeed::BackendFeed(const MapperSettings& settings)
    : keyframes_per_robot_(settings.update_keyframes_per_robot),
      mapper_(std::make_unique<backend::SwarmMapper>(to_mapper_config(settings))) {}

BackendFeed::~BackendFeed() = default;

void BackendFeed::add_keyframe(backend::MapperKeyframe keyframe) {
  if (fed_.robots[keyframe.robot].keyframes++ == 0) ++keyframe_robots_;
  ++fed_.keyframes;
  ++since_update_;
  if (std::isfinite(keyframe.stamp)) newest_stamp_ = std::max(newest_stamp_, keyframe.stamp);
  try {
    mapper_->add_keyframe(std::move(keyframe));
  } catch (const std::exception& e) {
    spdlog::warn("back-end: keyframe not added: {}", e.what());
  }
}

void BackendFeed::add_cloud(backend::MapperCloud cloud) {
  ++fed_.robots[cloud.robot].clouds;
  ++fed_.clouds;
  try {
    mapper_->add_cloud(std::move(cloud));
  } catch (const std::exception& e) {
    spdlog::warn("back-end: cloud not added: {}", e.what());
  }
}

void BackendFeed::add_ranges(std::uint16_t robot, const std::vector<backend::MapperRange>& ranges) {
  ++fed_.range_batches;
  fed_.ranges += ranges.size();
  fed_.robots[robot].ranges += ranges.size();
  for (const auto& r : ranges) mapper_->add_range(r);
}

bool BackendFeed::update_due() const {
  return since_update_ > 0 && since_update_ >= keyframe_robots_ * keyframes_per_robot_;
}

backend::MapperUpdate BackendFeed::update() {
  since_update_ = 0;
  ++fed_.updates;
  const backend::MapperUpdate u = mapper_->update();
  log(u);
  return u;
}

backend::MapperUpdate BackendFeed::finish() {
  const backend::MapperUpdate u = mapper_->finish();
  log(u);
  return u;
}

void BackendFeed::log(const backend::MapperUpdate& u) {
  for (const auto robot : u.newly_aligned) spdlog::info("back-end: robot {} joined the world frame", robot);
  for (const std::string& line : u.alignment_log) spdlog::info("back-end: {}", line);
  const auto& c = mapper_->counters();
  const std::size_t loops = c.intra_accepted + c.inter_accepted;
  if (loops != logged_loops_ || u.solve_ms > 500.0) {
    spdlog::info("back-end: {} keyframes, loops intra {} / inter {} accepted, {} / {} rejected, {} GNC outliers, "
                 "{} ranges ({} GNC outliers), solve {:.0f} ms, loops {:.0f} ms",
                 c.keyframes, c.intra_accepted, c.inter_accepted, c.intra_rejected, c.inter_rejected,
                 c.gnc_loop_outliers, c.ranges_added, c.gnc_range_outliers, u.solve_ms, u.loops_ms);
    logged_loops_ = loops;
  }
}

}  // namespace colrio::server
