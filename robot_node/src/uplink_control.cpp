#include "uplink_control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace colrio::robot {

namespace {
constexpr std::size_t kMaxPosesInFlight = 4096;  // an hour of keyframes at 1.3 per second
constexpr double kUnlimited = std::numeric_limits<double>::infinity();
bool finite_positive(double v) { return std::isfinite(v) && v > 0.0; }

template <class Deque>
void forget_before(Deque& samples, double since) {
  while (!samples.empty() && samples.front().t <= since) samples.pop_front();
}

}  // namespace

UplinkControl::UplinkControl(UplinkOptions options)
    : options_(options), budget_(kUnlimited), window_(options.initial_window_bytes) {
  const UplinkOptions& o = options_;
  if (!finite_positive(o.queue_target_s) || !finite_positive(o.gain) || !finite_positive(o.rate_window_s) ||
      !finite_positive(o.pipe_window_s) || !finite_positive(o.window_s) || !finite_positive(o.min_window_bytes) ||
      !(std::isfinite(o.initial_window_bytes) && o.initial_window_bytes >= o.min_window_bytes) ||
      !finite_positive(o.window_growth_bytes_per_s) || !(finite_positive(o.window_cut) && o.window_cut < 1.0) ||
      !(finite_positive(o.headroom) && o.headroom < 1.0) || !finite_positive(o.min_budget_bytes_per_s) ||
      !finite_positive(o.wait_target_s) ||
      !(std::isfinite(o.unlimited_above) && o.unlimited_above > 1.0) || !(o.max_wait_s > 0.0))
    throw std::invalid_argument(
        "uplink control: queue_target_s, gain, rate_window_s, pipe_window_s, window_s, min_window_bytes, "
        "window_growth_bytes_per_s, min_budget_bytes_per_s and wait_target_s finite and > 0, window_cut in (0, 1), "
        "initial_window_bytes >= min_window_bytes, headroom in (0, 1), unlimited_above finite and > 1, max_wait_s > 0");
}

bool UplinkControl::accept(double& t) {
  if (!std::isfinite(t)) return false;
  t = std::max(t, now_);
  now_ = t;
  forget_before(acks_, t - options_.rate_window_s);
  forget_before(rates_, t - options_.pipe_window_s);
  forget_before(usage_, t - options_.rate_window_s);
  forget_before(pose_times_, t - options_.pipe_window_s);
  return true;
}

void UplinkControl::drop_stale(double t) {
  while (!queue_.empty() && t - queue_.front().t > options_.max_wait_s) {
    dropped_.push_back(queue_.front().index);
    queued_bytes_ -= queue_.front().bytes;
    ++counts_.dropped;
    queue_.pop_front();
  }
}

void UplinkControl::pose_written(double t, std::uint32_t index) {
  if (!accept(t) || (newest_pose_ && index <= *newest_pose_)) return;
  poses_.push_back({t, static_cast<double>(index)});
  // Without receipts (no server yet) the oldest are forgotten: a bound on memory, not on the link.
  if (poses_.size() > kMaxPosesInFlight) poses_.pop_front();
  newest_pose_ = index;
}

bool UplinkControl::enqueue(double t, std::uint32_t index, std::size_t bytes) {
  if (!accept(t)) return false;
  if (newest_enqueued_ && index <= *newest_enqueued_) return false;
  drop_stale(t);
  if (last_enqueue_t_ && budget_ != kUnlimited)
    usage_.push_back({t, static_cast<double>(bytes), budget_ * (t - *last_enqueue_t_)});
  queue_.push_back({index, bytes, t});
  queued_bytes_ += bytes;
  last_enqueue_t_ = t;
  newest_enqueued_ = index;
  ++counts_.enqueued;
  return true;
}

std::optional<std::uint32_t> UplinkControl::next(double t) {
  if (!accept(t)) return std::nullopt;
  drop_stale(t);
  if (queue_.empty() || blocked()) return std::nullopt;
  return queue_.front().index;
}

bool UplinkControl::written(double t, std::uint32_t index) {
  if (!accept(t)) return false;
  if (queue_.empty() || queue_.front().index != index) return false;
  const Cloud c = queue_.front();
  queue_.pop_front();
  queued_bytes_ -= c.bytes;
  backlog_.push_back({c.index, c.bytes, t});
  backlog_bytes_ += c.bytes;
  ++counts_.written;
  counts_.last_wait_s = t - c.t;
  counts_.longest_wait_s = std::max(counts_.longest_wait_s, counts_.last_wait_s);
  return true;
}

