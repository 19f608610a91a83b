#pragma once
// Keeps keyframes in time on an impaired uplink by fitting the clouds to what it delivers.
//
// A keyframe goes in two parts: its pose part at once, on a writer of its own, and its cloud,
// which waits here and is handed to the DDS cloud writer as the link has room. What matters is
// that pose parts do not wait on the radio behind clouds. So the controller watches the pose
// parts' own time from write to the server's receipt: its least value over a while is the link's
// pipe (one way, the receipt's way back), and its lower quartile above that is the queue the radio
// holds (the quartile, since on a lossy link a fifth of the one-frame parts wait a repair round
// more).
// The budget for the next clouds (the robot coarsens them to it: CloudRateControl) is what the
// link delivered (acknowledged cloud bytes per second, repairs included: no assumed overhead),
// less while that queue is above queue_target_s and more while it is below; once the stream no
// longer needs all of it (full clouds fit) it is unlimited. The window on the cloud bytes written
// and not yet acknowledged follows the same queue (additive increase while it is below its
// target, multiplicative decrease while it is above twice it), up to a few seconds of the rate,
// so the radio's queue stays bounded even when the clouds cannot get smaller (their coarsest, or
// a stream of fixed size); they then wait here, and the oldest are dropped.
//
// No DDS, no threads, no clock: every call takes the time t, seconds of a steady clock. A call with
// a non-finite t is ignored; a t earlier than one seen before counts as that latest time. Receipts
// of another session are the caller's to filter out: this class knows only indices.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

namespace colrio::robot {

struct UplinkOptions {
  /// Seconds a pose part may wait on the radio behind clouds, as the lower quartile of the last
  /// rate_window_s (0.2): a repaired part waits it again for each round of its repair (a round
  /// is about 0.7 s at 200 ms a way), so two rounds stay within 2 s; some queue keeps the link
  /// busy between clouds. On the worst link of docs/QOS.md 0.3 s gave a pose transit p95 of 2.1 s.
  double queue_target_s = 0.2;
  /// The budget is the delivered rate times 1 + gain x (target - queue) / target (0.25), within
  /// 1 -+ headroom: an empty radio queue lets it lead the delivered rate up by a quarter, one at
  /// twice the target holds it a quarter below.
  double gain = 0.25;
  /// Seconds over which the delivered rate, the queue's quartile and the share of the budget the
  /// clouds used are measured (10): 13 keyframes at 1.3 per second, so a run of repaired pose parts
  /// or a burst of receipts moves them little; short enough to follow a link within 20 s.
  double rate_window_s = 10.0;
  /// Seconds over which the least pose time (the pipe) and the best delivered rate are kept (600):
  /// long enough to include a moment the radio's queue was empty (a queue that stands for the
  /// whole window would pass for the pipe); a radio path that gets longer within it shows as queue,
  /// which the controller answers by sending less: the safe side.
  double pipe_window_s = 600.0;
  /// Seconds of the best delivered rate lately the window never exceeds (3): above the time a cloud
  /// takes to its receipt on a lossy link (its transmission, a repair round or two, the receipt),
  /// so that the window can keep such a link full.
  double window_s = 3.0;
  /// Bytes the window never goes below (4000): a pose part's worth; one cloud always goes into an
  /// empty backlog however small the window.
  double min_window_bytes = 4000.0;
  /// Bytes of the window before any receipt (32000): two full-resolution clouds.
  double initial_window_bytes = 32000.0;
  /// Bytes the window grows per second while the queue is below its target (2000): a
  /// full-resolution cloud in about 8 s, slow enough that the queue shows an overshoot first.
  double window_growth_bytes_per_s = 2000.0;
  /// Factor of a cut of the window, at most once a second while the queue is above twice its
  /// target (0.7). Between the target and twice it the window holds and the budget works.
  double window_cut = 0.7;
  /// Seconds a cloud may wait here before the budget takes the wait as a sign that the clouds are
  /// too large for the window (1): beyond it the budget falls by the excess over max_wait_s (a
  /// tenth per second, at most headroom), so the queue drains before clouds age out.
  double wait_target_s = 1.0;
  /// How far the budget may go above or below the rate the link delivers (0.25).
  double headroom = 0.25;
  /// The budget no longer binds, and is unlimited, once the clouds of the last rate_window_s used
  /// less than 1 / unlimited_above of what it allowed them (1.1): clouds sized to the budget use
  /// all of it up to the rounding of the voxel edge (a few %).
  double unlimited_above = 1.1;
  /// Bytes per second the budget never goes below (1000): a 2 m voxel cloud (about 2 kB) every 2 s,
  /// coarser than the robot can make.
  double min_budget_bytes_per_s = 1000.0;
  /// Seconds a cloud may wait in the queue (10; may be infinite: never drop): older ones are
  /// dropped; by then the robot has moved on and newer keyframes cover the place, so loop
  /// verification no longer pays for the link time.
  double max_wait_s = 10.0;
};

/// Counts since construction, for the robot's status and report.
struct UplinkCounts {
  std::uint64_t enqueued = 0;
  std::uint64_t written = 0;
  std::uint64_t acknowledged = 0;
  std::uint64_t dropped = 0;
  double last_wait_s = 0.0;     ///< queue time of the newest written cloud
  double longest_wait_s = 0.0;  ///< longest queue time of a written cloud
};

class UplinkControl {
 public:
  /// Throws std::invalid_argument unless every option is finite and positive, headroom < 1,
  /// unlimited_above > 1 and max_wait_s > 0 (it may be infinite).
  explicit UplinkControl(UplinkOptions options = {});

