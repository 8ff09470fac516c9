// The preprocessing stage (thesis section 3.3.2.5): cut the rich part of the data, low-pass
// filter inputs and outputs with the same zero-phase filter, and detrend against the trim.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dataset/dataset.h"
#include "preprocess/filter.h"
#include "preprocess/signal.h"

namespace crossid {

struct PreprocessOptions {
  /// Keep t0 <= t <= t1 (either end may be infinite).
  std::optional<std::pair<double, double>> range;
  /// Resample onto a uniform grid at this rate (Hz) by linear interpolation; 0 = never.
  double resample_hz = 0;
  /// Butterworth low-pass cut-off (Hz), applied forward and backward; 0 = no filter.
  double lowpass_hz = 0;
  /// Order of the designed Butterworth filter (the zero-phase result has twice its slope).
  int order = 4;
  DetrendKind detrend = DetrendKind::kNone;
  /// Channel -> trim value, subtracted for DetrendKind::kTrim (inputs and attitudes).
  std::map<std::string, double> trims;
  /// Channels to filter and detrend; empty = every channel but t and mode.
  std::vector<std::string> channels;

  /// False with the reason (in the pipeline's terms) and, in `field`, the member that is wrong.
  bool IsValid(std::string* why, std::string* field = nullptr) const;
};

struct PreprocessResult {
  Dataset data;
  std::optional<FilterCoefficients> filter;  ///< the designed filter, when one was applied
  std::vector<std::string> steps;            ///< what was done, in order, for the log's metadata
};

/// Runs the stages in order: range, resample, low-pass, detrend. Throws crossid::Error
/// naming the log (and channel) when the data cannot take a stage: a filter over gaps in
/// the time base (resample first, or cut them out), NaN samples in a filtered channel, a
/// range outside the data, a trim missing for --detrend trim.
PreprocessResult Preprocess(const Dataset& in, const PreprocessOptions& options);
/// The same, processing `in` in place (no copy of its channels: a 10-minute log's are 10 MB each).
PreprocessResult Preprocess(Dataset&& in, const PreprocessOptions& options);

/// True for channels that hold codes, not signals (never filtered or detrended): `mode`.
bool IsDiscreteChannel(const std::string& name);

}  // namespace crossid
