#include "colrio/sim/movers.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace colrio::sim {

Movers::Movers(const Terrain* terrain, std::vector<MoverSpec> specs) : terrain_(terrain), specs_(std::move(specs)) {
  for (const auto& m : specs_) {
    if (!m.from.allFinite() || !m.to.allFinite() || (m.to - m.from).norm() < 1e-3 || !(m.speed > 0.0) ||
        !std::isfinite(m.speed) || !std::isfinite(m.phase) || !m.size.allFinite() || (m.size.array() <= 0.0).any())
      throw std::invalid_argument("mover '" + m.name + "': needs a path of positive length, a positive speed and size");
  }
  if (!specs_.empty() && terrain_ == nullptr) throw std::invalid_argument("movers need a terrain to stand on");
}

Primitive Movers::at(std::size_t i, double t) const {
  const MoverSpec& m = specs_[i];
  const Eigen::Vector2d span = m.to - m.from;
  const double length = span.norm();
  const Eigen::Vector2d u = span / length;
  double s = std::fmod(m.phase + m.speed * t, 2.0 * length);
  if (s < 0.0) s += 2.0 * length;
  const bool out = s < length;
  const Eigen::Vector2d p = out ? Eigen::Vector2d(m.from + s * u) : Eigen::Vector2d(m.to - (s - length) * u);
  const double yaw = std::atan2(out ? u.y() : -u.y(), out ? u.x() : -u.x());
  // Sunk 0.1 m into the ground so that no gap opens under it on a slope.
  constexpr double kSink = 0.1;
  Primitive box;
  box.shape = Shape::Box;
  box.pose = Eigen::Isometry3d::Identity();
  box.pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  box.pose.translation() = Eigen::Vector3d(p.x(), p.y(), terrain_->height(p.x(), p.y()) + 0.5 * m.size.z() - 0.5 * kSink);
  box.size = 0.5 * Eigen::Vector3d(m.size.x(), m.size.y(), m.size.z() + kSink);
  box.reflectance = m.reflectance;
  box.name = m.name;
  return box;
}

void Movers::along_paths_near(const Eigen::Vector3d& origin, double reach, std::vector<std::size_t>& out) const {
  out.clear();
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    const MoverSpec& m = specs_[i];
    const Eigen::Vector2d ab = m.to - m.from, p = origin.head<2>();
    const double s = std::clamp((p - m.from).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    if ((p - (m.from + s * ab)).norm() <= reach + 0.5 * m.size.norm()) out.push_back(i);  // xy only: conservative
  }
}

void Movers::near(const Eigen::Vector3d& origin, double reach, double t, const std::vector<std::size_t>& candidates,
                  std::vector<Primitive>& out) const {
  out.clear();
  for (const std::size_t i : candidates) {
    Primitive box = at(i, t);
    if ((box.pose.translation() - origin).norm() <= reach + box.size.norm()) out.push_back(std::move(box));
  }
}

bool Movers::blocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double t) const {
  const Eigen::Vector3d ab = b - a;
  const double length = ab.norm();
  if (length < 1e-9) return false;
  const Eigen::Vector3d d = ab / length;
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    const Primitive box = at(i, t);
    // Bounding sphere first: most movers are nowhere near the segment.
    const Eigen::Vector3d c = box.pose.translation() - a;
    const double along = std::clamp(c.dot(d), 0.0, length);
    if ((c - along * d).norm() > box.size.norm()) continue;
    Hit hit;
    if (World::intersect(box, a, d, length, hit)) return true;
  }
  return false;
}

bool nearest_mover_hit(const std::vector<Primitive>& movers, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       Hit& best) {
  bool found = false;
  for (const Primitive& box : movers) {
    const Eigen::Vector3d c = box.pose.translation() - o;
    const double along = c.dot(d);
    if (along + box.size.norm() < 0.0 || (c - along * d).norm() > box.size.norm()) continue;
    if (World::intersect(box, o, d, best.t, best)) {
      best.primitive = Hit::kNothing;
      found = true;
    }
  }
  return found;
}

}  // namespace colrio::sim
