#include "fit/solver.h"

#include <glog/logging.h>

#include <mutex>

namespace crossid {

ceres::Solver::Options QuietSolverOptions() {
  static std::once_flag once;
  std::call_once(once, [] { FLAGS_minloglevel = google::GLOG_FATAL; });
  ceres::Solver::Options so;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  return so;
}

}  // namespace crossid
