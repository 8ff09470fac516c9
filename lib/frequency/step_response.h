// The step response of a loop estimated from a flight, as Betaflight's PID-Analyzer and
// PIDtoolbox do it (regularised deconvolution of windows, averaged): the record is cut into
// overlapping windows; in each, the impulse response h of the response's length is deconvolved
// from input and output by Tikhonov-regularised least squares (the finite-impulse-response
// Wiener-Hopf equations, (R + lambda mean(diag R) I) h = r, with the input before the window where
// the record has it: no window edges, no taper's smearing), integrated into a step response, and
// the windows where the input moves are averaged, with the 95 % confidence band of that mean. The
// figures of the mean response: final value, delay (50 %), rise time (10 to 90 %), overshoot and
// 2 % settling time.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace crossid {

struct StepOptions {
  double window_s = 2;           ///< each deconvolution window
  double overlap = 0.5;          ///< fraction, 0 <= f < 1
  double length_s = 0.5;         ///< the step response's length (at most half the window)
  double regularisation = 0.01;  ///< lambda, of the window's mean lagged input power
  /// EstimateStepResponse: lambda chosen from the data instead (RegularisationFromData; `crossid step`
  /// without --regularisation).
  bool regularisation_from_data = false;
  /// Only the windows whose mean of `band_signal` (a record as long as the input, e.g. the throttle;
  /// viewed, not owned) lies in [band_lo, band_hi): PIDtoolbox's step response by throttle band.
  /// Empty: every window.
  std::span<const double> band_signal;
  double band_lo = 0, band_hi = 0;
  double min_activity = 0.25;  ///< windows whose input RMS is below this fraction of the median are left out
  /// The response's samples at most: a longer one (a high-rate log) is estimated on the record
  /// decimated by D = ceil(length / max_taps) (both signals low-passed, zero phase, 4th-order
  /// Butterworth at 0.8 of the new Nyquist frequency, then every D-th sample). A thousand taps of
  /// an input with no content above a few hertz leave the regularisation to shape the answer (at
  /// 2 kHz the final value came out 22 % low, with a false overshoot) and cost len^2 per window.
  std::size_t max_taps = 250;
  /// Why not (in the options' terms) when they cannot be used at `sample_rate_hz`.
  bool IsValid(double sample_rate_hz, std::string* why) const;
};

struct StepResponse {
  std::vector<double> t;       ///< s, from 0, at the record's rate over `decimation`
  std::vector<double> mean;    ///< the windows' mean step response
  std::vector<double> lo, hi;  ///< its 95 % confidence band (1.96 standard errors)
  std::size_t windows_used = 0, windows_total = 0;
  std::size_t decimation = 1;    ///< D: the response is sampled at the record's rate / D
  double final_value = 0;        ///< the mean over the last fifth of the response
  double delay_s = 0;            ///< first reaching 50 % of the final value
  double t10_s = 0, t90_s = 0;   ///< first reaching 10 % and 90 %
  double rise_time_s = 0;        ///< t90 - t10
  double overshoot_percent = 0;  ///< (peak - final) / |final|, 0 when it never exceeds it
  double settling_time_s = 0;    ///< after which it stays within 2 % of the final value
  /// The same estimate with the input as its own output: the step a perfect loop would show with
  /// these settings on this input (issue 31: the regularisation and the input's band shape the
  /// figures too). A measured rise within 1.5 times this one is noted: the loop may be faster than
  /// the settings resolve. NaN where it has no rise.
  double reference_rise_s = 0, reference_overshoot_percent = 0;
  double regularisation = 0;  ///< the lambda used
  bool regularisation_from_data = false;
  std::string note;  ///< figures that could not be found, and why
  /// Why the response is not determined by the data (empty: it is): too few windows where the input
  /// moves for a confidence band (3), or a final value within its own 95 % band's half of it (the
  /// input does not lift the response above the noise). `note` names a figure the data cannot
  /// support: a rise time under two samples (then NaN), an overshoot within the band.
  std::vector<std::string> reasons;
  bool IsUsable() const { return reasons.empty(); }
};

/// Throws crossid::Error for records of unequal length, non-finite samples, a record shorter than
/// one window, or no window with input activity. A response the data do not determine is returned
/// with its `reasons` (StepResponse::IsUsable).
StepResponse EstimateStepResponse(std::span<const double> input, std::span<const double> output,
                                  double sample_rate_hz, const StepOptions& options);

/// The figures of a step response computed elsewhere (a model's: crossid tune), sampled at
/// `sample_rate_hz` from t = 0: final value (the mean of its last fifth), delay, rise, overshoot and
/// settling as EstimateStepResponse gives them of its mean; the band is the response itself.
StepResponse CharacteriseStep(std::vector<double> response, double sample_rate_hz);

/// EstimateStepResponse without the perfect loop's reference (its figures left 0).
/// The regularisation the data call for (issue 31: the figures came from the regulariser, lowering
/// it moved an overshoot from 11 % to 32 %): two-fold cross-validation over the active windows, each
/// half's mean impulse response predicting the other half's outputs, over lambda = 1e-4, 3e-4, ...,
/// 0.3; the lambda that predicts best. The noise decides, as in Wiener's deconvolution, without
/// assuming the noise white. `options.regularisation` when a half has no active window.
double RegularisationFromData(std::span<const double> input, std::span<const double> output,
                              double sample_rate_hz, const StepOptions& options);

StepResponse EstimateStepResponseAlone(std::span<const double> input, std::span<const double> output,
                                       double sample_rate_hz, const StepOptions& options);

}  // namespace crossid
