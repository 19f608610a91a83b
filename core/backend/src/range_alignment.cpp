#include "colrio/backend/range_alignment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "colrio/backend/chi_square.hpp"

namespace colrio::backend {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

double wrap_angle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

// One usable range, reduced to the two antenna positions it joins.
struct RangeTerm {
  Eigen::Vector3d reference_antenna;  // a_k, world frame
  Eigen::Vector3d peer_antenna;       // q_k, peer odometry frame
  double range;
  double inv_sigma;
};

// The robust least-squares problem over (x, y, z, yaw); with a known z, z is inactive: its row
// and column of the normal equations are zero and steps leave it alone.
class AlignmentProblem {
 public:
  AlignmentProblem(const std::vector<RangeTerm>& terms, const RangeAlignmentOptions& options)
      : terms_(terms), c2_(options.cauchy_scale * options.cauchy_scale), known_z_(options.known_z) {
    active_ = known_z_ ? std::vector<int>{0, 1, 3} : std::vector<int>{0, 1, 2, 3};
    mask_ = Eigen::Vector4d(1.0, 1.0, known_z_ ? 0.0 : 1.0, 1.0);
  }

  int dof() const { return static_cast<int>(active_.size()); }
  const std::vector<int>& active() const { return active_; }

  // Robust cost sum rho(e^2), rho(s) = c^2 log(1 + s / c^2); with H and g, the IRLS normal
  // equations (weights w = rho'(s), without the second-order term).
  double evaluate(const Eigen::Vector4d& p, Eigen::Matrix4d* H = nullptr, Eigen::Vector4d* g = nullptr,
                  double* sum_sq_m = nullptr) const {
    if (H) H->setZero();
    if (g) g->setZero();
    if (sum_sq_m) *sum_sq_m = 0.0;
    const Eigen::Matrix3d Rz = Eigen::AngleAxisd(p[3], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d t = p.head<3>();
    double cost = 0.0;
    for (const RangeTerm& term : terms_) {
      const Eigen::Vector3d rotated = Rz * term.peer_antenna;
      const Eigen::Vector3d d = rotated + t - term.reference_antenna;
      const double distance = d.norm();
      const double e_m = distance - term.range;
      const double e = e_m * term.inv_sigma;
      const double s = e * e;
      cost += c2_ * std::log1p(s / c2_);
      if (sum_sq_m) *sum_sq_m += e_m * e_m;
      if (!H && !g) continue;
      // d distance / d t = u; d distance / d yaw = u . (z x Rz q). Zero at coincident antennas.
      const Eigen::Vector3d u = distance > 1e-9 ? Eigen::Vector3d(d / distance) : Eigen::Vector3d::Zero();
      const Eigen::Vector4d J =
          Eigen::Vector4d(u.x(), u.y(), u.z(), u.y() * rotated.x() - u.x() * rotated.y()).cwiseProduct(mask_) *
          term.inv_sigma;
      const double w = 1.0 / (1.0 + s / c2_);
      if (H) H->noalias() += (w * J) * J.transpose();
      if (g) *g += (w * e) * J;
    }
    return cost;
  }

  // |residual| / sigma of each range at p.
  std::vector<double> normalised_residuals(const Eigen::Vector4d& p) const {
    const Eigen::Matrix3d Rz = Eigen::AngleAxisd(p[3], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    std::vector<double> out;
    for (const RangeTerm& term : terms_)
      out.push_back(std::abs((Rz * term.peer_antenna + p.head<3>() - term.reference_antenna).norm() - term.range) *
                    term.inv_sigma);
    return out;
  }

  Eigen::Vector4d apply_step(const Eigen::Vector4d& p, const Eigen::Vector4d& delta) const {
    Eigen::Vector4d out = p + delta.cwiseProduct(mask_);
    out[3] = wrap_angle(out[3]);
    return out;
  }

  // Difference of two parameter vectors over the active parameters, yaw wrapped.
  Eigen::VectorXd difference(const Eigen::Vector4d& a, const Eigen::Vector4d& b) const {
    Eigen::Vector4d d = a - b;
    d[3] = wrap_angle(d[3]);
    Eigen::VectorXd out(dof());
    for (int i = 0; i < dof(); ++i) out[i] = d[active_[i]];
    return out;
  }

  // The active block of a 4x4 matrix.
  Eigen::MatrixXd active_block(const Eigen::Matrix4d& M) const {
    Eigen::MatrixXd out(dof(), dof());
    for (int i = 0; i < dof(); ++i)
      for (int j = 0; j < dof(); ++j) out(i, j) = M(active_[i], active_[j]);
    return out;
  }

 private:
  const std::vector<RangeTerm>& terms_;
  double c2_;
  std::optional<double> known_z_;
  std::vector<int> active_;
  Eigen::Vector4d mask_;
};

struct Minimum {
  Eigen::Vector4d p;
  double cost;
  bool converged;  // stopped by a tolerance, not by the iteration limit or a failed solve
};

// Levenberg-Marquardt with multiplicative damping on the diagonal, from one start. Stops when a
// step changes the cost by less than 1e-9 of itself or moves by less than 1e-8 (m, rad): far
// below the 1e-3-level standard deviations of any accepted alignment.
Minimum solve_from(const AlignmentProblem& problem, Eigen::Vector4d p, int max_iterations) {
  Eigen::Matrix4d H;
  Eigen::Vector4d g;
  double cost = problem.evaluate(p, &H, &g);
  double lambda = 1e-3;
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::Matrix4d A = H;
    A.diagonal() += lambda * H.diagonal() + Eigen::Vector4d::Constant(lambda * 1e-9);
    for (int i = 0; i < 4; ++i)
      if (H(i, i) == 0.0) A(i, i) = 1.0;  // inactive (known z) or without information: no step
    const Eigen::Vector4d delta = A.ldlt().solve(-g);
    if (!delta.allFinite()) return {p, cost, false};
    const Eigen::Vector4d candidate = problem.apply_step(p, delta);
    const double candidate_cost = problem.evaluate(candidate);
    if (candidate_cost < cost) {
      const double decrease = cost - candidate_cost;
      p = candidate;
      cost = problem.evaluate(p, &H, &g);
      lambda = std::max(lambda / 3.0, 1e-12);
      if (delta.norm() < 1e-8 || decrease < 1e-9 * cost) return {p, cost, true};
    } else {
      // No decrease although the step is tiny or the cost is flat to rounding: converged.
      if (delta.norm() < 1e-8 || candidate_cost - cost < 1e-9 * cost) return {p, cost, true};
      lambda *= 4.0;
      if (lambda > 1e12) return {p, cost, true};  // no descent direction left
    }
  }
  return {p, cost, false};
}

}  // namespace

void check_trajectory(const StampedTrajectory& trajectory, const std::string& what) {
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    const StampedPose& p = trajectory[i];
    if (!std::isfinite(p.time) || !p.pose.matrix().allFinite())
      throw std::invalid_argument(what + ": pose " + std::to_string(i) + " has a non-finite time or pose");
    if (i > 0 && p.time < trajectory[i - 1].time)
      throw std::invalid_argument(what + ": pose " + std::to_string(i) + " is earlier than the pose before it");
  }
}

