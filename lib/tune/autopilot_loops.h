// The loops of chapter 4's autopilot as tuning problems (issue 30): the roll, pitch and heading PIDs
// around the identified rate models (4.21-4.23; the loop BrokenLoopResponse gives, flight/control.h)
// and the position PIDs (4.28, 4.29) around the attitude loop they command, closed with its tuned
// gains (cascaded loops tuned inner first).
//
// The position loop's plant: the inverse dynamics (4.30, 4.31) make the acceleration command u an
// attitude reference (theta_ref = -u / g, phi_ref = u / g for small angles), the attitude loop's
// closed-loop response T_att carries it to the angle, and the tilt accelerates the vehicle (a_x =
// -g theta, a_y = g phi): a = T_att u, velocity a / s, position a / s^2, with the PID on the position
// error and its derivative the measured velocity. T_att is the cruise attitude loop's (the discrete
// loop's sampled angle) or, in hover mode, the gyro's own closed loop (eqs. 3.24, 3.25) through the
// autopilot's inverse of the identified static gain, held each step. Drag, which only damps, is left
// out (a conservative plant); the angle is taken as band-limited between samples (the position
// loop's crossover is two orders below the 50 Hz loop rate).
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>

#include "flight/control.h"
#include "flight/gyro_plant.h"
#include "tune/design.h"
#include "vehicle/vehicle_file.h"

namespace crossid {

enum class AutopilotLoop { kRoll, kPitch, kHeading, kX, kY };
/// "roll", "pitch", "heading" (or "yaw"), "x", "y"; throws crossid::Error otherwise.
AutopilotLoop ParseAutopilotLoop(const std::string& name);
const char* AutopilotLoopName(AutopilotLoop loop);
bool IsPositionLoop(AutopilotLoop loop);

/// The standard deviations of a model section's parameters (`std: {K: .., tau: ..}` beside them, as
/// identify writes it); 0 for a parameter without one.
std::vector<double> SectionStd(const YAML::Node& root, const std::string& dotted,
                               const std::vector<std::string>& names);

struct AutopilotTuneOptions {
  GyroMode mode = GyroMode::kCruise;
  double rate_hz = 50;
  double extra_delay_s = 0;  ///< an unmodelled delay the design must also hold on
};

/// One loop of the autopilot as a tuning problem, from the vehicle file's models and their
/// standard deviations, starting from `gains` (SI; the position loops around `gains`' attitude
/// loops). Throws crossid::Error naming the file when a model the loop needs is missing.
TuneProblem AutopilotTuneProblem(const VehicleFile& v, AutopilotLoop loop, const ControlGains& gains,
                                 const AutopilotTuneOptions& options);

/// Writes a PID's gains into `gains` for `loop`.
void SetLoopGains(ControlGains* gains, AutopilotLoop loop, const PidGains& g);
const PidGains& LoopGainsOf(const ControlGains& gains, AutopilotLoop loop);

/// The vehicle file's units: Table 4.1's for the attitude loops (the inverse of
/// AttitudeGainsFromTable), SI for the position loops.
PidGains FileUnits(AutopilotLoop loop, const PidGains& si);

}  // namespace crossid
