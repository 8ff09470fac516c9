// Hover trim (thesis section 3.3.2.3, Table 3.4): the average of a steady hover window.
#pragma once

#include <map>
#include <string>

#include "dataset/dataset.h"

namespace crossid {

struct TrimOptions {
  double max_rate_rms = 0.15;      ///< rad/s: p, q, r RMS above this is not a steady hover
  double max_input_std = 0.03;     ///< normalised: stick spread above this is not a steady hover
  double max_attitude_std = 0.05;  ///< rad: roll / pitch spread above this is not a steady hover
  double min_duration_s = 2.0;
};

struct TrimResult {
  std::map<std::string, double> mean;  ///< every channel present of Table 3.4's
  std::map<std::string, double> std;
  double t0 = 0, t1 = 0;
  std::size_t samples = 0;
};

/// Averages the hover window `window` (already cut to the range). Throws crossid::Error,
/// saying which figure is too large, when the window is not a steady hover, or when the
/// inputs ua, ue, uth, ur are missing.
TrimResult EstimateHoverTrim(const Dataset& window, const TrimOptions& options = {});

}  // namespace crossid
