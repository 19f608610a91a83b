#pragma once
// g2o pose graphs: VERTEX_SE3:QUAT, EDGE_SE3:QUAT, VERTEX_SE2, EDGE_SE2 and FIX.
//
// Everything is held as 3D: a 2D graph becomes a planar 3D graph (z = 0, rotation about z). The
// information matrix of an edge is stored in the (rotation, translation) order of
// colrio::geometry, i.e. g2o's blocks swapped and not rescaled:
//   3D: g2o order (x y z qx qy qz) -> ours (qx qy qz x y z);
//   2D: g2o order (x y theta)      -> ours (roll pitch theta x y z), where roll, pitch and z are
//       not measured by a planar edge and get the largest in-plane diagonal entry, which keeps the
//       normal equations well conditioned without changing the planar optimum (their residuals
//       stay zero there). Writing a planar graph gives the original 3x3 information back.
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colrio/geometry/so3.hpp"

namespace colrio::io {

struct G2oVertex {
  std::uint64_t id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

struct G2oEdge {
  std::uint64_t from = 0;
  std::uint64_t to = 0;
  Eigen::Isometry3d measurement = Eigen::Isometry3d::Identity();  ///< from_T_to
  geometry::Matrix6d information = geometry::Matrix6d::Identity();  ///< (rotation, translation)
};

struct G2oGraph {
  bool planar = false;  ///< read from VERTEX_SE2 / EDGE_SE2 records (all of them)
  std::vector<G2oVertex> vertices;  ///< in file order
  std::vector<G2oEdge> edges;       ///< in file order
  std::vector<std::uint64_t> fixed;  ///< ids named by FIX records
};

/// Reads a g2o file. Throws std::runtime_error naming the file, the line and the problem (unknown
/// record, missing or non-numeric fields, NaN, zero quaternion, non-positive-definite information,
/// duplicate vertex, edge to an unknown vertex, mixed 2D and 3D records).
G2oGraph read_g2o(const std::string& path);
/// The same from a stream; `name` is used in error messages in place of a file name.
G2oGraph parse_g2o(std::istream& in, const std::string& name);

/// Writes SE2 records for a planar graph and SE3:QUAT records otherwise, with full precision.
void write_g2o(const std::string& path, const G2oGraph& graph);
void write_g2o(std::ostream& out, const G2oGraph& graph);

/// 2D information (x, y, theta) to the 6x6 (rotation, translation) form described above, and back.
geometry::Matrix6d planar_information_to_3d(const Eigen::Matrix3d& info_xyt);
Eigen::Matrix3d planar_information_from_3d(const geometry::Matrix6d& info);

}  // namespace colrio::io
