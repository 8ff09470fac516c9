// Frequency responses estimated from flight records (issue 17's first half): the H1 estimate
// H = Gxy / Gxx from Welch-averaged cross and auto spectra, the coherence
// gamma^2 = |Gxy|^2 / (Gxx Gyy), and the normalised random error of |H| (Bendat and Piersol,
// Random Data, eq. 9.90; Tischler and Remple, Aircraft and Rotorcraft System Identification,
// eq. 7.43): eps = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)), n_d the number of independent
// segment averages, the phase's random error eps radians. Several records (several logs or
// segments of a sweep) are averaged together, segment by segment, as CIFER concatenates them.
// The composite response combines several window lengths, each frequency taking every window's
// estimate weighted by its inverse random error squared (CIFER's COMPOSITE).
#pragma once

#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "preprocess/signal.h"

namespace crossid {

/// Parses "hann" or "rect" (also "boxcar"); throws crossid::Error otherwise.
Taper ParseTaper(const std::string& text);

/// One plain Welch estimate: segments of `window` samples, each `overlap` (fraction, 0 <= f < 1)
/// overlapping the last, tapered, their means removed (scipy.signal.csd's defaults with
/// nperseg = window, noverlap = floor(overlap x window)).
struct WelchOptions {
  static constexpr std::size_t kMaxWindow = std::size_t{1} << 26;
  std::size_t window = 256;
  double overlap = 0.5;
  Taper taper = Taper::kHann;
  /// Why not, and the member (`window`, `overlap`), when the options cannot be used.
  bool IsValid(std::string* why, std::string* field = nullptr) const;
};

/// An input / output record pair on one time base (equal lengths).
struct Record {
  std::span<const double> x, y;
};

/// A frequency response estimated from records (H1 with coherence, spectra and random errors); the
/// function FrequencyResponse() is a model's exact response (model/models.h).
struct FrequencyResponseEstimate {
  std::vector<double> freq_hz;
  std::vector<std::complex<double>> h;  ///< H1 = Gxy / Gxx
  std::vector<double> coherence;        ///< |Gxy|^2 / (Gxx Gyy), 0..1
  std::vector<double> gxx, gyy;         ///< one-sided auto spectra, units^2 / Hz
  std::vector<double> random_error;     ///< normalised random error of |H| (fraction)
  std::vector<double> averages;         ///< the independent averages n_d behind each point
  /// Composite only (empty otherwise: every point): whether the input's density at the point, as
  /// the longest window resolves it, is at least a thousandth (30 dB down) of its largest in the band.
  /// Below, the estimate holds a sweep's start-up, a lead's transient or a sidelobe, coherent and not
  /// the response there: such points are reported, not fitted.
  std::vector<bool> excited;
  bool Excited(std::size_t k) const { return excited.empty() || excited[k]; }
  /// Per point, the equivalent noise bandwidth of the windows behind it, Hz (1.5 / T with the Hann
  /// taper, 1 / T without; a composite's the mean of its windows' by their weights): estimates closer
  /// than this share their random error (a fit's standard deviations count them so).
  std::vector<double> bandwidth_hz;
  std::size_t segments = 0;  ///< plain Welch: segments averaged (all records)
  std::size_t window = 0;    ///< plain Welch: the window, samples

