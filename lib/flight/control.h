// The autopilot of thesis chapter 4, run at 50 Hz (the 20 ms CTL thread): heading PID (4.21),
// roll and pitch PID for the gyro in cruise mode (4.22, 4.23), position PID (4.28, 4.29) with
// the inverse dynamics (4.30, 4.31); outputs are gyro inputs about the hover trims.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <numbers>
#include <string>

#include "flight/gyro_plant.h"
#include "vehicle/vehicle_file.h"

namespace crossid {

struct PidLimits {
  double out_min = -0.5, out_max = 0.5;  ///< output limits (normalised input about the trim, or m/s^2)
  double d_filter_tau = 0.04;            ///< s, first-order filter on the derivative of the error
};

/// A discrete PID with filtered derivative, integrator anti-windup (no integration while the
/// output is saturated in the error's direction; the integral term clamped to the limits),
/// and bumpless presetting. Gains in SI units (see docs/flight-core.md). Non-finite inputs
/// are refused: the output holds its last value.
class Pid {
 public:
  Pid() = default;
  Pid(const PidGains& gains, const PidLimits& limits) : g_(gains), l_(limits) {}

  /// One step. `error_rate`, when finite, is the measured derivative of the error (e.g. minus
  /// a gyro rate); otherwise the error is differenced and filtered.
  double Update(double error, double dt, double error_rate = NAN);

  /// Makes the next output continue from `output` (manual -> autopilot without a bump).
  void Preset(double output, double error, double error_rate);
  void Reset();
  double last_output() const { return out_; }

 private:
  PidGains g_;
  PidLimits l_;
  double integral_ = 0;  ///< ki * integral of the error, in output units
  double prev_error_ = NAN;
  double deriv_ = 0;
  double out_ = 0;
};

/// Table 4.1's gains have no units. Our reading (ERRATA): servo microseconds per degree of error
/// (kp), per degree per second (kd), per degree second (ki), with 500 us per unit of normalised
/// input (pulse_us 1000..2000 maps to -1..1). To SI: multiply by (180 / pi) / 500.
PidGains AttitudeGainsFromTable(const PidGains& table);

struct ControlGains {
  PidGains roll, pitch, heading, x, y;  ///< SI: normalised input per rad (attitude), m/s^2 per m (position)
};

/// The gains of the vehicle file: `control.<loop>` with the attitude loops converted from
/// Table 4.1's units; `tuned = true` takes `control.tuned.<loop>` where present (the position
/// loops of Table 4.1 are unstable under any reading we found: docs/flight-core.md).
ControlGains GainsFromVehicle(const Vehicle& v, bool tuned);

struct AutopilotInputs {
  double x = 0, y = 0, vn = 0, ve = 0;  ///< measured position and velocity, NED
  double phi = 0, theta = 0, psi = 0, p = 0, q = 0, r = 0;
};

struct AutopilotRefs {
  double phi = 0, theta = 0, psi = 0;  ///< attitude references, rad
  double x = 0, y = 0;                 ///< position references, m
  bool position = false;               ///< true: the position loop sets phi / theta
  /// m/s^2, NED: added to the position loop's outputs before the inverse dynamics (a sweep that
  /// measures that loop broken at its output: the position-sweep scenario).
  double inject_n = 0, inject_e = 0;
  /// Completed by Autopilot::Update with the position loop on: its outputs (m/s^2, NED) before the
  /// injection.
  double ctl_n = NAN, ctl_e = NAN;
};

/// Attitude and position control with the gyro in the loop (Figures 4.1, 4.4, 4.10).
class Autopilot {
 public:
  Autopilot(const ControlGains& gains, const GyroPlantParams& gyro, GyroMode mode);
  /// One 20 ms step; returns the gyro inputs (ua, ue, ur; uth is left to the pilot, as in the
  /// thesis's position-hold flights). `refs` is completed with the attitude references used.
  GyroInputs Update(const AutopilotInputs& in, AutopilotRefs* refs, double dt);
  /// Bumpless switch-in: the outputs start from the inputs the pilot was giving and blend into
  /// the controllers' own over `blend_time` (an exponential fade of the difference). Table 4.1's
  /// integral gains are too small for the usual integrator preset: a reference step at the
  /// switch would sit in the integrator for minutes.
  void Engage(const GyroInputs& manual, const AutopilotInputs& in, const AutopilotRefs& refs);
  double blend_time = 0.5;                            ///< s
  double max_tilt = 15.0 * std::numbers::pi / 180.0;  ///< limit of the position loop's attitude references

