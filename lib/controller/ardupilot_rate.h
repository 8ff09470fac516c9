// ArduPilot's rate controller as a model (issue 29): AC_PID (libraries/AC_PID/AC_PID.cpp of the 4.x
// releases) on one body axis, as AC_AttitudeControl_Multi runs it every loop, with the attitude loop's
// P (ATC_ANG_xxx_P) in front of it when the loop's reference is an attitude, read from a DataFlash
// log's PARM messages (or the `ap_` header lines crossid import keeps of them).
//
// Per loop of dt = 1 / SCHED_LOOP_RATE, in rad/s (AC_PID::update_all, update_i, get_ff):
//   target  = ATC_ANG_P (attitude target - attitude)      (with an attitude reference; else the rate target)
//   T      += alpha(FLTT) (target - T)                     alpha(f) = dt / (dt + 1 / (2 pi f)), 1 for f = 0
//   E      += alpha(FLTE) ((T - gyro) - E)
//   Dv     += alpha(FLTD) ((E - E_last) / dt - Dv)
//   I      += I E dt, limited to +-IMAX (and only shrinking while the motors are at a limit)
//   u       = P E + D Dv + I  +  FF T + D_FF (T - T_last) / dt   (the PID and its feed-forward, the
//             mixer's roll/pitch/yaw input; SystemID's injection is added to it at the mixer)
// The attitude loop's P is AC_AttitudeControl's sqrt_controller below its knee (linear for the small
// errors of a hover or a sweep); the input shaping (ATC_INPUT_TC) and the rate feed-forward of the
// attitude target shape the target only when the pilot moves it. Not modelled: the slew-rate limiter
// (SMAX, the Dmod the log carries: 1 unless the output oscillates), the PD sum limit (PDMX), the
// notches on target and error (NTF, NEF), the gyro's own filters (INS_GYRO_FILTER, the harmonic notch:
// the loop reads the gyro the log holds).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "controller/loop.h"

namespace crossid {

/// One axis's rate PID and attitude P, with what the log did not hold.
struct ArduPilotRateGains {
  std::string axis;  ///< "RLL", "PIT", "YAW"
  double P = 0, I = 0, D = 0, FF = 0, D_FF = 0, IMAX = 0, FLTT = 0, FLTE = 0, FLTD = 0;
  double angle_P = 0;  ///< ATC_ANG_xxx_P (0 when the log has none)
  double loop_hz = 0;  ///< SCHED_LOOP_RATE (0 when the log has none)
  /// The parameters the log did not hold, taken as 0 (no filter, no feed-forward, no limit):
  /// ArduPilot logs its whole parameter table, so these are a cut or generated log's.
  std::vector<std::string> absent;
  /// One line: "ArduPilot AC_PID RLL: P 0.135 I 0.135 D 0.0036 FF 0 IMAX 0.5 FLTT 21 FLTE 0 FLTD 21 Hz;
  /// ATC_ANG_RLL_P 4.5".
  std::string Describe() const;
};

/// The axis's name in ArduPilot's parameters: 0 roll "RLL", 1 pitch "PIT", 2 yaw "YAW".
const char* ArduPilotAxisName(int axis);

/// Reads the gains of `axis` from PARM name/value pairs (the last value of a name counts, as the
/// firmware's). Throws crossid::Error naming `source` when ATC_RAT_xxx_P, _I or _D is missing (not an
/// ArduCopter log, or one whose parameters were not logged).
ArduPilotRateGains ArduPilotRateGainsFromParameters(const std::vector<std::pair<std::string, double>>& params,
                                                    int axis, const std::string& source);

/// The ArduPilot parameters a crossid log's header keeps (crossid import: `ap_NAME: value`), as PARM
/// name/value pairs for ArduPilotRateGainsFromParameters; lines that are not numbers are left out.
std::vector<std::pair<std::string, double>> ArduPilotParametersOfHeader(
    const std::vector<std::pair<std::string, std::string>>& header);

/// The AC_PID's state between loops, and the terms of one loop as PIDR/PIDP/PIDY log them.
struct AcPidState {
  double target = 0, error = 0, derivative = 0, integrator = 0;
  bool reset = true;  ///< the next loop starts the filters from its inputs (AC_PID's _reset_filter)
};
struct AcPidTerms {
  double target = 0, error = 0, P = 0, I = 0, D = 0, FF = 0, DFF = 0;
  double out = 0;  ///< P + I + D + FF + DFF: the mixer's input from this axis
};
/// One loop of AC_PID::update_all and get_ff (`limit`: the motors at a limit, the integrator only
/// shrinks).
AcPidTerms StepAcPid(const ArduPilotRateGains& g, double dt, double target, double measurement, bool limit,
                     AcPidState* s);

/// The axis's loop as the closed-loop fit takes it: the rate PID at interval h, fed the rate target
/// (`attitude_loop` false: the reference is the logged rate target, RATE.RDes) or an attitude target
/// through ATC_ANG_xxx_P (the attitude then integrated from the measured rate inside the loop: its
/// initial value is a free state, as the integrator's). Throws crossid::Error when the attitude loop
/// is asked for and the log has no ATC_ANG_xxx_P.
LinearLoopController ArduPilotRateLoop(const ArduPilotRateGains& g, double h, bool attitude_loop);

}  // namespace crossid
