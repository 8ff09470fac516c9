// A damped sinusoid fitted to a recorded oscillation (the trifilar pendulum logged by the IMU).
#pragma once

#include <span>
#include <vector>

namespace crossid {

/// y = offset + A e^(-zeta wn t) sin(wd t + phi), wd = wn sqrt(1 - zeta^2).
struct DampedSine {
  double amplitude = 0, zeta = 0, wn = 0, wd = 0, phase = 0, offset = 0;
  double period_damped = 0;    ///< 2 pi / wd, s
  double period_undamped = 0;  ///< 2 pi / wn = the damped period times sqrt(1 - zeta^2)
  double fit_percent = 0;
};

/// Fits with Ceres from a start given by the zero crossings and the decay of the peaks.
/// Throws crossid::Error when the record holds fewer than three half-cycles.
DampedSine FitDampedSine(std::span<const double> t, std::span<const double> y);

}  // namespace crossid
