#include "colrio/sim/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace colrio::sim {

CubicSpline::CubicSpline(std::vector<double> knots, const std::vector<Eigen::Vector3d>& points)
    : knots_(std::move(knots)) {
  const std::size_t n = knots_.size();
  if (n < 2 || points.size() != n) throw std::invalid_argument("spline: need at least two points and one knot each");
  for (std::size_t i = 1; i < n; ++i)
    if (!(knots_[i] > knots_[i - 1])) throw std::invalid_argument("spline: knots must increase strictly");
  // Natural end conditions (zero second derivative); tridiagonal system for the second
  // derivatives M_i solved by the Thomas algorithm.
  std::vector<double> h(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) h[i] = knots_[i + 1] - knots_[i];
  std::vector<Eigen::Vector3d> M(n, Eigen::Vector3d::Zero());
  if (n > 2) {
    const std::size_t m = n - 2;
    std::vector<double> diag(m), upper(m);
    std::vector<Eigen::Vector3d> rhs(m);
    for (std::size_t k = 0; k < m; ++k) {
      const std::size_t i = k + 1;
      diag[k] = 2.0 * (h[i - 1] + h[i]);
      upper[k] = h[i];
      rhs[k] = 6.0 * ((points[i + 1] - points[i]) / h[i] - (points[i] - points[i - 1]) / h[i - 1]);
    }
    for (std::size_t k = 1; k < m; ++k) {
      const double w = h[k] / diag[k - 1];  // sub-diagonal entry of row k is h[k]
      diag[k] -= w * upper[k - 1];
      rhs[k] -= w * rhs[k - 1];
    }
    M[m] = rhs[m - 1] / diag[m - 1];
    for (std::size_t k = m - 1; k-- > 0;) M[k + 1] = (rhs[k] - upper[k] * M[k + 2]) / diag[k];
  }
  for (std::size_t i = 0; i + 1 < n; ++i) {
    a_.push_back(points[i]);
    b_.push_back((points[i + 1] - points[i]) / h[i] - h[i] * (2.0 * M[i] + M[i + 1]) / 6.0);
    c_.push_back(M[i] / 2.0);
    d_.push_back((M[i + 1] - M[i]) / (6.0 * h[i]));
  }
}

void CubicSpline::evaluate(double u, Eigen::Vector3d& p, Eigen::Vector3d& d1, Eigen::Vector3d& d2,
                           Eigen::Vector3d& d3) const {
  u = std::clamp(u, knots_.front(), knots_.back());
  const auto it = std::upper_bound(knots_.begin(), knots_.end(), u);
  const std::size_t i = std::min<std::size_t>(std::max<std::ptrdiff_t>(it - knots_.begin() - 1, 0), a_.size() - 1);
  const double s = u - knots_[i];
  p = a_[i] + s * (b_[i] + s * (c_[i] + s * d_[i]));
  d1 = b_[i] + s * (2.0 * c_[i] + 3.0 * s * d_[i]);
  d2 = 2.0 * c_[i] + 6.0 * s * d_[i];
  d3 = 6.0 * d_[i];
}

namespace {
// Smootherstep speed profile S(x) = 6x^5 - 15x^4 + 10x^3, its integral and derivatives: zero
// speed, acceleration and jerk at both ends.
double S(double x) { return x * x * x * (10.0 + x * (-15.0 + 6.0 * x)); }
double S_integral(double x) { return x * x * x * x * (2.5 + x * (-3.0 + x)); }
double S1(double x) { return 30.0 * x * x * (x - 1.0) * (x - 1.0); }
double S2(double x) { return 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x); }
}  // namespace

