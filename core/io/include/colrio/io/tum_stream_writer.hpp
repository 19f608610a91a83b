#pragma once
// A TUM trajectory written as it is produced, in time order, instead of held in memory until the
// end: a robot's live world pose at 200 Hz is 27 kB a second as poses. Poses may come a little
// out of order (a LiDAR frame is published after the IMU carried the pose past its end): each is
// held until the newest stamp is `reorder_window_s` past it, and a later pose with the same stamp
// replaces the earlier one. A pose older than one already written cannot keep the order: it is
// not written, and counted.
#include <cstddef>
#include <fstream>
#include <limits>
#include <map>
#include <string>

#include <Eigen/Geometry>

namespace colrio::io {

class TumStreamWriter {
 public:
  /// Throws TrajectoryError naming the file when it cannot be opened.
  TumStreamWriter(const std::string& path, double reorder_window_s);
  ~TumStreamWriter();  // writes what is held; errors then are only in close()
  TumStreamWriter(const TumStreamWriter&) = delete;
  TumStreamWriter& operator=(const TumStreamWriter&) = delete;

  void add(double stamp, const Eigen::Isometry3d& pose);
  /// Writes what is held and closes the file; throws TrajectoryError naming it on a write error.
  void close();

  std::size_t written() const { return written_; }
  std::size_t late() const { return late_; }  ///< poses older than one already written

 private:
  void write_up_to(double stamp);

  std::string path_;
  std::ofstream out_;
  double window_;
  std::map<double, Eigen::Isometry3d> held_;
  double last_written_ = -std::numeric_limits<double>::infinity();
  std::size_t written_ = 0, late_ = 0;
};

}  // namespace colrio::io
