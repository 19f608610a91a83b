#include "colrio/eval/ape.hpp"

#include <cmath>

namespace colrio::eval {

std::vector<double> ape_translation_errors(const PosePairs& pairs) {
  std::vector<double> errors(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    errors[k] = (pairs.est[k].translation() - pairs.gt[k].translation()).norm();
  }
  return errors;
}

std::vector<double> ape_rotation_errors_deg(const PosePairs& pairs) {
  std::vector<double> errors(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const Eigen::Matrix3d error = pairs.gt[k].linear().transpose() * pairs.est[k].linear();
    errors[k] = rotation_angle(error) * (180.0 / EIGEN_PI);
  }
  return errors;
}

}  // namespace colrio::eval
