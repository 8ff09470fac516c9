// Solver options every fit in crossid starts from: Ceres and the logging library under it say
// nothing on the user's terminal (a failed evaluation on NaN data would otherwise print a
// warning per iteration); what went wrong reaches the user as a crossid::Error instead.
#pragma once

#include <ceres/solver.h>

namespace crossid {

/// ceres::Solver::Options with logging_type SILENT and no progress output, after turning the
/// logging library's messages below FATAL off (once per process).
ceres::Solver::Options QuietSolverOptions();

}  // namespace crossid
