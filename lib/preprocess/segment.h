// Perturbation segments of one input channel (thesis section 3.3.2.4): the pilot hovers,
// sweeps one channel, hovers again. A segment is an excited stretch between hover periods.
#pragma once

#include <string>
#include <vector>

#include "dataset/dataset.h"

namespace crossid {

struct SegmentOptions {
  double window_s = 1.0;  ///< moving-RMS window
  double threshold = 0;   ///< excitation threshold on the moving RMS; 0 = automatic
  double min_duration_s =
      5.0;  ///< shorter excited stretches are pilot corrections, not sweeps (a sweep holds a cycle at f0)
  double merge_gap_s = 1.5;  ///< quiet stretches shorter than this inside a sweep are bridged
  double slow_window_s =
      5.0;  ///< content slower than this window (the pilot's corrections) is not excitation
  bool IsValid(std::string* why) const;
};

struct Segment {
  std::size_t first = 0, last = 0;        ///< sample indices [first, last]
  double t0 = 0, t1 = 0;                  ///< s
  double rms = 0;                         ///< RMS of the input about the hover level
  double band_lo_hz = 0, band_hi_hz = 0;  ///< central band holding 95 % of the segment's power
  double peak_hz = 0;
};

struct SegmentResult {
  std::string channel;
  double hover_level = 0;  ///< the input's level between sweeps (median of the quiet samples)
  double noise_rms = 0;    ///< moving RMS typical of hover (the pilot's small corrections)
  double threshold = 0;    ///< the threshold used
  std::vector<Segment> segments;
};

/// Finds the perturbation windows of `channel`. Throws crossid::Error for a missing channel,
/// NaN samples, or too short a log.
SegmentResult FindSegments(const Dataset& data, const std::string& channel,
                           const SegmentOptions& options = {});

}  // namespace crossid