Trajectory::Trajectory(const TrajectorySpec& spec, const Terrain* terrain) : spec_(spec), terrain_(terrain) {
  if (spec.waypoints.size() < 2) throw std::invalid_argument("trajectory needs at least two waypoints");
  if (!(spec.speed > 0.0)) throw std::invalid_argument("trajectory speed must be positive");
  if (spec.kind == VehicleKind::Ground && !terrain) throw std::invalid_argument("a ground vehicle needs a terrain");
  std::vector<Eigen::Vector3d> points = spec.waypoints;
  if (spec.kind == VehicleKind::Ground)
    for (auto& p : points) p.z() = 0.0;
  std::vector<double> knots{0.0};
  for (std::size_t i = 1; i < points.size(); ++i) {
    const double chord = (points[i] - points[i - 1]).norm();
    if (chord < 1e-3)
      throw std::invalid_argument("waypoints " + std::to_string(i - 1) + " and " + std::to_string(i) + " coincide");
    knots.push_back(knots.back() + chord / spec.speed);
  }
  spline_ = CubicSpline(knots, points);
  duration_u_ = knots.back();
  ramp_ = std::min(spec.ramp, duration_u_);
  if (!(ramp_ > 0.0)) throw std::invalid_argument("trajectory ramp must be positive");
  end_time_ = spec.start_time + spec.rest_before + duration_u_ + ramp_ + spec.rest_after;
  // Path length by Simpson's rule over the spline parameter.
  const int steps = std::max(64, static_cast<int>(duration_u_ * 20.0)) & ~1;
  const double hu = duration_u_ / steps;
  Eigen::Vector3d p, d1, d2, d3;
  auto speed_at = [&](double u) {
    spline_.evaluate(u, p, d1, d2, d3);
    if (spec_.kind == VehicleKind::Ground) {
      const auto g = terrain_->derivatives(p.x(), p.y()).gradient;
      d1.z() = g.dot(d1.head<2>());
    }
    return d1.norm();
  };
  for (int k = 0; k <= steps; ++k) length_ += (k == 0 || k == steps ? 1.0 : (k % 2 ? 4.0 : 2.0)) * speed_at(k * hu);
  length_ *= hu / 3.0;
}

// sigma(t): spline parameter reached at time t, with three time derivatives.
void Trajectory::warp(double t, double& s, double& s1, double& s2, double& s3) const {
  const double T = ramp_;
  const double t_up = spec_.start_time + spec_.rest_before;
  const double t_cruise = t_up + T;
  const double t_down = t_up + duration_u_;  // ramp-up gains T/2, cruise U - T, ramp-down T/2
  const double t_stop = t_down + T;
  s1 = s2 = s3 = 0.0;
  if (t <= t_up) {
    s = 0.0;
  } else if (t < t_cruise) {
    const double x = (t - t_up) / T;
    s = T * S_integral(x);
    s1 = S(x);
    s2 = S1(x) / T;
    s3 = S2(x) / (T * T);
  } else if (t <= t_down) {
    s = 0.5 * T + (t - t_cruise);
    s1 = 1.0;
  } else if (t < t_stop) {
    const double x = (t - t_down) / T;
    s = duration_u_ - T * S_integral(1.0 - x);
    s1 = S(1.0 - x);
    s2 = -S1(1.0 - x) / T;
    s3 = S2(1.0 - x) / (T * T);
  } else {
    s = duration_u_;
  }
}

