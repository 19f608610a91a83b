#pragma once
// Which estimated pose is compared with which ground-truth pose.
#include <cstddef>
#include <string>
#include <vector>

namespace colrio::eval {

/// Corresponding indices: pose est[k] is compared with gt[k]; both increase with k.
struct Association {
  std::vector<std::size_t> gt;
  std::vector<std::size_t> est;

  std::size_t size() const { return gt.size(); }
  bool empty() const { return gt.empty(); }
};

enum class Matching { time, index };

/// "time", "index"; parse throws std::invalid_argument naming the bad value.
std::string to_string(Matching matching);
Matching parse_matching(const std::string& text);

/// Pose i with pose i. Throws std::invalid_argument when the lengths differ (as evo does): cutting
/// the longer one silently would hide a run that stopped early.
Association associate_by_index(std::size_t gt_size, std::size_t est_size);

/// Each estimate is paired with the ground-truth pose nearest in time if that is at most
/// `max_difference` seconds away; estimates in a gap of the ground truth stay unpaired. A
/// ground-truth pose is used at most once: when two estimates pick the same one, the closer wins.
/// Both stamp lists must be increasing (io::read_tum guarantees it).
Association associate_by_time(const std::vector<double>& gt_stamps, const std::vector<double>& est_stamps,
                              double max_difference);

}  // namespace colrio::eval
