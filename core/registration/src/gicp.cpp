#include "colrio/registration/gicp.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>

#include "colrio/lidar/range_filter.hpp"
#include "colrio/registration/covariance.hpp"

namespace colrio::registration {
namespace {

void check_settings(const GicpSettings& s) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("GicpSettings: " + what);
  };
  if (!std::isfinite(s.voxel_size)) bad("voxel_size must be finite");
  if (!(s.min_range >= 0.0) || !(s.max_range >= s.min_range)) bad("need 0 <= min_range <= max_range");
  if (s.covariance_neighbours < 5 || s.covariance_neighbours > KdTree::kMaxK)
    bad("covariance_neighbours must be in 5.." + std::to_string(KdTree::kMaxK));
  if (!(s.max_correspondence_distance > 0.0)) bad("max_correspondence_distance must be positive");
  if (s.intensity_candidates < 1 || s.intensity_candidates > KdTree::kMaxK)
    bad("intensity_candidates must be in 1.." + std::to_string(KdTree::kMaxK));
  if (!(s.intensity_weight >= 0.0)) bad("intensity_weight must be >= 0");
  if (s.max_iterations < 1) bad("max_iterations must be >= 1");
  if (!(s.rotation_epsilon > 0.0) || !(s.translation_epsilon > 0.0)) bad("epsilons must be positive");
  if (!(s.initial_lambda >= 0.0) || s.max_lambda_trials < 1) bad("bad Levenberg-Marquardt settings");
  if (s.num_threads < 1) bad("num_threads must be >= 1");
}

}  // namespace

Gicp::Gicp(const GicpSettings& settings)
    : settings_((check_settings(settings), settings)),
      pool_(settings.num_threads),
      voxel_grid_(settings.voxel_size > 0.0 ? settings.voxel_size : 1.0) {}

void Gicp::compute_covariances(GicpCloud& cloud) {
  source_tree_.build(cloud.points, pool_);
  estimate_covariances(cloud.points, source_tree_, settings_.covariance_neighbours, pool_,
                       cloud.covariances);
}

void Gicp::preprocess(const geometry::PointCloud& raw, GicpCloud& out) {
  if (!raw.consistent()) throw std::invalid_argument("Gicp::preprocess: channels have different lengths");
  const bool crop = settings_.min_range > 0.0 || std::isfinite(settings_.max_range);
  const geometry::PointCloud* in = &raw;
  if (crop) {
    cropped_ = lidar::crop_range(raw, settings_.min_range, settings_.max_range);
    in = &cropped_;
  }
  if (settings_.voxel_size > 0.0) {
    voxel_grid_.filter(*in, downsampled_);
    out.points.swap(downsampled_.xyz);
    if (in->has_intensity()) normalise_intensity(downsampled_.intensity, out.intensity, intensity_scratch_);
  } else {
    out.points.clear();
    std::vector<float> intensity;
    for (std::size_t i = 0; i < in->size(); ++i) {
      if (!in->xyz[i].allFinite()) continue;
      out.points.push_back(in->xyz[i]);
      if (in->has_intensity()) intensity.push_back(in->intensity[i]);
    }
    if (in->has_intensity()) normalise_intensity(intensity, out.intensity, intensity_scratch_);
  }
  if (!in->has_intensity()) out.intensity.clear();
  compute_covariances(out);
}

void Gicp::build_target(const geometry::PointCloud& raw, KdTreeTarget& target) {
  preprocess(raw, target.mutable_cloud());
  target.rebuild_tree();
}

