#pragma once

namespace colrio::server {

/// The swarm view's map (swarm_view.hpp): what the ROS 2 viewers and the recording get.
struct ViewSettings {
  /// A viewer's map: at 0.5 m a sixth of the points of the 0.2 m map.pcd, enough to see the
  /// scene, and small enough to send every period (campus: about 1 MB).
  double map_voxel_m = 0.5;
  /// Source seconds between two maps, paths and graphs (each robot's pose goes after every
  /// update): a map decodes every keyframe's cloud, and paths and graphs grow with the mission, so
  /// sent after every update they made a 20-minute patrol's recording 230 MB, and would make an
  /// hour of three robots several GB. 0: all after every update.
  double period_s = 10.0;
};

}  // namespace colrio::server
