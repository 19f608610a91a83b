// Frame alignment from UWB ranges alone (frame_alignment.hpp).
#include <algorithm>
#include <map>
#include <set>

#include "colrio/backend/frame_alignment.hpp"

namespace colrio::backend {

namespace {

struct PosedRanges {
  std::vector<PosedRange> ranges;
  std::map<std::size_t, const Trajectory*> references;  // by id: sums over them in one order
};

/// Every range between `joining` and a settled robot, with both ends' poses at its time: robots
/// seen from different sides fix a frame that each alone leaves ill-conditioned. Only robots
/// aligned before this update are references: one that just joined is where its own alignment put
/// it, not yet solved with its ranges to everyone, and alignments chained through such robots
/// compound their errors (nine drones once joined in one update, the last with a residual rms of 8 m).
PosedRanges posed_ranges(const Trajectory& joining, const AlignmentContext& c) {
  PosedRanges out;
  for (const MapperRange& r : c.ranges) {
    const Trajectory* a = c.book.measuring(r);
    const Trajectory* b = a ? c.book.peer(r) : nullptr;
    if (!b) continue;
    const Trajectory* reference = a == &joining ? b : b == &joining ? a : nullptr;
    if (!reference || !reference->settled()) continue;
    const auto reference_world = body_at(*reference, c.graph, r.stamp, true, c.config.max_sample_gap_s);
    const auto joining_odom = body_at(joining, c.graph, r.stamp, false, c.config.max_sample_gap_s);
    if (!reference_world || !joining_odom) continue;  // both ends sampled
    PosedRange p;
    p.range.time = r.stamp;
    p.range.range = r.distance;
    p.range.variance = c.config.range_sigma * c.config.range_sigma;
    p.range.arm_reference = antenna_of(c.config, reference->robot);
    p.range.arm_peer = antenna_of(c.config, joining.robot);
    p.reference_world = *reference_world;
    p.peer_odom = *joining_odom;
    out.ranges.push_back(p);
    out.references.emplace(reference->id, reference);
  }
  return out;
}

/// The z of world_T_odom that puts `joining` as high above the ground as its LiDAR saw it, over
/// the ground under the references (their keyframes' estimates less their heights above ground,
/// averaged); 0 when a height is unknown. Each height is at the keyframe of its trajectory's first
/// cloud, often not the first keyframe's (on a bad radio that cloud may never come); the ground is
/// taken as level between them, as it always was between the robots' starts.
double start_height_offset(const Trajectory& joining, const std::map<std::size_t, const Trajectory*>& references,
                           const PoseGraph& graph) {
  double ground = 0.0;
  std::size_t n = 0;
  for (const auto& [id, r] : references)
    if (const auto& h = r->height_above_ground) {
      ground += graph.pose(r->key_at(h->position)).translation().z() - h->metres;
      ++n;
    }
  const auto& h = joining.height_above_ground;
  if (n == 0 || !h) return 0.0;
  return ground / static_cast<double>(n) + h->metres - joining.odom[h->position].translation().z();
}

/// At most max_alignment_ranges, evenly spread over time: the per-pair bias makes ranges of one
/// pair correlated, so thousands say little more than hundreds.
void thin_in_time(std::vector<PosedRange>& ranges, std::size_t max_ranges) {
  std::sort(ranges.begin(), ranges.end(), [](const PosedRange& x, const PosedRange& y) { return x.range.time < y.range.time; });
  if (ranges.size() <= max_ranges) return;
  std::vector<PosedRange> thinned;
  for (std::size_t i = 0; i < max_ranges; ++i) thinned.push_back(ranges[i * ranges.size() / max_ranges]);
  ranges = std::move(thinned);
}

}  // namespace

AlignmentDecision align_by_ranges(Trajectory& joining, const AlignmentContext& c) {
  const SwarmMapperConfig& config = c.config;
  AlignmentDecision decision;
  decision.strategy = AlignmentStrategy::ranges;
  decision.reason = AlignmentReason::too_few_ranges;
  PosedRanges posed = posed_ranges(joining, c);
  std::vector<PosedRange>& ranges = posed.ranges;
  if (ranges.size() < config.range_alignment.min_ranges) return decision;
  // Retried when the ranges have grown, or, after range-guided loops that came close (consistent
  // but not yet conditioned), when the joining robot has driven on: the overlap it shares with
  // the others grows with its path, not with the ranges.
  std::size_t& tried = joining.ranges_at_last_range_alignment;
  const bool drove_on = joining.guided_retry_at && joining.indices.size() >= *joining.guided_retry_at;
  decision.reason = AlignmentReason::not_due;
  if (tried > 0 && !drove_on &&
      static_cast<double>(ranges.size()) < config.range_alignment_growth * static_cast<double>(tried))
    return decision;
  tried = ranges.size();
  joining.guided_retry_at.reset();
  ++c.counters.range_alignment_attempts;
  thin_in_time(ranges, config.max_alignment_ranges);
  // Robots moving at one height leave the z offset unobservable: then it is taken from the
  // ground, as both robots' LiDARs saw it under their first clouds' keyframes, and loops or later
  // ranges refine it in the graph. Without the heights both starts are taken as level: right for
  // ground robots on flat ground, but drones may start metres apart in height (0.5 to 5.6 m
  // measured), and a drone aligned under that assumption fitted its ranges at a mirrored place.
  RangeAlignment a = align_from_ranges(ranges, config.range_alignment);
  std::string with_z;
  if (!a.accepted) {
    RangeAlignmentOptions planar = config.range_alignment;
    planar.known_z = start_height_offset(joining, posed.references, c.graph);
    with_z = "with z " + a.reason + "; z = " + std::to_string(*planar.known_z) + " ";
    a = align_from_ranges(ranges, planar);
  }
  std::string to;
  std::set<std::uint16_t> robots;
  for (const auto& [id, r] : posed.references) robots.insert(r->robot);
  for (const std::uint16_t r : robots) to += (to.empty() ? "" : ", ") + std::to_string(r);
  decision.summary = "robot " + std::to_string(joining.robot) + " to robots " + to + " from " +
                     std::to_string(a.ranges_used) + " ranges: " + with_z + (a.accepted ? "accepted" : a.reason) +
                     " (residual rms " + std::to_string(a.residual_rms_m) + " m, median " +
                     std::to_string(a.median_residual_sigmas) + " sigma, reduced chi2 " +
                     std::to_string(a.reduced_chi2) + ", cost gap " + std::to_string(a.cost_gap) + ")";
  decision.log.push_back("range alignment " + decision.summary);
  if (a.accepted) {
    decision.reason = AlignmentReason::accepted;
    decision.world_T_odom = a.world_T_odom;
    if (with_z.empty())  // the ranges conditioned the height too
      for (const auto& [id, r] : posed.references) decision.height_measured_against.push_back(id);
    return decision;
  }
  // Fitted but weak in some direction or ambiguous: its minima are seeds for loops verified where
  // they put the joining robot. (A start that did not converge is still in its minimum's valley,
  // which is the weak direction.)
  decision.reason = AlignmentReason::ranges_not_conclusive;
  if (!(a.median_residual_sigmas <= config.range_alignment.max_median_residual_sigmas) ||
      a.ranges_used < config.range_alignment.min_ranges)
    return decision;
  AlignmentDecision guided = align_by_guided_loops(joining, a, c);
  guided.log.insert(guided.log.begin(), decision.log.begin(), decision.log.end());
  guided.summary = decision.summary;
  return guided;
}

}  // namespace colrio::backend
