// Digital low-pass filtering as SciPy and MATLAB do it (thesis section 3.3.2.5: the same
// filter on inputs and outputs, zero phase so that no delay is added).
#pragma once

#include <span>
#include <string>
#include <vector>

namespace crossid {

/// Transfer-function coefficients of a digital filter,
///   H(z) = (b0 + b1 z^-1 + ... + bn z^-n) / (a0 + a1 z^-1 + ... + an z^-n),  a0 = 1.
struct FilterCoefficients {
  std::vector<double> b;
  std::vector<double> a;
};

/// Butterworth low-pass of order `order` with -3 dB cut-off `cutoff_hz` at sample rate
/// `sample_rate_hz`, designed as scipy.signal.butter(order, cutoff, fs=rate) and MATLAB's
/// butter: analog prototype poles -exp(i pi m / 2N), m = -N+1, -N+3, ..., N-1; pre-warped
/// cut-off 2 fs' tan(pi Wn / fs') with fs' = 2; bilinear transform; N zeros at z = -1.
/// Throws crossid::Error unless 1 <= order <= 20 and 0 < cutoff < rate / 2.
FilterCoefficients ButterworthLowPass(int order, double cutoff_hz, double sample_rate_hz);

/// Why a designed filter cannot be applied as it stands, or "" when it can: the roots of `a`
/// must lie inside the unit circle and the DC gain sum(b) / sum(a) must be 1 to 1e-6. A
/// Butterworth design in transfer-function form loses both when its poles crowd together, at a
/// very low cut-off or a cut-off near Nyquist with a high order (SciPy's butter does the same).
std::string FilterProblem(const FilterCoefficients& f);

/// ButterworthLowPass, refused with a crossid::Error when FilterProblem finds the design unusable;
/// the message names the cut-offs that work at this order and the orders that work at this cut-off.
FilterCoefficients UsableButterworthLowPass(int order, double cutoff_hz, double sample_rate_hz);

/// Direct-form II transposed filter (scipy.signal.lfilter) with initial state `zi`
/// (size max(len a, len b) - 1; empty for zero state).
std::vector<double> LFilter(const FilterCoefficients& f, std::span<const double> x,
                            std::span<const double> zi = {});

/// Steady-state initial state for a unit step input (scipy.signal.lfilter_zi).
std::vector<double> LFilterZi(const FilterCoefficients& f);

/// Zero-phase forward-backward filtering exactly as scipy.signal.filtfilt with its defaults:
/// odd reflection padding of 3 max(len a, len b) samples at both ends, and initial states
/// lfilter_zi scaled by the first sample of each pass. The result has no phase lag and the
/// squared magnitude response. Throws crossid::Error when x is not longer than the padding
/// or holds NaN.
std::vector<double> FiltFilt(const FilterCoefficients& f, std::span<const double> x);

/// Frequency response magnitude |H(e^{i 2 pi f / fs})|.
double FilterGain(const FilterCoefficients& f, double freq_hz, double sample_rate_hz);

}  // namespace crossid