  std::vector<double> MagnitudeDb() const;        ///< 20 log10 |H|
  std::vector<double> PhaseDegUnwrapped() const;  ///< angle H in degrees, unwrapped from the lowest frequency
  std::vector<double> RandomErrorDb() const;      ///< 20 log10(1 + eps)
  std::vector<double> RandomErrorDeg() const;     ///< eps in degrees
};

/// The equivalent number of independent averages of `segments` segments of `window` samples,
/// `step` apart, tapered by `taper` (Welch 1967: overlapping tapered segments are correlated;
/// n_d = K / (1 + 2 sum_j (1 - j / K) rho(j step)), rho the squared normalised overlap
/// correlation of the taper).
double EquivalentAverages(std::size_t segments, std::size_t window, std::size_t step, Taper taper);

/// The plain Welch H1 estimate over all records (each must hold at least one window; shorter
/// records are refused). The bins are k fs / window, k = 0 .. window / 2.
FrequencyResponseEstimate WelchFrequencyResponse(const std::vector<Record>& records, double sample_rate_hz,
                                                 const WelchOptions& options);

/// CIFER-style composite: `windows` window lengths, log-spaced from a fifth of the longest
/// record down to 1/16 of that (at least 32 samples; each rounded down to a product of 2, 3 and 5,
/// the fastest lengths to transform), each a Welch estimate with `overlap`,
/// evaluated on `points` log-spaced frequencies from 2 / (longest window) Hz up to `f_max_hz`
/// (0: half the Nyquist frequency); at each frequency every window whose resolution reaches it
/// (f >= 2 bins) contributes its (linearly interpolated) Gxx, Gyy, Gxy weighted by
/// 1 / eps^2, and H, gamma^2 and eps follow from the combined spectra.
///
/// `time_scale` (optional; a fit gives its start model's |d ln H / d omega|, s at f Hz: the group
/// delay and the log magnitude's slope together) leaves out, at each frequency, the windows
/// shorter than `window_time_scales` times it (the longest window is always kept). A Hann
/// window's main lobe is 4 / T Hz wide: across it ln H changes by 8 pi tau / T, 0.25 for T = 100
/// tau (2 dB, or 14 deg). A shorter window averages the response over its lobe, with weights that
/// a sweep's steep band edge makes one-sided (resolution bias), and its many averages would give it
/// the largest weight there: with the default windows the bundled hover flights' 100 ms delay came
/// out 1.7 % short and a 0.37 s yaw pole's gain 0.5 % low.
struct CompositeOptions {
  int windows = 5;
  double overlap = 0.8;
  int points = 200;
  double f_max_hz = 0;
  Taper taper = Taper::kHann;
  std::function<double(double f_hz)> time_scale;
  double window_time_scales = 100;
  bool IsValid(std::string* why, std::string* field = nullptr) const;
};
FrequencyResponseEstimate CompositeFrequencyResponse(const std::vector<Record>& records,
                                                     double sample_rate_hz, const CompositeOptions& options);

/// The plant's response from closed-loop data, with a reference (an excitation the loop's noise
/// does not reach: the setpoint, or the sweep added to it): H = H_ry / H_rx, the responses of the
/// output and of the input to the reference (Tischler and Remple's indirect method; the H1
/// estimate of a loop closed on a noisy measurement is biased towards -1 / controller where the
/// noise dominates). `to_input` holds (reference, input) records, `to_output` (reference, output),
/// from one call of the same estimator (`estimate`: Welch or composite) so their frequencies agree.
/// Its coherence is the smaller of the two; its random error their errors combined.
FrequencyResponseEstimate ClosedLoopResponse(const FrequencyResponseEstimate& to_input,
                                             const FrequencyResponseEstimate& to_output);

/// Two correlated inputs (a pilot or controller moving two sticks, Bendat and Piersol chapter 7):
/// the conditioned responses from the 2 x 2 input spectral matrix, [H1 H2] = G_xx^-1 G_xy at each
/// frequency (each input's response with the other's correlated part removed), each input's
/// partial coherence with the output (gamma^2_{iy.j} = |G_iy.j|^2 / (G_ii.j G_yy.j), G_ab.j =
/// G_ab - G_aj G_jb / G_jj) and the multiple coherence (1 - G_yy.12 / G_yy), and the random error
/// of each response from its partial coherence with the averages less one (Bendat and Piersol eq.
/// 9.97). One plain Welch estimate over the records (WelchTwoInputResponse), or a composite.
struct TwoInputRecord {
  std::span<const double> x1, x2, y;
};
struct TwoInputResponse {
  std::vector<double> freq_hz;
  std::array<std::vector<std::complex<double>>, 2> h;  ///< the conditioned responses
  std::array<std::vector<double>, 2> partial_coherence, random_error;
  std::vector<double> multiple_coherence;
  std::vector<double> input_coherence;  ///< |G_12|^2 / (G_11 G_22): how correlated the inputs are
  std::vector<bool> excited;  ///< composite only: both inputs above their floors (as the single input's)
  std::size_t segments = 0, window = 0;
  std::vector<double> bandwidth_hz;  ///< as FrequencyResponseEstimate's
  /// input i's response as a single-input one (its partial coherence as the coherence), for the
  /// text / JSON writers and the plots.
  FrequencyResponseEstimate Response(int i) const;
};
TwoInputResponse WelchTwoInputResponse(const std::vector<TwoInputRecord>& records, double sample_rate_hz,
                                       const WelchOptions& options);
/// The same from the composite's windows (CompositeOptions): at each log-spaced frequency every
/// window's 3 x 3 spectral matrix, interpolated, weighted by the inverse square of its joint
/// estimate's random error (from the multiple coherence), and the responses, coherences and errors
/// from the combined matrix (the errors with the best window's averages, as the single-input
/// composite). `window` is the longest window, `segments` 0.
TwoInputResponse CompositeTwoInputResponse(const std::vector<TwoInputRecord>& records, double sample_rate_hz,
                                           const CompositeOptions& options);

}  // namespace crossid