Gicp::Pass Gicp::pass(const RegistrationTarget& target, const GicpCloud& source,
                       const Eigen::Isometry3d& pose, bool with_intensity, bool have_current) {
  const GicpCloud& tgt = target.cloud();
  const float max_sq = static_cast<float>(settings_.max_correspondence_distance *
                                          settings_.max_correspondence_distance);
  const int k = with_intensity ? settings_.intensity_candidates : 1;
  const auto ku = static_cast<std::size_t>(k);
  const float weight_sq = static_cast<float>(settings_.intensity_weight * settings_.intensity_weight);
  next_.target.resize(source.size());
  next_.candidates.resize(source.size() * ku);
  next_.counts.resize(source.size());
  return parallel_reduce(
      pool_, source.size(), Pass{}, partial_passes_,
      [&](Pass& acc, std::size_t i) {
        const Eigen::Vector3d a = source.points[i].cast<double>();
        const Eigen::Vector3f query = (pose * a).cast<float>();
        int* idx = &next_.candidates[i * ku];
        float sq[KdTree::kMaxK];
        // Warm start: the current candidates, at this pose, bound the k-th nearest distance
        // from above, so the search can prune with it and stays exact.
        float bound = max_sq;
        const int current_count = have_current ? current_.counts[i] : 0;
        if (current_count > 0) {
          float farthest = 0.f, nearest = std::numeric_limits<float>::infinity();
          for (int c = 0; c < current_count; ++c) {
            const auto t = static_cast<std::size_t>(current_.candidates[i * ku + static_cast<std::size_t>(c)]);
            const float d = (tgt.points[t] - query).squaredNorm();
            farthest = std::max(farthest, d);
            nearest = std::min(nearest, d);
          }
          // With all k candidates, the farthest bounds the k-th nearest distance. And a
          // candidate farther than nearest^2 + weight^2 can never win the combined distance
          // (|dI| <= 1), so the search need not look beyond it either.
          float limit = current_count == k ? farthest : max_sq;
          if (k > 1) limit = std::min(limit, nearest + weight_sq);
          // The margin covers rounding differences between these distances and the tree's.
          bound = std::min(max_sq, limit * (1.f + 1e-5f) + 1e-12f);
        }
        const int found = k == 1 ? (target.nearest(query, bound, idx, sq) ? 1 : 0)
                                 : target.knn(query, k, bound, idx, sq);
        next_.counts[i] = found;
        int j = found > 0 ? idx[0] : -1;
        if (found > 1) {
          // Position kNN, then the candidate closest in geometry plus normalised intensity.
          float best = std::numeric_limits<float>::infinity();
          for (int c = 0; c < found; ++c) {
            const float di = source.intensity[i] - tgt.intensity[static_cast<std::size_t>(idx[c])];
            const float combined = sq[c] + weight_sq * di * di;
            if (combined < best) best = combined, j = idx[c];
          }
        }
        next_.target[i] = j;
        double e = 0.0;
        if (j >= 0) {
          const auto tj = static_cast<std::size_t>(j);
          e = GicpFactor::linearize(pose, a, source.covariances[i], tgt.points[tj].cast<double>(),
                                    tgt.covariances[tj], acc.system);
        }
        const int previous = have_current ? current_.target[i] : -1;
        if (previous >= 0) {
          const auto tp = static_cast<std::size_t>(previous);
          acc.previous_error += previous == j ? e
                                              : GicpFactor::error(pose, a, source.covariances[i],
                                                                  tgt.points[tp].cast<double>(),
                                                                  tgt.covariances[tp]);
        }
      },
      [](Pass& total, const Pass& part) { total.add(part); });
}

