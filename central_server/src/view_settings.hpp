#pragma once

namespace colrio::server {

/// The swarm view's map (swarm_view.hpp): what the ROS 2 viewers and the recording get.
struct ViewSettings {
  /// A viewer's map: at 0.5 m a sixth of the points of the 0.2 m map.pcd, enough to see the
  /// scene, and small enough to send every period (campus: about 1 MB).
  double map_voxel_m = 0.5;
  /// Source seconds between maps: each one decodes every keyframe's cloud. 0: after every update.
  double map_period_s = 10.0;
};

}  // namespace colrio::server
