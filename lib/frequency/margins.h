// What a measured frequency response says about the loop and the vehicle: ADS-33's bandwidth and
// phase delay of an attitude response, and the stability margins of a broken-loop response (as
// MATLAB's allmargin lists them), each over the band where the response is coherent.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "controller/loop.h"
#include "frequency/response.h"
#include "model/models.h"

namespace crossid {

/// ADS-33E-PRF's bandwidth and phase delay of an attitude response (Tischler and Remple, chapter
/// 13): from the response's magnitude and unwrapped phase over the frequencies where its coherence
/// reaches `min_coherence` and the input excites it (FrequencyResponseEstimate::Excited; linear in log
/// frequency between them):
///   f180: the phase crosses -180 deg; bandwidth_phase: it crosses -135 deg; bandwidth_gain: the
///   magnitude is 6 dB above its value at f180 (a 6 dB gain margin); the bandwidth is the smaller
///   of the two (ADS-33's rate-response types; attitude-command types use bandwidth_phase);
///   phase_delay = -(phase(2 f180) + 180 deg) / (2 pi 2 f180) in seconds, with the phase in rad.
/// A rate response (p over its stick) is first integrated (divided by j w) into the attitude
/// response. A figure whose crossing lies outside the coherent band is NaN, and `note` says which.
struct HandlingQualities {
  double f180_hz = NAN, bandwidth_phase_hz = NAN, bandwidth_gain_hz = NAN, bandwidth_hz = NAN;
  double phase_delay_s = NAN;
  bool gain_limited = false;  ///< the bandwidth is the gain one
  std::string note;
};
HandlingQualities AttitudeBandwidth(const FrequencyResponseEstimate& response, bool rate_response,
                                    double min_coherence = 0.6);

/// Stability margins of a broken-loop response L (the loop cut at one point, L = -1 its
/// instability), over the frequencies where its coherence reaches `min_coherence` (linear in log
/// frequency between them), as MATLAB's allmargin lists them:
///   crossover: where |L| falls through 1 (0 dB); the phase margin there is 180 deg + angle L (the
///   smallest over the crossovers when there are several), the delay margin PM / (360 f_c);
///   phase crossovers: where angle L passes -180 deg (mod 360); the gain margin at each is -|L| dB,
///   positive above the crossover (how much more gain the loop takes), negative below it (how much
///   less: a conditionally stable loop). `gain_margin_db` is the smallest positive one, above the
///   crossover; `lower_gain_margin_db` the one nearest below it, when there is one.
/// Each margin's random error comes from the response's (eps: +-20 log10(1 + eps) dB and
/// +-eps rad at that frequency). A figure the band does not reach is NaN, and `note` says which.
struct LoopMargins {
  double crossover_hz = NAN, crossover_error_hz = NAN;  ///< the error: |L|'s in dB over its slope there
  double phase_margin_deg = NAN, phase_margin_error_deg = NAN, delay_margin_s = NAN;
  double f180_hz = NAN, gain_margin_db = NAN, gain_margin_error_db = NAN;
  double lower_f180_hz = NAN, lower_gain_margin_db = NAN;
  std::vector<double> crossovers_hz, phase_crossovers_hz;
  std::string note;
};
LoopMargins BrokenLoopMargins(const FrequencyResponseEstimate& loop, double min_coherence = 0.6);

/// The broken loop from the closed loop's response T = reference -> output of a unity-feedback
/// loop (the error e = r - y drives the controller): L = T / (1 - T), its coherence and random
/// error T's (the error's response to the reference, 1 - T, shares T's spectra).
FrequencyResponseEstimate BrokenLoopFromClosedLoop(const FrequencyResponseEstimate& closed);

/// The loop a plant model and a known controller make, broken at the plant's input: L = -C_y G with
/// G the plant as the closed-loop fit simulates it (discrete at the controller's interval, the command
/// held: DiscreteFrequencyResponse) and C_y the controller's response from the measured output to its
/// command (LinearLoopController::FromOutput, whose sign carries the feedback's). What `crossid margins`
/// measures from an injection at the plant's input, predicted; on `freq_hz`, coherence 1, no random
/// error.
FrequencyResponseEstimate PredictedBrokenLoop(const ProcessModel& plant,
                                              const LinearLoopController& controller,
                                              const std::vector<double>& freq_hz);

}  // namespace crossid
