#include "colrio/io/tum_stream_writer.hpp"

#include <cmath>

#include "colrio/io/trajectory.hpp"

namespace colrio::io {

TumStreamWriter::TumStreamWriter(const std::string& path, double reorder_window_s)
    : path_(path), out_(path, std::ios::trunc), window_(reorder_window_s) {
  if (!out_) throw TrajectoryError(path, 0, "cannot open for writing");
}

TumStreamWriter::~TumStreamWriter() {
  try {
    close();
  } catch (const TrajectoryError&) {  // close() is where a caller sees it
  }
}

void TumStreamWriter::add(double stamp, const Eigen::Isometry3d& pose) {
  if (!std::isfinite(stamp) || !(stamp > last_written_)) {
    ++late_;
    return;
  }
  held_.insert_or_assign(stamp, pose);
  write_up_to(held_.rbegin()->first - window_);
}

void TumStreamWriter::write_up_to(double stamp) {
  while (!held_.empty() && held_.begin()->first < stamp) {
    write_tum_pose(out_, held_.begin()->first, held_.begin()->second);
    last_written_ = held_.begin()->first;
    held_.erase(held_.begin());
    ++written_;
  }
}

void TumStreamWriter::close() {
  if (!out_.is_open()) return;
  write_up_to(std::numeric_limits<double>::infinity());
  out_.close();
  if (!out_) throw TrajectoryError(path_, 0, "write failed");
}

}  // namespace colrio::io
