// Betaflight 4.2's rate controller as a model (issue 29): the PID of src/main/flight/pid.c of the
// 4.2 releases, with the scalings, filters and attenuations that shape its logged terms, read from a
// blackbox log's header, and its replay on a log's own setpoint and gyro.
//
// Per PID loop (f_pid = 1e6 / (looptime * pid_process_denom), e.g. 4 kHz), per axis, in deg/s:
//   e   = setpoint - gyro                               (gyro: gyroADCf, after the gyro filters)
//   P   = 0.032029 P8 * e * tpa
//   I  += 0.244381 I8 * dT * e * relax + agGain * e * relax, limited to +-iterm_limit, held at 0 at
//         the throttle's bottom until airmode is activated (core.c)
//   D   = 0.000529 D8 * -(g_D[k] - g_D[k-1]) / dT * tpa * dmin,  g_D = lowpass2(lowpass1(gyro))
//   F   = 0.013754 (F / 100) * d(setpoint)/dt
// with tpa = 1 - tpa_rate/100 * (throttle - tpa_breakpoint) / (2000 - tpa_breakpoint) above the
// breakpoint (integer percent, as rc.c computes it), the iterm relax factor max(0, 1 - |sp -
// PT1(sp)| / 40) on roll and pitch (iterm_relax_type SETPOINT), anti-gravity's gain from the
// throttle's high-pass (15 Hz PT1), the D-term lowpass 1 dynamic with the mixer throttle
// (dterm_lowpass_dyn_hz, curve expo 5, updated every 5 ms in 1 % steps) and the d_min boost (an
// 80 Hz biquad of the D input and the setpoint's change, through a 10 Hz PT1). Filters are
// Betaflight's: PT1 k = dT / (RC + dT), RC = 1 / (2 pi f); biquad lowpass Q = 1/sqrt(2).
//
// What a log at 250-1000 Hz cannot give, and the replay therefore approximates: the loops between
// two logged frames (setpoint, gyro and throttle are interpolated linearly across them), the RX's
// raw throttle TPA reads (the logged rcCommand, after RC smoothing, stands for it), and the
// feed-forward's RC-frame interpolation, averaging, boost and spike limit (F is the logged
// setpoint's derivative through the RC smoothing's derivative cutoff). Not modelled: the D-term
// notch and RPM filter, absolute control, launch control, crash recovery, yaw spin recovery, the
// level modes (the replay takes the logged setpoint, which is after them), integrated yaw.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "controller/loop.h"