std::optional<Eigen::Isometry3d> interpolate_pose(const StampedTrajectory& trajectory, double time) {
  if (trajectory.empty() || !(time >= trajectory.front().time) || !(time <= trajectory.back().time))
    return std::nullopt;
  const auto after = std::upper_bound(trajectory.begin(), trajectory.end(), time,
                                      [](double t, const StampedPose& p) { return t < p.time; });
  if (after == trajectory.end()) return trajectory.back().pose;  // time == back().time
  const StampedPose& b = *after;
  const StampedPose& a = *(after - 1);
  const double span = b.time - a.time;  // > 0: a.time <= time < b.time
  const double s = (time - a.time) / span;
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const Eigen::Quaterniond qa(a.pose.linear()), qb(b.pose.linear());
  out.linear() = qa.slerp(s, qb).toRotationMatrix();
  out.translation() = (1.0 - s) * a.pose.translation() + s * b.pose.translation();
  return out;
}

std::optional<std::size_t> nearest_pose(const StampedTrajectory& trajectory, double time) {
  if (trajectory.empty() || !(time >= trajectory.front().time) || !(time <= trajectory.back().time))
    return std::nullopt;
  const auto it = std::lower_bound(trajectory.begin(), trajectory.end(), time,
                                   [](const StampedPose& p, double t) { return p.time < t; });
  std::size_t i = static_cast<std::size_t>(it - trajectory.begin());
  if (i > 0 && (i == trajectory.size() || time - trajectory[i - 1].time <= trajectory[i].time - time)) {
    // The earlier one on a tie, and the first of poses sharing its time.
    const double t = trajectory[i - 1].time;
    i = i - 1;
    while (i > 0 && trajectory[i - 1].time == t) --i;
  }
  return i;
}

