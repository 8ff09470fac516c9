// A loop the tune designs, as the design sees it: one plant sample, and a controller linear in its
// gains (a PID's kp, kd, ki; any filter fixed), so that every response the targets speak of is a
// sum of the gains times fixed responses computed once (issue 30). At w rad/s:
//
//   L(w) = sum_i g_i L_i(w)            the broken loop, cut at the plant's input (L = -1: unstable)
//   T(w) = sum_i g_i R_i(w) / (1 + L)  the reference to the output
//   D(w) = P(w) / (1 + L)              a disturbance added at the plant's input, to the output
//   S(w) = 1 / (1 + L)                 the sensitivity; its peak Ms bounds both margins
//   KS(w) = (L / P) / (1 + L)          the measured output's noise to the command (actuator use)
//
// Margins come from frequency/margins.h's BrokenLoopMargins on a logarithmic grid, the one `crossid
// margins` applies to a flight, so that a predicted and a measured margin are the same computation;
// time responses are the inverse DFT of T and D on the unit circle (exact for the discrete loop).
#pragma once

#include <complex>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "frequency/margins.h"
#include "frequency/step_response.h"

namespace crossid {

/// The responses of one plant sample per unit of each gain at one frequency.
struct LoopBasisPoint {
  std::vector<std::complex<double>> L, R;  ///< per gain
  std::complex<double> P;
  /// Per gain, the controller's own part from the signal that gain reads (1 for kp and for kd on a
  /// measured rate, the sum T / (1 - z^-1) for ki): the path that signal's noise takes to the command.
  std::vector<std::complex<double>> C;
};

/// The sensors a loop's gains read, for the command's noise: `of_gain[i]` the sensor gain i reads
/// (gains on one sensor add coherently), `rms[j]` that sensor's white noise.
struct LoopSensors {
  std::vector<int> of_gain;
  std::vector<double> rms;
  std::vector<std::string> names;
};

/// One plant sample of a loop: its responses at any frequency, and on the two grids the design uses.
class LoopSample {
 public:
  using At = std::function<LoopBasisPoint(double w)>;
  /// `at` gives the responses at w rad/s; `interval` is the loop's period (s); `gains` how many.
  /// `span_s` is how long the time responses must run (the loop's slowest settling, at most): they are
  /// computed on kCirclePoints samples at the loop's interval or a multiple of it.
  LoopSample(std::string name, At at, double interval, int gains, double f_low_hz, LoopSensors sensors = {},
             double span_s = 10);
  const LoopSensors& sensors() const { return sensors_; }
  const std::string& name() const { return name_; }
  double interval() const { return h_; }
  int gains() const { return n_; }
  LoopBasisPoint at(double w) const { return at_(w); }
  /// The logarithmic grid (f_low to the Nyquist frequency) and the unit circle's (N points).
  const std::vector<double>& shape_hz() const { return shape_hz_; }
  const std::vector<LoopBasisPoint>& shape() const { return shape_; }
  const std::vector<LoopBasisPoint>& circle() const;  ///< computed on first use
  double time_step() const { return time_step_; }     ///< the time responses' sample interval
  static constexpr int kCirclePoints = 512;

 private:
  std::string name_;
  At at_;
  LoopSensors sensors_;
  double h_, time_step_;
  int n_;
  std::vector<double> shape_hz_;
  std::vector<LoopBasisPoint> shape_;
  mutable std::vector<LoopBasisPoint> circle_;
};

/// What a controller's gains give on one plant sample.
struct LoopFigures {
  LoopMargins margins;
  bool stable = false;              ///< by the margins (Nyquist for these open-loop-stable plants)
  double max_sensitivity_db = NAN;  ///< 20 log10 max |S|
  double sensitivity_peak_hz = NAN;
  double max_complementary_db = NAN;      ///< 20 log10 max |T|, the closed loop's resonance peak
  double disturbance_bandwidth_hz = NAN;  ///< where |S| first rises through -3 dB (ADS-33's DRB)
  double noise_gain_db = NAN;             ///< max |KS| above the crossover
  /// The command's rms from the sensors' white noise, sum_j rms_j^2 (2 / fs) int_0^fN |S C_j|^2 df.
  double command_noise_rms = NAN;
  bool with_time = false;
  StepResponse step;                    ///< reference step (output per unit reference)
  double disturbance_peak = NAN;        ///< output's peak per unit step disturbance at the plant input
  double disturbance_recovery_s = NAN;  ///< until it stays within 10 % of that peak of its final value
};

/// The broken loop on the sample's logarithmic grid.
FrequencyResponseEstimate BrokenLoopOn(const LoopSample& s, const std::vector<double>& gains);
/// The closed loop T, the sensitivity S and the disturbance response D on the logarithmic grid.
struct ClosedLoopCurves {
  std::vector<double> freq_hz;
  std::vector<std::complex<double>> L, T, S, D;
};
ClosedLoopCurves ClosedLoopOn(const LoopSample& s, const std::vector<double>& gains);

/// The figures; the time responses (a few times dearer) only with `with_time`.
LoopFigures FiguresOf(const LoopSample& s, const std::vector<double>& gains, bool with_time);

/// The reference step and the disturbance step responses, `seconds` long (at most the circle's span),
/// sampled every time_step(): the discrete loop's inverse DFT (band-limited to 1 / (2 time_step())
/// where that is a multiple of the interval; the loops' closed-loop content lies far below it).
struct LoopTimeResponses {
  std::vector<double> t, step, disturbance;
};
LoopTimeResponses TimeResponses(const LoopSample& s, const std::vector<double>& gains, double seconds);

}  // namespace crossid
