// Signal helpers of the preprocessing stage: detrending, resampling, power spectra.
#pragma once

#include <span>
#include <string>
#include <vector>

namespace crossid {

enum class DetrendKind { kNone, kMean, kLinear, kTrim };

/// Parses "none", "mean", "linear", "trim"; throws crossid::Error otherwise.
DetrendKind ParseDetrendKind(const std::string& text);

/// x minus its mean (NaN samples ignored for the mean and kept as NaN).
std::vector<double> DetrendMean(std::span<const double> x);

/// x minus its least-squares line in t (scipy.signal.detrend type='linear' for uniform t;
/// t centred for conditioning). NaN samples are ignored for the fit and kept as NaN.
std::vector<double> DetrendLinear(std::span<const double> t, std::span<const double> x);

/// Linear interpolation of (t, x) at the times `tq` (t strictly increasing; tq inside
/// [t.front(), t.back()]). A NaN neighbour gives NaN.
std::vector<double> InterpolateLinear(std::span<const double> t, std::span<const double> x,
                                      std::span<const double> tq);

/// Value of the last sample at or before each tq (for discrete channels such as `mode`).
std::vector<double> InterpolatePrevious(std::span<const double> t, std::span<const double> x,
                                        std::span<const double> tq);

enum class Taper { kHann, kRectangular };

/// A segment window of n samples: the periodic Hann window (scipy.signal.get_window('hann', n),
/// fftbins=True) or the rectangular one.
std::vector<double> TaperWindow(std::size_t n, Taper taper);

/// Makes an angle continuous in place: each finite sample is shifted by whole periods until it is
/// within half a period of the last finite one before it (non-finite samples are left as they are).
void UnwrapInPlace(std::span<double> x, double period);

/// One-sided power spectral density by Welch's method with scipy.signal.welch's defaults:
/// periodic Hann window of `segment` samples (default 256, shortened to the signal), 50 %
/// overlap, each segment's mean removed, density scaling (units^2 / Hz).
struct Spectrum {
  std::vector<double> freq_hz;
  std::vector<double> psd;
  double band_lo_hz = 0, band_hi_hz = 0;  ///< central band holding 95 % of the power
  double total_power = 0;                 ///< integral of the PSD (the variance)
  double peak_hz = 0;
};
Spectrum WelchSpectrum(std::span<const double> x, double sample_rate_hz, std::size_t segment = 256);

/// The band [lo, hi] that holds the central `fraction` of the power of a PSD (the power
/// below lo and above hi is (1 - fraction) / 2 each), by the cumulative sum.
void PowerBand(const std::vector<double>& freq_hz, const std::vector<double>& psd, double fraction,
               double* lo, double* hi);

}  // namespace crossid
