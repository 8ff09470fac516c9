// The models fitted in the frequency domain, as CIFER's NAVFIT does it (Tischler and Remple,
// Aircraft and Rotorcraft System Identification, chapter 11): the composite frequency response of
// the flights (frequency/response.h) against the model's own H(jw) (model/models.h),
// with CIFER's cost
//   J = 20/n sum_k W_k [ (|H_k| - |T_k|)^2 (dB) + 0.01745 (angle H_k - angle T_k)^2 (deg) ],
//   W_k = [1.58 (1 - exp(-gamma_k^2))]^2,
// over the n frequencies of the band where the coherence gamma^2 >= 0.6 (J <= 100 acceptable,
// <= 50 excellent), minimised by Ceres. The Cramer-Rao bound of each parameter and its
// insensitivity (the bound with the others held) come from the weighted residuals' Jacobian and
// the fit's own residual, the band counted as 20 independent points per decade (CIFER's spacing;
// the composite's denser points share their spectra).
#pragma once

#include <complex>
#include <span>
#include <string>
#include <vector>

#include "fit/estimator.h"
#include "frequency/response.h"
#include "model/models.h"

namespace crossid {

struct FrequencyFitOptions {
  /// The response's windows and frequency points. Without a time_scale of its own, the fit gives
  /// it the start model's (ResponseTimeScale), so that no window too short to resolve the model's
  /// response at a frequency is used there.
  CompositeOptions composite;
  double min_coherence = 0.6;  ///< CIFER's band: gamma^2 at least this
  double f_min_hz = 0;         ///< 0: the response's lowest frequency
  double f_max_hz = 0;         ///< 0: the response's highest (composite.f_max_hz)
  double tau_min_s = 0;        ///< 0: a twentieth of a sample (as the time-domain fit)
  double tau_max_s = 20;
  double max_delay_s = 0.5;
  int max_iterations = 200;
  /// Closed-loop flights: each experiment's reference (the setpoint, or an injected sweep: an
  /// excitation the loop's noise does not reach), as long as its input; the response is then the
  /// plant's from the reference, (reference -> output) / (reference -> input) (ClosedLoopResponse),
  /// free of the feedback's bias. Empty: the plain input -> output response.
  std::vector<Samples> references;
  /// The verdict's bars: CIFER's cost J (<= 100 acceptable, <= 50 excellent), and each fitted
  /// parameter's Cramer-Rao bound against its value (the time-domain fit's max_relative_std).
  double max_cost = 100;
  double max_relative_std = 0.2;
  /// Besides `start`, the fit is begun from the best `grid_starts` points of a coarse grid over the
  /// band's time scales (each time constant log-spaced from a third of 1/(2 pi f_max) to three times
  /// 1/(2 pi f_min), the delay in steps of a quarter period of f_max, a damping ratio at 0.3, 0.7
  /// and 1.5, the gain solved for each point), each distinct grid point ranked by its CIFER cost;
  /// the lowest J of all the fits is kept (a start in the wrong phase wrap or pole order converges
  /// to a local minimum). 0: `start` only.
  int grid_starts = 3;
  bool IsValid(std::string* why) const;
};

/// How fast a model's response changes at f Hz: |d ln H / d omega|, s (its group delay and the
/// slope of its log magnitude together), from its continuous response by a central difference
/// over 0.1 % of f. A first-order lag's is tau / sqrt(1 + (omega tau)^2), a delay's the delay.
double ResponseTimeScale(const ProcessModel& m, double f_hz);

/// One parameter: its value, Cramer-Rao bound and insensitivity as CIFER computes them (from the
/// cost's own residual variance, the band counted as 20 independent points a decade), both also in
/// percent of the value (CIFER's guidelines: CR <= 20 %, insensitivity <= 10 %); and its standard
/// deviation from the response's random error (what the vehicle file and `model_std` take: the
/// truth within 2 of them in 93-95 % of seeded open- and closed-loop flights, where CIFER's bound
/// covers 45-87 %).
struct FrequencyParameter {
  std::string name;
  double value = 0, cramer_rao = 0, insensitivity = 0;
  double cramer_rao_percent = 0, insensitivity_percent = 0;
  double std = 0, std_percent = 0;
};

/// The model's response as the fit compares it with a flight's. An input held over each sample
/// (ModelStructure's zero_order_hold: a digital command to the servos or the mixer) makes the
/// sampled output's response to the sampled input exactly the discrete one of the model held
/// (DiscreteFrequencyResponse, with the delay as the time-domain fit applies it: half a sample of
/// the hold's lag is not taken for the plant's delay). Otherwise (the default, foh: a pilot's
/// stick, a smooth signal sampled) the continuous H(jw), exact for a band-limited input, which the
/// time-domain fit's linear interpolation approximates.
struct Intersample {
  double interval_s = 0;
  bool zero_order = false;
  std::complex<double> Response(const ProcessModel& m, double w) const;
  /// At each of `w` (rad/s): a discrete response's discretisation done once.
  std::vector<std::complex<double>> Responses(const ProcessModel& m, std::span<const double> w) const;
};

/// One start of the fit: where it came from ("given": the caller's start, e.g. the time-domain
/// estimate; "grid": a point of the coarse grid), its CIFER cost there and where the fit from it ended.
struct FrequencyStart {
  std::string origin;
  std::vector<double> values;  ///< ParameterValues' order
  double start_cost = 0, cost = 0;
  bool converged = false;
};

struct FrequencyFitResult {
  ProcessModel model;
  ProcessModel model_std;  ///< each parameter's Cramer-Rao bound in its own field (NaN: not fitted)
  std::vector<FrequencyParameter> parameters;  ///< the fitted ones, in the model's order (delay last)
  double cost = 0;                             ///< CIFER's J at the optimum
  Intersample hold;                            ///< how the model's response was taken (CiferCost's)
  std::size_t points = 0;                      ///< frequencies in the band
  double band_lo_hz = 0, band_hi_hz = 0;
  FrequencyResponseEstimate response;  ///< the flights' composite response
  std::vector<bool> in_band;           ///< per frequency of `response`
  bool converged = false;
  int iterations = 0;
  std::string report;                  ///< Ceres' BriefReport (the kept start's)
  std::vector<FrequencyStart> starts;  ///< every start tried, the given one first
  std::size_t kept_start = 0;          ///< the start whose fit is the result
  /// Why the fit is not an answer, as FitResult's: a segment that is not one regime (the flights
  /// simulated with the fitted model, JudgeRegimes), not converged, J above options.max_cost, a
  /// parameter the response does not determine (its Cramer-Rao bound, or none). Empty: usable.
  std::vector<FitProblem> problems;
  /// The irregular stretches left in (fit/regime_verdict.h), each naming its log.
  std::vector<FitWarning> warnings;
  /// Each experiment simulated with the fitted model from its estimated initial state (the
  /// time-domain verification, and the regime verdict's residual).
  std::vector<std::vector<double>> simulated;
  bool IsUsable() const { return problems.empty(); }
};

/// Fits `structure`'s model (started from `start`, e.g. the time-domain estimate; its delay held
/// unless structure.estimate_delay; the tied hover model keeps tau2 = tau1; its response times the
/// intersample hold's, structure.zero_order_hold at the flights' interval) to the composite
/// response of `experiments` (their inputs and outputs; all at one sample rate). Throws
/// crossid::Error naming the first experiment when the response has fewer than 5 frequencies with
/// gamma^2 >= min_coherence, or for the yaw model (its second input, p q, has no place in a
/// single-input response).
FrequencyFitResult FitFrequencyDomain(const std::vector<Experiment>& experiments,
                                      const ModelStructure& structure, const ProcessModel& start,
                                      const FrequencyFitOptions& options);

/// CIFER's cost of `model` against `response` over the frequencies where `in_band` (the same
/// definition the fit minimises; the fit takes the flights' intersample behaviour).
double CiferCost(const FrequencyResponseEstimate& response, const std::vector<bool>& in_band,
                 const ProcessModel& model, const Intersample& hold = {});

}  // namespace crossid