namespace crossid {

/// The header numbers the model reads (blackbox_decode's names), with the 4.2 defaults where a
/// header does not carry the setting (iterm_limit, dyn_lpf_dterm_curve_expo, the RC smoothing's
/// derivative cutoff when it reads 0).
struct BetaflightRateConfig {
  std::string firmware;  ///< "Betaflight 4.2.9 (e097f4ab7) STM32F7X2"
  double pid_hz = 0;     ///< 1e6 / (looptime * pid_process_denom)
  int P[3] = {}, I[3] = {}, D[3] = {}, F[3] = {}, d_min[3] = {};
  int tpa_rate = 0, tpa_breakpoint = 2000;
  int dterm_filter_type = 0, dterm_lowpass_hz = 0, dterm_dyn_min_hz = 0, dterm_dyn_max_hz = 0;
  int dterm_filter2_type = 0, dterm_lowpass2_hz = 0, dterm_notch_hz = 0, yaw_lowpass_hz = 0;
  int dyn_curve_expo = 5;  ///< not in the 4.2 header: its default
  int d_min_gain = 0, d_min_advance = 0;
  int iterm_relax = 0, iterm_relax_type = 0, iterm_relax_cutoff = 15, iterm_limit = 400;
  int anti_gravity_mode = 0, anti_gravity_gain = 1000;
  bool anti_gravity = false;           ///< FEATURE_ANTI_GRAVITY in `features`
  bool airmode = false;                ///< FEATURE_AIRMODE: the integral runs at low throttle once activated
  int airmode_activate_throttle = 25;  ///< percent
  double derivative_hz = 0;            ///< the RC smoothing's active derivative cutoff (F's filter), 0: none
  bool interpolated_ff = false;        ///< ff_interpolate_sp > 0: F from RC frames (approximated here)
  int ff_transition = 0;               ///< feedforward_transition: F scaled by the stick's deflection
  int deadband = 0, yaw_deadband = 0;  ///< the sticks' deadbands (the deflection's divider)
};

/// Reads the configuration from a blackbox log's header lines (name, value). Throws crossid::Error
/// naming `source` and the header for a log that is not Betaflight 4.2 ("modelled for Betaflight
/// 4.2; this log is ...") or lacks a number the model needs.
BetaflightRateConfig BetaflightRateConfigFromHeaders(
    const std::vector<std::pair<std::string, std::string>>& headers, const std::string& source);

/// One axis of a log, frame by frame (the logged rows, in firmware units).
struct BetaflightAxisSignals {
  std::vector<double> time_us;   ///< frame time
  std::vector<double> setpoint;  ///< setpoint[axis], deg/s
  std::vector<double> gyro;      ///< gyroADC[axis], deg/s
  std::vector<double> throttle;  ///< rcCommand[3], 1000-2000 (TPA's throttle)
  std::vector<double>
      mixer;  ///< setpoint[3] / 1000, the mixer's throttle 0-1 (dynamic lowpass, anti-gravity)
  std::vector<double> stick;  ///< rcCommand[axis], -500..500 (feedforward_transition); may be empty
};

/// The four terms at each logged frame, as the firmware logs them (float to int32, truncated).
struct BetaflightTerms {
  std::vector<double> P, I, D, F;
};

/// Runs the controller of `axis` (0 roll, 1 pitch, 2 yaw) at the PID rate over the log's frames and
/// returns its terms at each frame. The integral starts from the logged I (`logged_i`, may be empty:
/// 0); with `integral_from_log` it restarts from the logged I at every frame, so that I is predicted
/// one frame ahead (free-running, the log's rounding of setpoint and gyro to 1 deg/s integrates to
/// a drift: a bias of 0.03 deg/s is 0.8 counts a second at I8 = 90). A gap of more than four frame
/// intervals (logging paused, frames lost) restarts the filters and the integral at the next frame.
BetaflightTerms ReplayBetaflightRate(const BetaflightRateConfig& config, int axis,
                                     const BetaflightAxisSignals& s, const std::vector<double>& logged_i,
                                     bool integral_from_log = false);

/// I's per-frame bound one frame ahead: the seed's truncation (half a count each way, the middle
/// taken), the frame's truncation (a count) and the integral of the logged rounding over the loops of
/// a frame (half a deg/s of error for Ki dT each loop): 1.5 + 0.5 Ki loops / f_pid.
double BetaflightIBound(const BetaflightRateConfig& config, int axis, double loops_per_frame);

/// How a replayed term agrees with the logged one over the frames `use` marks (all when empty).
struct TermAgreement {
  std::size_t frames = 0;
  double rms_logged = 0, rms_error = 0;  ///< firmware units
  double correlation = 0;
  double bound = 0;         ///< the per-frame bound judged against (0: none)
  double within_bound = 0;  ///< the share of frames within it
  double max_error = 0;
};
TermAgreement CompareTerm(const std::vector<double>& replayed, const std::vector<double>& logged,
                          double bound, const std::vector<bool>& use = {});

/// P's per-frame bound at tpa 1: the logged setpoint and gyro are each rounded to 1 deg/s (half a
/// degree each way) and the term truncated to a count: 1 + Kp.
double BetaflightPBound(const BetaflightRateConfig& config, int axis);

/// The axis's PID as the closed-loop fit takes it (controller/loop.h), at the PID rate, inputs in rad/s
/// and its output the PID sum / 1000 (the import's ctl_roll ...): P, I, D through the D-term lowpasses and
/// F through the RC smoothing's derivative filter, each as the replay computes them, with what is not
/// linear held at an operating point: TPA and the dynamic lowpass's cutoff at the throttles given
/// (`mixer_throttle` 0..1 as setpoint[3] / 1000, `rc_throttle` 1000..2000), d_min at its base, and no
/// iterm relax, anti-gravity, integral limit or feedforward_transition. The integral's value is the
/// one free initial state (in PID sum / 1000).
LinearLoopController BetaflightRateLoop(const BetaflightRateConfig& config, int axis, double mixer_throttle,
                                        double rc_throttle);

/// The header lines BetaflightRateConfigFromHeaders reads (besides "Firmware revision"): what crossid
/// import keeps of a blackbox log as `bf_NAME: value`.
const std::vector<std::string>& BetaflightRateHeaderNames();
/// Those header lines back from a crossid log's metadata (`bf_NAME`, and `firmware` as "Firmware
/// revision"), for BetaflightRateConfigFromHeaders.
std::vector<std::pair<std::string, std::string>> BetaflightHeadersOfMetadata(
    const std::vector<std::pair<std::string, std::string>>& metadata);

}  // namespace crossid
