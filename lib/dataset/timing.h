// Sample-timing check of a dataset: gaps and jitter are reported, never resampled.
#pragma once

#include <cstddef>
#include <vector>

#include "dataset/dataset.h"

namespace crossid {

struct TimingEvent {
  enum class Kind { kGap, kJitter };
  Kind kind;
  std::size_t index;    ///< sample index i: the interval is t[i] - t[i-1]
  double t;             ///< t[i]
  double dt;            ///< the interval (s)
  std::size_t missing;  ///< for a gap: samples that would fit in it at the nominal rate
};

struct TimingReport {
  double nominal_rate_hz = 0;   ///< from rate_hz metadata, else the median interval
  double measured_rate_hz = 0;  ///< 1 / median interval
  double median_dt = 0;
  double mean_dt = 0;
  double jitter_rms = 0;  ///< RMS of (dt - nominal dt), s
  double jitter_max = 0;  ///< max |dt - nominal dt| over intervals that are not gaps, s
  std::size_t gap_count = 0;
  std::size_t jitter_count = 0;
  std::size_t missing_samples = 0;
  std::vector<TimingEvent> events;  ///< the first kMaxEvents events, in time order
  bool rate_mismatch = false;       ///< rate_hz metadata disagrees with the data by > 5 %
  static constexpr std::size_t kMaxEvents = 100;
};

/// An interval longer than 1.5 nominal periods is a gap; one that differs from the nominal
/// period by more than half a period otherwise (shorter than 0.5 periods) is jitter (the
/// spec's "a gap or a jitter larger than half a period is reported").
TimingReport AnalyseTiming(const Dataset& data);

}  // namespace crossid
