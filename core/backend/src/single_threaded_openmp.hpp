#pragma once
// Private to colrio_backend: holds CHOLMOD's OpenMP regions at the calling thread.
#include <omp.h>

namespace colrio::backend {

// Debian's CHOLMOD factorises supernodes in OpenMP regions of a team of four, fixed when it was
// compiled (CHOLMOD_OMP_NUM_THREADS), whatever the number of CPUs or omp_set_num_threads say. On
// two cores, four threads that spin while they wait took a third of `colrio_bench backend`'s time
// (a profile: futex calls and libgomp's spin loops), and on a loaded machine the main thread waits
// for team members that are not scheduled. With no active parallel level allowed, every region
// runs on the calling thread alone; the setting is restored afterwards.
class SingleThreadedOpenMp {
 public:
  SingleThreadedOpenMp() : saved_(omp_get_max_active_levels()) { omp_set_max_active_levels(0); }
  ~SingleThreadedOpenMp() { omp_set_max_active_levels(saved_); }
  SingleThreadedOpenMp(const SingleThreadedOpenMp&) = delete;
  SingleThreadedOpenMp& operator=(const SingleThreadedOpenMp&) = delete;

 private:
  int saved_;
};

}  // namespace colrio::backend
