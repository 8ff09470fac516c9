// A channel's summary: range, mean and spread of its finite samples, and how many are missing
// (crossid info's table, crossid view's, validate's relative error limit).
#pragma once

#include <cstddef>
#include <limits>
#include <span>

namespace crossid {

struct ChannelSummary {
  double min = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();
  double std = std::numeric_limits<double>::quiet_NaN();  ///< population (over n), of two or more samples
  std::size_t finite = 0;                                 ///< samples summarised
  std::size_t missing = 0;                                ///< non-finite samples (nan), left out
  /// max - min, 0 without samples.
  double Range() const { return finite ? max - min : 0; }
};

ChannelSummary Summarise(std::span<const double> values);

}  // namespace crossid
