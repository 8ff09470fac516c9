// PX4's multicopter rate controller as a model (issue 29): RateControl (src/lib/rate_control of the
// 1.10+ releases; mc_att_control's control_attitude_rates before them) on one body axis, with the
// attitude controller's P (MC_ROLL_P, ...) in front of it when the loop's reference is an attitude,
// read from a ULog's parameters (or the `px4_` header lines crossid import keeps of them).
//
// Per loop of the gyro's interval, in rad/s (RateControl::update, updateIntegral):
//   e     = rate_sp - rate
//   accel = LPF2(d rate / dt)      the angular acceleration: the rate's derivative through the 2nd-order
//                                  Butterworth lowpass IMU_DGYRO_CUTOFF (MC_DTERM_CUTOFF, on the rate
//                                  before its derivative, in the 1.7-1.9 releases: the same linear filter;
//                                  none before, or for a cutoff of 0)
//   u     = K P e + I - K D accel + FF rate_sp      (the torque setpoint, actuator_controls[0..2])
//   I    += K I (1 - (e / 400 deg/s)^2)+ e dt, limited to +-MC_RR_INT_LIM
// K (MC_ROLLRATE_K, the "ideal" form; 1, the "parallel" form, when the log has none: firmware before
// 1.9) multiplies P, I and D, not FF. The attitude loop's P is the quaternion controller's small-angle
// form: rate_sp = MC_ROLL_P (attitude target - attitude). Not modelled: TPA (MC_TPA_*), the rate
// setpoint's limits (MC_ROLLRATE_MAX), the integrator's freeze at the control allocator's saturation,
// its i_factor (1 within 0.3 % for rate errors below 20 deg/s; the linear form has 1), the yaw torque's
// lowpass (MC_YAW_TQ_CUTOFF), the gyro's own filters (IMU_GYRO_CUTOFF, the notches: the loop reads the
// rate the log holds).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "controller/loop.h"

namespace crossid {

/// One axis's rate PID and attitude P, with what the log did not hold.
struct Px4RateGains {
  int axis = 0;  ///< 0 roll, 1 pitch, 2 yaw
  double P = 0, I = 0, D = 0, FF = 0, K = 1, int_lim = 0;
  double dgyro_cutoff_hz = 0;  ///< the D term's lowpass (0: none)
  double angle_P = 0;          ///< MC_ROLL_P, ... (0 when the log has none)
  double loop_hz = 0;          ///< IMU_GYRO_RATEMAX (0 when the log has none: the log's interval)
  /// The parameters the log did not hold, taken as their older firmware's meaning (K 1, no D lowpass, FF 0,
  /// no integrator limit).
  std::vector<std::string> absent;
  /// One line: "PX4 rate controller roll: P 0.15 I 0.2 D 0.003 FF 0 K 1 (parallel), INT_LIM 0.3, D lowpass
  /// 30 Hz; MC_ROLL_P 6.5".
  std::string Describe() const;
};

/// The parameter names of `axis`'s gains: "MC_ROLLRATE_P", ... and the integrator limit's.
std::string Px4RateParameter(int axis, const char* gain);

/// Reads the gains of `axis` from the parameters. Throws crossid::Error naming `source` when
/// MC_xxxRATE_P, _I or _D is missing (not a multicopter log, or one whose parameters were not logged).
Px4RateGains Px4RateGainsFromParameters(const std::vector<std::pair<std::string, double>>& params, int axis,
                                        const std::string& source);

/// The PX4 parameters a crossid log's header keeps (crossid import: `px4_NAME: value`).
std::vector<std::pair<std::string, double>> Px4ParametersOfHeader(
    const std::vector<std::pair<std::string, std::string>>& header);

/// Whether a PX4 parameter is one the rate and attitude controllers' model reads (the import keeps those).
bool IsPx4ControllerParameter(const std::string& name);

/// The rate controller's state between loops.
struct Px4RateState {
  double last_rate = 0, integrator = 0;
  double z1 = 0, z2 = 0;  ///< the lowpass's delay line (direct form II)
  bool reset = true;      ///< the next loop starts the derivative and its lowpass from rest
};
struct Px4RateTerms {
  double error = 0, P = 0, I = 0, D = 0, FF = 0, accel = 0;
  double out = 0;  ///< P + I + D + FF: the torque setpoint
};
/// One loop at interval dt (`linear`: the integrator without its i_factor and limit, the linear form's).
Px4RateTerms StepPx4Rate(const Px4RateGains& g, double dt, double rate_sp, double rate, bool linear,
                         Px4RateState* s);

/// The axis's loop as the closed-loop fit takes it, at interval h, fed the rate setpoint (or an attitude
/// target through MC_xxx_P, the attitude integrated from the measured rate inside the loop: a free initial
/// state, as the integrator's). Throws crossid::Error when the attitude loop is asked for without MC_xxx_P.
LinearLoopController Px4RateLoop(const Px4RateGains& g, double h, bool attitude_loop);

}  // namespace crossid
