// Thread CPU time, for the per-step timings the core reports (steal and
// other processes on the machine do not count against a step).
#pragma once

#include <time.h>

namespace flock_slam::common {

inline double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

}  // namespace flock_slam::common