bool UplinkControl::acknowledged(double t, std::optional<std::uint32_t> last_cloud,
                                 std::optional<std::uint32_t> last_pose) {
  if (!accept(t)) return false;
  bool advanced = false;
  // The backlog's indices increase (written in queue order), so a cumulative receipt takes a prefix.
  while (last_cloud && !backlog_.empty() && backlog_.front().index <= *last_cloud) {
    acks_.push_back({t, static_cast<double>(backlog_.front().bytes)});
    backlog_bytes_ -= backlog_.front().bytes;
    ++counts_.acknowledged;
    backlog_.pop_front();
    advanced = true;
  }
  while (last_pose && !poses_.empty() && poses_.front().value <= *last_pose) {
    pose_times_.push_back({t, t - poses_.front().t});
    poses_.pop_front();
    advanced = true;
  }
  if (advanced) {
    rates_.push_back({t, delivered_rate(t)});
    steer(t);
  }
  return advanced;
}

std::vector<std::uint32_t> UplinkControl::take_dropped() {
  std::vector<std::uint32_t> out;
  out.swap(dropped_);
  return out;
}

double UplinkControl::delivered_rate(double t) const {
  t = std::isfinite(t) ? std::max(t, now_) : now_;
  double bytes = 0.0;
  for (auto it = acks_.rbegin(); it != acks_.rend() && it->t > t - options_.rate_window_s; ++it) bytes += it->value;
  return bytes / options_.rate_window_s;
}

double UplinkControl::queue_s() const {
  if (pose_times_.empty()) return 0.0;
  double pipe = kUnlimited;
  std::vector<double> recent;
  for (const Sample& s : pose_times_) {
    pipe = std::min(pipe, s.value);
    if (s.t > now_ - options_.rate_window_s) recent.push_back(s.value);
  }
  if (recent.empty()) return 0.0;
  // The lower quartile: the parts no repair held back (80 % of one-frame parts at 20 % frame loss;
  // a repaired part waits a round more whatever the queue, and holds the ones after it back).
  const auto quartile = recent.begin() + static_cast<std::ptrdiff_t>(recent.size() / 4);
  std::nth_element(recent.begin(), quartile, recent.end());
  return *quartile - pipe;
}

void UplinkControl::steer(double t) {
  const double dt = steered_t_ ? t - *steered_t_ : 0.0;
  steered_t_ = t;
  const double delivered = delivered_rate(t);
  if (delivered <= 0.0) return;  // nothing measured yet: the budget stays as it is
  const double error = (options_.queue_target_s - queue_s()) / options_.queue_target_s;
  // The window follows the queue too: when the clouds cannot get smaller (at their coarsest, or
  // a stream of fixed size) it is what keeps the radio's queue near its target. Additive increase
  // while the queue is below the target, a multiplicative cut at most once a second while it is
  // above twice the target (the queue answers a cut within a round trip and a receipt): the
  // classic stable law (a multiplicative growth, tried first, swung from the least window to the
  // most in ten seconds). It never grows past window_s of the best rate lately, so an idle link
  // does not leave it open for a burst.
  double best = 0.0;
  for (const Sample& r : rates_) best = std::max(best, r.value);
  if (error < -1.0) {
    if (!cut_t_ || t - *cut_t_ >= 1.0) {
      window_ *= options_.window_cut;
      cut_t_ = t;
    }
  } else if (error > 0.0) {
    window_ += options_.window_growth_bytes_per_s * dt;
  }
  window_ = std::clamp(window_, options_.min_window_bytes, std::max(options_.min_window_bytes, options_.window_s * best));
  const bool waiting = !queue_.empty() && t - queue_.front().t > options_.wait_target_s;
  if (budget_ == kUnlimited && error >= 0.0 && !waiting) return;  // full clouds fit, and the radio is not full
  // Proportional to what the link delivers: while the radio holds no queue the delivered rate is
  // the stream's, and the budget leads it up; once the radio is full it is the link's, and the
  // budget settles where the queue is at its target. No integration, so no wind-up to overshoot.
  double factor = std::clamp(1.0 + options_.gain * error, 1.0 - options_.headroom, 1.0 + options_.headroom);
  // Clouds waiting here longer than wait_target_s: the window, not the budget, holds them back, so
  // the next ones must be smaller still, or they wait until they are dropped.
  const double wait = queue_.empty() ? 0.0 : t - queue_.front().t;
  if (wait > options_.wait_target_s)
    factor = std::min(factor, std::max(1.0 - options_.headroom, 1.0 - (wait - options_.wait_target_s) / options_.max_wait_s));
  budget_ = std::max(options_.min_budget_bytes_per_s, factor * delivered);
  if (error > 0.0 && !waiting && !binding()) budget_ = kUnlimited;
}

bool UplinkControl::blocked() const {
  return !queue_.empty() && !backlog_.empty() && static_cast<double>(backlog_bytes_) >= window_;
}

bool UplinkControl::binding() const {
  double used = 0.0, allowed = 0.0;
  for (const Usage& u : usage_) used += u.bytes, allowed += u.allowed;
  return used * options_.unlimited_above >= allowed;
}

double UplinkControl::cloud_budget(double) const { return budget_; }

}  // namespace colrio::robot