GicpResult Gicp::align(const RegistrationTarget& target, const GicpCloud& source,
                       const Eigen::Isometry3d& initial) {
  GicpResult result;
  result.pose = initial;
  const GicpCloud& tgt = target.cloud();
  if (source.covariances.size() != source.size())
    throw std::invalid_argument("Gicp::align: source has " + std::to_string(source.size()) +
                                " points but " + std::to_string(source.covariances.size()) +
                                " covariances");
  if (source.empty() || tgt.empty()) {
    result.failure = source.empty() ? "empty source" : "empty target";
    return result;
  }
  if (!initial.matrix().allFinite()) throw std::invalid_argument("Gicp::align: initial pose is not finite");
  const bool with_intensity = settings_.use_intensity && source.has_intensity() && tgt.has_intensity() &&
                              settings_.intensity_weight > 0.0 && settings_.intensity_candidates > 1;

  // Levenberg-Marquardt. Each pass finds correspondences at a candidate pose and linearises
  // there; the candidate is accepted if it lowers the error of the current correspondences,
  // and then its linearisation becomes the current one. On rejection the damping rises.
  Pass current = pass(target, source, result.pose, with_intensity, false);
  std::swap(current_, next_);
  linearised_at_ = result.pose;
  result.iterations = 1;
  double lambda = settings_.initial_lambda;
  int rejected = 0;
  while (current.system.inliers >= 6 && result.iterations < settings_.max_iterations) {
    const geometry::Matrix6d A = current.system.H + lambda * geometry::Matrix6d::Identity();
    const geometry::Vector6d delta = A.ldlt().solve(-current.system.g);
    if (!delta.allFinite()) break;
    const Eigen::Isometry3d candidate = result.pose * geometry::se3_exp(delta);
    if (delta.head<3>().norm() < settings_.rotation_epsilon &&
        delta.tail<3>().norm() < settings_.translation_epsilon) {
      // A step below the epsilons: take it without another pass. The linearisation (Hessian,
      // inliers, fitness) then stems from a pose within the epsilons of the returned one.
      result.pose = candidate;
      result.converged = true;
      break;
    }
    Pass next = pass(target, source, candidate, with_intensity, true);
    ++result.iterations;
    if (next.previous_error <= current.system.error) {
      result.pose = candidate;
      current = next;
      std::swap(current_, next_);
      linearised_at_ = candidate;
      lambda /= 10.0;
      rejected = 0;
    } else {
      lambda *= 10.0;
      if (++rejected >= settings_.max_lambda_trials) {
        // No damped step lowers the error: we sit at a minimum of these correspondences.
        result.converged = true;
        break;
      }
    }
  }
  const LinearSystem& sys = current.system;

  result.hessian = sys.H;
  result.num_inliers = sys.inliers;
  result.inlier_ratio = static_cast<double>(sys.inliers) / static_cast<double>(source.size());
  result.fitness = sys.inliers > 0 ? sys.squared_distance / static_cast<double>(sys.inliers) : 0.0;
  result.error = sys.error;

  const double d_max = settings_.max_correspondence_distance;
  if (sys.inliers < 6) {
    result.failure = "only " + std::to_string(sys.inliers) + " correspondences";
  } else if (!result.converged) {
    result.failure = "did not converge in " + std::to_string(settings_.max_iterations) + " passes";
  } else if (result.inlier_ratio < settings_.min_inlier_ratio) {
    result.failure = "inlier ratio " + std::to_string(result.inlier_ratio) + " below " +
                     std::to_string(settings_.min_inlier_ratio);
  } else if (result.fitness > settings_.max_fitness_ratio * d_max * d_max) {
    result.failure = "fitness " + std::to_string(result.fitness) + " m^2 above " +
                     std::to_string(settings_.max_fitness_ratio * d_max * d_max);
  }
  result.accepted = result.failure.empty();
  return result;
}

std::vector<geometry::Matrix6d> Gicp::hessian_by_label(const RegistrationTarget& target, const GicpCloud& source,
                                                       const std::vector<int>& target_labels, int labels) const {
  const GicpCloud& tgt = target.cloud();
  if (target_labels.size() != tgt.size() || current_.target.size() != source.size() || labels < 1)
    throw std::invalid_argument("Gicp::hessian_by_label: labels, target or source do not match the last align()");
  std::vector<LinearSystem> shares(static_cast<std::size_t>(labels));
  for (std::size_t i = 0; i < source.size(); ++i) {
    const int j = current_.target[i];
    if (j < 0) continue;
    const auto tj = static_cast<std::size_t>(j);
    const int label = target_labels[tj];
    if (label < 0 || label >= labels) throw std::invalid_argument("Gicp::hessian_by_label: label out of range");
    (void)GicpFactor::linearize(linearised_at_, source.points[i].cast<double>(), source.covariances[i],
                                tgt.points[tj].cast<double>(), tgt.covariances[tj],
                                shares[static_cast<std::size_t>(label)]);
  }
  std::vector<geometry::Matrix6d> out;
  for (const LinearSystem& s : shares) out.push_back(s.H);
  return out;
}

}  // namespace colrio::registration