  /// A keyframe's pose part was written (indices increase; others are ignored).
  void pose_written(double t, std::uint32_t index);
  /// A keyframe's cloud of `bytes` waits to be written. Indices must increase: false (ignored)
  /// otherwise. A zero-byte cloud is queued like any other and always fits the window.
  bool enqueue(double t, std::uint32_t index, std::size_t bytes);
  /// The next queued cloud to hand to DDS now, or nullopt: none waits, or the window is full.
  /// Clouds that waited longer than max_wait_s are dropped first (see take_dropped()). One cloud
  /// always fits an empty backlog, so a cloud larger than the window cannot stall the queue.
  std::optional<std::uint32_t> next(double t);
  /// The caller wrote the cloud next() gave: it leaves the queue for the backlog. False (ignored)
  /// for any other index.
  bool written(double t, std::uint32_t index);
  /// Receipt: every cloud up to last_cloud and every pose part up to last_pose arrived (nullopt:
  /// none yet). Indices beyond the newest written count as that one; stale ones change nothing.
  /// True when it acknowledged something new.
  bool acknowledged(double t, std::optional<std::uint32_t> last_cloud, std::optional<std::uint32_t> last_pose);
  /// Indices dropped since the last call, each reported once, oldest first.
  std::vector<std::uint32_t> take_dropped();

  /// Bytes per second the next keyframes' clouds may use; +infinity while the link keeps up. The
  /// robot sizes its clouds to use all of it (no fill factor of its own: see unlimited_above).
  double cloud_budget(double t) const;
  /// Acknowledged cloud bytes per second over the last rate_window_s.
  double delivered_rate(double t) const;
  /// Seconds the pose parts wait on the radio: the lower quartile of the last rate_window_s above
  /// the least over pipe_window_s (0 before any).
  double queue_s() const;
  /// Bytes of backlog below which the next cloud is written (initial_window_bytes before any receipt).
  double window_bytes() const { return window_; }
  std::size_t backlog_bytes() const { return backlog_bytes_; }  ///< written, not acknowledged
  std::size_t queued_bytes() const { return queued_bytes_; }    ///< waiting in the queue
  const UplinkCounts& counts() const { return counts_; }

 private:
  struct Cloud {
    std::uint32_t index;
    std::size_t bytes;
    double t;  // enqueued (in the queue) or written (in the backlog)
  };
  struct Sample {  // at time t: acknowledged bytes, a delivered rate, or a pose part's time to its receipt
    double t, value;
  };
  struct Usage {  // an enqueued cloud's bytes and what the budget allowed it
    double t, bytes, allowed;
  };

  bool accept(double& t);  // false for a non-finite t; otherwise advances the time and forgets old samples
  void drop_stale(double t);
  void steer(double t);    // the budget, after a receipt
  bool blocked() const;  // the backlog fills the window
  bool binding() const;          // the recent clouds used (nearly) all the budget allowed them

  UplinkOptions options_;
  std::deque<Cloud> queue_;
  std::deque<Cloud> backlog_;
  std::deque<Sample> poses_;     // written, not acknowledged: (write time, index)
  std::deque<Sample> acks_;      // acknowledged cloud bytes (rate_window_s)
  std::deque<Sample> rates_;     // the delivered rate at each receipt (pipe_window_s)
  std::deque<Sample> pose_times_;  // each pose part's write-to-receipt time (pipe_window_s)
  std::deque<Usage> usage_;        // rate_window_s, while the budget is finite
  std::optional<double> last_enqueue_t_, steered_t_, cut_t_;
  std::size_t queued_bytes_ = 0;
  std::size_t backlog_bytes_ = 0;
  std::optional<std::uint32_t> newest_enqueued_, newest_pose_;
  std::vector<std::uint32_t> dropped_;
  UplinkCounts counts_;
  double budget_;     // +infinity: unlimited
  double window_;     // bytes
  double now_ = 0.0;  // latest time seen
};

}  // namespace colrio::robot
