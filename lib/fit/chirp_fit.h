// Fitting a flown sweep (thesis section 3.3.2.4: "the rate at which the frequency increases is
// not perfectly linear"): eq. 3.21 and a sweep with a smooth polynomial phase, fitted to the
// recorded input with Ceres. The pilot's training feedback, and the band the data holds.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "dataset/dataset.h"
#include "excitation/chirp.h"

namespace crossid {

struct ChirpFitOptions {
  int phase_degree = 4;  ///< degree of the polynomial phase model (2 = eq. 3.21 itself)
  bool IsValid(std::string* why) const;
};

/// One fitted model of u(tau) = offset + A sin(phase(tau)), tau = t - t0.
struct ChirpModelFit {
  double amplitude = 0, offset = 0;
  double f0_hz = 0;       ///< instantaneous frequency at tau = 0
  double k_hz_per_s = 0;  ///< mean frequency rise (f(T) - f(0)) / T
  double rms_residual = 0;
  double fit_percent = 0;                  ///< NRMSE fit, 100 (1 - |u - model| / |u - mean u|)
  std::vector<double> phase_coefficients;  ///< phase = sum c_j (tau / T)^j, rad
};

struct ChirpFitResult {
  std::string channel;
  double t0 = 0, t1 = 0;
  ChirpModelFit linear;                   ///< eq. 3.21: phase = phi + 2 pi (f0 tau + k/2 tau^2)
  ChirpModelFit polynomial;               ///< smooth polynomial phase
  double band_lo_hz = 0, band_hi_hz = 0;  ///< range of the polynomial fit's instantaneous frequency
  double max_nonlinearity_hz = 0;         ///< max |f_poly - f_linear| over the window
  std::vector<double> tau;                ///< instantaneous frequency, sampled every ~1 s
  std::vector<double> freq_hz;
  std::vector<double> freq_linear_hz;
  std::size_t zero_crossings = 0;
  // Against the profile the pilot meant to fly (when one is given).
  bool has_profile = false;
  std::vector<double> freq_profile_hz;
  double profile_freq_rms_hz = 0, profile_freq_max_hz = 0;
  double amplitude_ratio = 0;  ///< flown amplitude / profile amplitude
  double rise_ratio = 0;       ///< flown k / profile k
  double profile_band_lo_hz = 0, profile_band_hi_hz = 0;

  /// Instantaneous frequency of the polynomial model at tau.
  double FrequencyAt(double tau) const;
};

/// Fits the sweep in `window` (already cut to the sweep) on `channel`. The initial guess
/// comes from the zero crossings (a linear least-squares fit of their phase), so no starting
/// frequencies are needed. Throws crossid::Error when the window has too few crossings to be
/// a sweep, or a fit does not converge.
ChirpFitResult FitChirp(const Dataset& window, const std::string& channel,
                        const ChirpFitOptions& options = {},
                        const std::optional<ChirpOptions>& profile = std::nullopt);

}  // namespace crossid