MotionState Trajectory::state(double t) const {
  double s, s1, s2, s3;
  warp(t, s, s1, s2, s3);
  Eigen::Vector3d P, P1, P2, P3;
  spline_.evaluate(s, P, P1, P2, P3);
  MotionState m;
  m.t = t;
  m.position = P;
  m.velocity = P1 * s1;
  m.acceleration = P2 * s1 * s1 + P1 * s2;
  const Eigen::Vector3d jerk = P3 * s1 * s1 * s1 + 3.0 * P2 * s1 * s2 + P1 * s3;

  // Heading from the path tangent (defined even at rest, where the velocity is zero).
  const double tx = P1.x(), ty = P1.y();
  const double txy2 = tx * tx + ty * ty;
  if (txy2 < 1e-12) throw std::runtime_error("trajectory has a vertical tangent at t=" + std::to_string(t) +
                                             ": the heading is undefined (add horizontal motion)");
  const double psi = std::atan2(ty, tx);
  const double psi_dot = (tx * P2.y() - ty * P2.x()) / txy2 * s1;

  // "Up" direction of the body and its rate.
  Eigen::Vector3d up, up_dot;
  if (spec_.kind == VehicleKind::Ground) {
    const auto d = terrain_->derivatives(P.x(), P.y());
    const Eigen::Vector2d vxy = m.velocity.head<2>(), axy = m.acceleration.head<2>();
    m.position.z() = d.h + spec_.ride_height;
    m.velocity.z() = d.gradient.dot(vxy);
    m.acceleration.z() = vxy.dot(d.hessian * vxy) + d.gradient.dot(axy);
    up = Eigen::Vector3d(-d.gradient.x(), -d.gradient.y(), 1.0);
    const Eigen::Vector2d g_dot = d.hessian * vxy;
    up_dot = Eigen::Vector3d(-g_dot.x(), -g_dot.y(), 0.0);
  } else {
    up = m.acceleration + Eigen::Vector3d(0.0, 0.0, spec_.gravity);
    up_dot = jerk;
  }

  // ZYX Euler angles: yaw psi, then pitch and roll that turn body z onto `up`.
  const double c = std::cos(psi), sn = std::sin(psi);
  const double uf = c * up.x() + sn * up.y(), ul = -sn * up.x() + c * up.y(), uz = up.z();
  const double uf_dot = c * up_dot.x() + sn * up_dot.y() + ul * psi_dot;
  const double ul_dot = -sn * up_dot.x() + c * up_dot.y() - uf * psi_dot;
  const double uz_dot = up_dot.z();
  const double theta_terrain = std::atan2(uf, uz);
  const double theta_terrain_dot = (uz * uf_dot - uf * uz_dot) / (uf * uf + uz * uz);
  const double q = std::hypot(uf, uz);
  const double q_dot = (uf * uf_dot + uz * uz_dot) / q;
  const double phi_terrain = std::atan2(-ul, q);
  const double phi_terrain_dot = (-q * ul_dot + ul * q_dot) / (ul * ul + q * q);
  double theta = theta_terrain, theta_dot = theta_terrain_dot, phi = phi_terrain, phi_dot = phi_terrain_dot;
  const GroundVibration& vib = spec_.vibration;
  if (spec_.kind == VehicleKind::Ground && (vib.tilt > 0.0 || vib.heave > 0.0)) {
    // f = A s1 g(t): its derivatives by the product rule, s1..s3 being the warp's.
    double f[3], f1[3], f2[3];
    for (int axis = 0; axis < 3; ++axis) {
      double g = 0.0, g1 = 0.0, g2 = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double w = vib.omega(axis, k), x = w * t + vib.phase(axis, k);
        g += std::sin(x), g1 += w * std::cos(x), g2 -= w * w * std::sin(x);
      }
      const double A = (axis < 2 ? vib.tilt : vib.heave) / std::sqrt(3.0);
      f[axis] = A * s1 * g;
      f1[axis] = A * (s2 * g + s1 * g1);
      f2[axis] = A * (s3 * g + 2.0 * s2 * g1 + s1 * g2);
    }
    phi += f[0], phi_dot += f1[0];
    theta += f[1], theta_dot += f1[1];
    m.position.z() += f[2], m.velocity.z() += f1[2], m.acceleration.z() += f2[2];
  }

  m.orientation = Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX());
  const double st = std::sin(theta), ct = std::cos(theta), sp = std::sin(phi), cp = std::cos(phi);
  m.angular_velocity = Eigen::Vector3d(phi_dot - psi_dot * st, theta_dot * cp + psi_dot * ct * sp,
                                       -theta_dot * sp + psi_dot * ct * cp);
  return m;
}

}  // namespace colrio::sim
