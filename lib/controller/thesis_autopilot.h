// The thesis's chapter 4 attitude loops as a model for the closed-loop fit (issue 29): the roll and
// pitch PIDs of the gyro in cruise mode (eqs. 4.22, 4.23) and the heading PID (4.21), as the flight
// core's Autopilot runs them every 20 ms (flight/control.h, Pid::Update below its limits), fed the
// attitude reference and the gyro's measured rate:
//
//   e     = reference - attitude          (the attitude: the measured rate's integral, trapezoid)
//   I    += ki e dt                        (before the output, as Pid::Update)
//   u     = sign (kp e + kd (d reference / dt - rate) + I)
//
// `sign` the sign of the gyro's gain (negative in Table 3.7: the loop is negative feedback with it).
// The attitude's and the integrator's initial values are free states (the integrator also carries the
// trim the loop holds: the log's input is the gyro's, about no trim). Not in the linear form: the
// output limits (+-0.5 about the trim) and the anti-windup, the bumpless switch-in's fading blend.
#pragma once

#include "controller/loop.h"

namespace crossid {

/// The loop at interval h (the avionics' 20 ms); gains in SI (normalised input per rad, per rad/s,
/// per rad s: flight/control.h's AttitudeGainsFromTable).
LinearLoopController ThesisAttitudeLoop(double kp, double ki, double kd, double sign, double h,
                                        const std::string& description);

}  // namespace crossid
