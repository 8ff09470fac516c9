// What the residuals of an identified model say, judged against the noise the data holds
// (docs/validation.md, "Verdicts that know the noise").
//
// The residual e = y - yhat of an output-error model is the sensor noise plus whatever the model
// misses. The noise is modelled as an autoregressive process (its colour: a vibrating
// accelerometer, a filtered gyro); the part the model misses of the input's effect is found by
// regressing the residual on a Laguerre basis of past inputs (any stable linear error of the
// model, over its own time scale), the test made on the prewhitened series so that its
// confidence holds for coloured noise too (Ljung, System Identification, 2nd ed., 16.6). What is
// left is the noise no model of this input could explain: it gives the fit the data allows.
#pragma once

#include <span>
#include <string>
#include <vector>

namespace crossid {

/// e[k] + a1 e[k-1] + ... + an e[k-n] = w[k], w white: the residual's colour. Order by BIC.
struct NoiseModel {
  std::vector<double> a;           ///< a1..an; empty: white
  double variance = 0;             ///< of e
  double innovation_variance = 0;  ///< of w
  int order() const { return static_cast<int>(a.size()); }
  /// How much the colour inflates the variance of a slowly varying estimate: the noise's
  /// power at zero frequency over a white noise's of the same variance,
  /// innovation_variance / (variance A(1)^2).
  double LowFrequencyGain() const;
};

/// Fits the noise model to the residual segments (each from its own start), by Levinson-Durbin on
/// their pooled autocovariance (a stable A(q) always), the order 0..max_order with the least BIC.
NoiseModel FitNoiseModel(const std::vector<const std::vector<double>*>& residuals, int max_order = 20);

/// One experiment's measurement, model output and input.
struct ResidualSegment {
  std::span<const double> y;
  std::span<const double> yhat;
  std::span<const double> u;
};

struct ResidualTestOptions {
  int lags = 25;               ///< correlations shown and the whiteness test's lags
  double confidence = 0.99;    ///< of every test: 1 - the chance that a true model fails it
  double max_model_error = 5;  ///< percent of the output's spread: a smaller input-explained
                               ///< error is not a failure even when significant
  double h = 0.02;             ///< sample interval, s
  double time_scale_s = 0;     ///< the model's slowest time constant (the basis's pole); 0: 2 samples
  double delay_s = 0;          ///< the model's delay (the basis starts two samples before it, at
                               ///< lag 1 at the earliest)
  int max_noise_order = 20;
  /// The residual is likely white (a fit's own, which the fit has just minimised): on a long record
  /// the dependence pass is then run beside the autocovariance, as for a white residual, and kept
  /// when it is (the same sums in about half the time; a coloured one pays a wasted pass on the
  /// other core, which validate's residuals of another flight would mostly do).
  bool likely_white = false;
  bool IsValid(std::string* why) const;
};

/// MATLAB resid's correlations and the noise-aware tests of the verdict.
struct ResidualAnalysis {
  int lags = 25;
  double confidence = 0.99;
  double band = 0;                ///< z / sqrt(N), z the two-sided normal quantile of `confidence`
  std::vector<double> autocorr;   ///< of e, lags 0..L, autocorr[0] = 1
  std::vector<double> crosscorr;  ///< lags -L..L: corr(eps(t), v(t - k)), the prewhitened residual
                                  ///< and input; k > 0 is a past input
  int auto_outside = 0;           ///< lags 1..L outside the band
  int cross_past_outside = 0;     ///< lags 0..L
  int cross_future_outside = 0;   ///< lags -L..-1 (the input reacting to the residual: feedback)
  int cross_peak_lag = 0;
  /// How much the input reacts to earlier residuals: 100 sqrt(sum c^2) over the negative lags
  /// outside the band, % of the (prewhitened) input's spread they explain.
  double feedback_percent = 0;
  /// Feedback is said when the input reacts to earlier residuals at more than one lag (or at one
  /// far outside the band) *and* by more than kFeedbackBar % of its spread: with a million samples a
  /// trace is significant and explains nothing.
  bool feedback = false;
  static constexpr double kFeedbackBar = 5;

  /// Whiteness: Ljung-Box Q of lags 1..L against chi^2(L) at `confidence`.
  double whiteness_q = 0, whiteness_p = 1;
  bool white = true;
  NoiseModel noise;  ///< the residual's colour

  /// Dependence on the input: the prewhitened residual regressed on a Laguerre basis of the
  /// prewhitened input (`basis` functions, pole `basis_pole`), an F test at `confidence`.
  int basis = 0;
  double basis_pole = 0;
  double dependence_f = 0, dependence_p = 1;
  bool dependence_significant = false;
  /// The input-explained part of the residual (the model's own error, estimated on the raw
  /// series), and the noise that is left.
  double model_error_std = 0;      ///< rms, output units
  double model_error_percent = 0;  ///< of the output's spread (rms of y - mean)
  double noise_std = 0;            ///< what no model of this input could explain
  double output_std = 0;
  double fit = 0;             ///< NRMSE fit of yhat, percent
  double attainable_fit = 0;  ///< the fit of a model whose only error is that noise
  double max_model_error = 5;
  /// The verdict's test: no significant dependence, or one below max_model_error.
  bool independent = true;

  std::string reading;  ///< what the tests say, in plain words

  /// The one-line reason of a model whose residuals are not independent (identify's and
  /// validate's): the p value at the confidence, the model's error against its bar, the fit
  /// against the attainable one.
  std::string DependenceReason() const;
};

/// The analysis of one model's residuals over its experiments (pooled). Throws crossid::Error for
/// segments of different lengths or fewer than 4 (basis + noise order) samples.
ResidualAnalysis AnalyseResiduals(const std::vector<ResidualSegment>& segments, const ResidualTestOptions& o);

/// The analysis of a residual alone against an input (the output taken as the residual itself).
ResidualAnalysis AnalyseResiduals(std::span<const double> residual, std::span<const double> input,
                                  int lags = 25, double confidence = 0.99);

/// The two-sided standard normal quantile of `confidence` (2.5758 for 0.99).
double NormalQuantile(double confidence);

}  // namespace crossid