 private:
  GyroPlantParams gp_;
  GyroMode mode_;
  Pid roll_, pitch_, heading_, x_, y_;
  double prev_phi_ref_ = NAN, prev_theta_ref_ = NAN, prev_psi_ref_ = NAN;
  double phi_ref_rate_ = 0, theta_ref_rate_ = 0, psi_ref_rate_ = 0;  ///< the references' filtered rates
  GyroInputs blend_{0, 0, 0, 0};  ///< manual minus automatic at the switch, fading
  bool blend_pending_ = false;
  GyroInputs pending_manual_;
};

/// s: the first-order filter on the attitude references' differenced rate (Autopilot::Update), the PIDs'
/// own derivative filter (PidLimits::d_filter_tau).
inline constexpr double kReferenceRateTau = 0.04;

/// One attitude loop of the autopilot.
enum class AttitudeLoop { kRoll, kPitch, kHeading };
/// "roll", "pitch", "heading" (also "yaw"); throws crossid::Error otherwise.
AttitudeLoop ParseAttitudeLoop(const std::string& name);
const char* AttitudeLoopName(AttitudeLoop loop);

/// The identified rate model one autopilot loop closes around: gyro.cruise.<axis>_rate, or
/// gyro.hover.yaw_rate for the heading in hover mode. Throws crossid::Error for hover roll or
/// pitch (the gyro holds those angles: the autopilot closes no loop there).
const FirstOrderRate<>& LoopRateModel(const GyroPlantParams& plant, GyroMode mode, AttitudeLoop loop);

/// What one autopilot loop's PID sees of the plant per unit of its output, at w rad/s: the sampled
/// angle and rate (the gyro gain's sign folded in, so that positive gains are negative feedback;
/// the model's delay as e^-jw delay).
struct AttitudePlantResponse {
  std::complex<double> angle, rate;
};

/// A rate model with the angle its integral, discretised exactly for an input held over each step
/// of the loop (zero-order hold), once; At(w) its response at w rad/s.
class AttitudePlant {
 public:
  AttitudePlant(const FirstOrderRate<>& rate, double loop_rate_hz);
  AttitudePlantResponse At(double w) const;
  double interval() const { return T_; }

 private:
  FirstOrderRate<> rate_;
  double T_;
  Eigen::Matrix2d phi_;
  Eigen::Vector2d gamma_;
};

/// The broken-loop response L(e^jwT) of one autopilot loop, cut at the plant's input (w in rad/s,
/// T = 1 / loop_rate_hz), as the simulator flies it: the identified rate model (gyro.cruise.*_rate,
/// or gyro.hover.yaw_rate for the heading in hover mode) with the angle its integral, discretised
/// exactly for an input held over each step, its angle and rate sampled; the PID of
/// Autopilot::Update on them (4.21-4.23: kp on the error, kd on the measured rate, the integral
/// summed each step, ki T / (1 - z^-1)) with the sign of the gyro's gain; the model's delay as
/// e^-jw delay. L = 1 at the crossover, -1 the loop's instability. Linear: the output limits and
/// the anti-windup are not in it. Throws crossid::Error for hover roll or pitch: there the
/// gyro holds the angles and the autopilot closes no loop (it applies the references through the
/// closed loop's static gain).
std::complex<double> BrokenLoopResponse(const ControlGains& gains, const GyroPlantParams& plant,
                                        GyroMode mode, AttitudeLoop loop, double loop_rate_hz, double w);

/// Wraps an angle into (-pi, pi].
inline double WrapPi(double a) { return std::remainder(a, 2 * std::numbers::pi); }

}  // namespace crossid
