#pragma once
// Accepted messages into the back end's input: the one conversion the live server and a replay
// of its journal share, so that both feed the mapper the same keyframes and ranges.
#include <vector>

#include <colrio/backend/swarm_mapper.hpp>
#include <colrio/geometry/point_cloud.hpp>
#include <colrio/msgs/Keyframe.h>
#include <colrio/msgs/RangeBatch.h>

namespace colrio::server {

/// A validated keyframe's pose part (its cloud and descriptor come as a MapperCloud).
backend::MapperKeyframe to_mapper_keyframe(const msgs::Keyframe& keyframe);
/// A validated keyframe cloud with its points as validate() decoded them. A descriptor the place
/// module cannot read is logged and left out (the keyframe is kept aside from place recognition).
backend::MapperCloud to_mapper_cloud(const msgs::KeyframeCloud& cloud_part, geometry::PointCloud cloud);

/// Every range of a validated batch, in the batch's order.
std::vector<backend::MapperRange> to_mapper_ranges(const msgs::RangeBatch& batch);

}  // namespace colrio::server