Eigen::Isometry3d planar_yaw_transform(const Eigen::Vector4d& xyz_yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(xyz_yaw[3], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = xyz_yaw.head<3>();
  return T;
}

RangeAlignment align_from_ranges(const StampedTrajectory& reference_world, const StampedTrajectory& peer_odom,
                                 const std::vector<UwbRange>& ranges, const RangeAlignmentOptions& options,
                                 const std::optional<Eigen::Vector4d>& previous) {
  check_trajectory(reference_world, "align_from_ranges: reference trajectory");
  check_trajectory(peer_odom, "align_from_ranges: peer trajectory");
  std::vector<PosedRange> posed;
  std::size_t outside_time = 0;
  for (const UwbRange& r : ranges) {
    const auto reference = std::isfinite(r.time) ? interpolate_pose(reference_world, r.time) : std::nullopt;
    const auto peer = std::isfinite(r.time) ? interpolate_pose(peer_odom, r.time) : std::nullopt;
    if (std::isfinite(r.time) && (!reference || !peer)) {
      ++outside_time;
      continue;
    }
    posed.push_back({r, reference.value_or(Eigen::Isometry3d::Identity()), peer.value_or(Eigen::Isometry3d::Identity())});
  }
  RangeAlignment result = align_from_ranges(posed, options, previous);
  result.skipped_outside_time = outside_time;
  return result;
}

RangeAlignment align_from_ranges(const std::vector<PosedRange>& ranges, const RangeAlignmentOptions& options,
                                 const std::optional<Eigen::Vector4d>& previous) {
  if (options.yaw_starts < 1 || options.translation_starts < 1 || options.max_iterations < 1 ||
      options.refined_starts < 1)
    throw std::invalid_argument(
        "align_from_ranges: yaw_starts, translation_starts, max_iterations and refined_starts must be >= 1");
  if (options.coarse_ranges < 10) throw std::invalid_argument("align_from_ranges: coarse_ranges must be >= 10");
  if (!(options.cauchy_scale > 0.0) || !(options.distinct_probability > 0.0 && options.distinct_probability < 1.0) ||
      !(options.min_information_eigenvalue >= 0.0) || !(options.min_cost_gap >= 0.0) ||
      !(options.max_median_residual_sigmas > 0.0))
    throw std::invalid_argument(
        "align_from_ranges: cauchy_scale and max_median_residual_sigmas must be > 0, distinct_probability in "
        "(0, 1), the other thresholds >= 0");
  if (options.known_z && !std::isfinite(*options.known_z))
    throw std::invalid_argument("align_from_ranges: known_z is not finite");
  if (previous && !previous->allFinite()) throw std::invalid_argument("align_from_ranges: previous is not finite");

  RangeAlignment result;
  std::vector<RangeTerm> terms;
  std::vector<double> times;
  for (const PosedRange& p : ranges) {
    const UwbRange& r = p.range;
    if (!std::isfinite(r.time) || !std::isfinite(r.range) || !std::isfinite(r.variance) || r.range < 0.0 ||
        r.variance <= 0.0 || !finite(r.arm_reference) || !finite(r.arm_peer) ||
        !p.reference_world.matrix().allFinite() || !p.peer_odom.matrix().allFinite()) {
      ++result.skipped_invalid;
      continue;
    }
    terms.push_back({p.reference_world * r.arm_reference, p.peer_odom * r.arm_peer, r.range, 1.0 / std::sqrt(r.variance)});
    times.push_back(r.time);
  }
  result.ranges_used = terms.size();

  const AlignmentProblem problem(terms, options);
  const int dof = problem.dof();
  if (terms.size() <= static_cast<std::size_t>(dof)) {
    result.reason = "too few usable ranges: " + std::to_string(terms.size()) + " (need " +
                    std::to_string(options.min_ranges) + ")";
    return result;
  }

  // Starts. The seed range is the one nearest the middle of the usable time span.
  std::vector<Eigen::Vector4d> starts;
  if (previous) {
    Eigen::Vector4d p = *previous;
    if (options.known_z) p[2] = *options.known_z;
    starts.push_back(p);
  }
  std::size_t seed = 0;
  const double middle = 0.5 * (*std::min_element(times.begin(), times.end()) + *std::max_element(times.begin(), times.end()));
  for (std::size_t k = 1; k < times.size(); ++k)
    if (std::abs(times[k] - middle) < std::abs(times[seed] - middle)) seed = k;
  const RangeTerm& s = terms[seed];
  // Without a known z, directions also above and below the horizon, so that both minima of a
  // vertically mirrored problem are reached.
  const std::vector<double> elevations = options.known_z ? std::vector<double>{0.0}
                                                         : std::vector<double>{-kPi / 5.0, 0.0, kPi / 5.0};
  for (int i = 0; i < options.yaw_starts; ++i) {
    const double yaw = wrap_angle(2.0 * kPi * i / options.yaw_starts);
    const Eigen::Vector3d rotated =
        Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * s.peer_antenna;
    for (int j = 0; j < options.translation_starts; ++j) {
      const double azimuth = 2.0 * kPi * j / options.translation_starts;
      for (const double elevation : elevations) {
        const Eigen::Vector3d direction(std::cos(elevation) * std::cos(azimuth),
                                        std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
        Eigen::Vector4d p;
        p.head<3>() = s.reference_antenna + s.range * direction - rotated;
        p[3] = yaw;
        if (options.known_z) p[2] = *options.known_z;
        starts.push_back(p);
      }
    }
  }
  result.starts = static_cast<int>(starts.size());

  // Coarse to fine: every start on at most coarse_ranges ranges evenly over the set, then the
  // refined_starts cheapest different coarse end points refined on all of them.
  std::vector<Minimum> minima;
  minima.reserve(starts.size());
  if (terms.size() > options.coarse_ranges) {
    std::vector<RangeTerm> subset;
    for (std::size_t i = 0; i < options.coarse_ranges; ++i) subset.push_back(terms[i * terms.size() / options.coarse_ranges]);
    const AlignmentProblem coarse(subset, options);
    std::vector<Minimum> rough;
    for (const Eigen::Vector4d& p : starts) rough.push_back(solve_from(coarse, p, options.max_iterations));
    std::sort(rough.begin(), rough.end(), [](const Minimum& a, const Minimum& b) { return a.cost < b.cost; });
    std::vector<Eigen::Vector4d> ends;
    for (const Minimum& m : rough) {
      if (ends.size() == options.refined_starts) break;
      const bool seen = std::any_of(ends.begin(), ends.end(), [&](const Eigen::Vector4d& e) {
        return (m.p.head<3>() - e.head<3>()).norm() < 1e-2 && std::abs(wrap_angle(m.p[3] - e[3])) < 1e-3;
      });
      if (!seen) ends.push_back(m.p);
    }
    for (const Eigen::Vector4d& p : ends) minima.push_back(solve_from(problem, p, options.max_iterations));
  } else {
    for (const Eigen::Vector4d& p : starts) minima.push_back(solve_from(problem, p, options.max_iterations));
  }
  std::sort(minima.begin(), minima.end(), [](const Minimum& a, const Minimum& b) { return a.cost < b.cost; });
  const Minimum& best = minima.front();

  // Covariance of the best, scaled up by the reduced chi2 when the residuals exceed their
  // stated variances (odometry drift and range bias show up there).
  Eigen::Matrix4d H;
  double sum_sq_m = 0.0;
  result.cost = problem.evaluate(best.p, &H, nullptr, &sum_sq_m);
  result.reduced_chi2 = result.cost / static_cast<double>(terms.size() - static_cast<std::size_t>(dof));
  const double scale = std::max(1.0, result.reduced_chi2);
  const Eigen::MatrixXd information = problem.active_block(H) / scale;
  result.xyz_yaw = best.p;
  result.world_T_odom = planar_yaw_transform(best.p);
  result.residual_rms_m = std::sqrt(sum_sq_m / static_cast<double>(terms.size()));
  {
    std::vector<double> normalised = problem.normalised_residuals(best.p);
    std::nth_element(normalised.begin(), normalised.begin() + normalised.size() / 2, normalised.end());
    result.median_residual_sigmas = normalised[normalised.size() / 2];
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(information);
  result.min_information_eigenvalue = eigen.eigenvalues()[0];
  if (result.min_information_eigenvalue > 0.0) {
    const Eigen::MatrixXd covariance = information.inverse();
    const auto& active = problem.active();
    for (int i = 0; i < dof; ++i)
      for (int j = 0; j < dof; ++j) result.covariance(active[i], active[j]) = covariance(i, j);
  } else {
    for (const int i : problem.active()) result.covariance(i, i) = kInf;
  }

  // Distinct minima: far from the best under its information. The cheapest of them decides.
  // Starts that did not converge are not minima and are left out. Within one quadratic basin
  // the scaled cost rises by about the squared Mahalanobis distance, so a point counted as
  // distinct there would already be about 18.5 worse: only a second basin can fail the test.
  const double distinct = chi_square_quantile(options.distinct_probability, dof);
  result.distinct_minima = 1;
  result.cost_gap = kInf;
  std::vector<Eigen::Vector4d> found;
  for (std::size_t i = 1; i < minima.size(); ++i) {
    if (!minima[i].converged) {
      ++result.unconverged_starts;
      continue;
    }
    const Eigen::VectorXd d = problem.difference(minima[i].p, best.p);
    if (d.dot(information * d) <= distinct) continue;
    bool seen = false;
    for (const Eigen::Vector4d& f : found) {
      const Eigen::VectorXd e = problem.difference(minima[i].p, f);
      seen = seen || e.dot(information * e) <= distinct;
    }
    if (!seen) {
      found.push_back(minima[i].p);
      ++result.distinct_minima;
      result.rivals.push_back({minima[i].p, (minima[i].cost - best.cost) / scale});
    }
    result.cost_gap = std::min(result.cost_gap, (minima[i].cost - best.cost) / scale);
  }

  if (terms.size() < options.min_ranges) {
    result.reason = "too few usable ranges: " + std::to_string(terms.size()) + " (need " +
                    std::to_string(options.min_ranges) + ")";
  } else if (!best.converged) {
    result.reason = "the best start did not converge in " + std::to_string(options.max_iterations) + " iterations";
  } else if (!(result.median_residual_sigmas <= options.max_median_residual_sigmas)) {
    result.reason = "poor fit: median |residual| " + std::to_string(result.median_residual_sigmas) +
                    " sigma above " + std::to_string(options.max_median_residual_sigmas);
  } else if (!(result.min_information_eigenvalue >= options.min_information_eigenvalue)) {
    result.reason = "ill-conditioned: smallest information eigenvalue " +
                    std::to_string(result.min_information_eigenvalue) + " below " +
                    std::to_string(options.min_information_eigenvalue);
  } else if (!(result.cost_gap >= options.min_cost_gap)) {
    result.reason = "ambiguous: a distinct minimum is only " + std::to_string(result.cost_gap) +
                    " worse in cost (need " + std::to_string(options.min_cost_gap) + ")";
  } else {
    result.accepted = true;
  }
  return result;
}

}  // namespace colrio::backend
