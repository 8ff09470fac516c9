// What crossid frf and crossid margins share: the logs of a frequency response (each cut by
// --range, every channel present and finite, one sample rate) and the estimator the options
// choose (--window: plain Welch; otherwise the composite).
#pragma once

#include <string>
#include <vector>

#include "cli.h"
#include "dataset/dataset.h"
#include "frequency/response.h"

namespace crossid::cli {

struct ResponseLogs {
  std::vector<Dataset> logs;
  std::vector<std::string> paths;
  double rate = 0;  ///< Hz, the same for every log
};
/// Loads the LOG positionals for `command`; throws crossid::Error naming the file for a missing or
/// non-finite channel of `need`, a log without a sample rate, or two rates.
ResponseLogs LoadResponseLogs(const po::variables_map& vm, const std::string& command,
                              const std::vector<std::string>& need);

struct ResponseEstimator {
  bool plain = false;  ///< --window given
  WelchOptions welch;
  CompositeOptions composite;
  FrequencyResponseEstimate operator()(const std::vector<Record>& records, double rate) const;
};
/// From --window, --overlap, --taper, --points, --fmax; throws UsageError for values out of range.
ResponseEstimator ResponseEstimatorFromOptions(const po::variables_map& vm);
/// --range, --window, --overlap, --taper, --points, --fmax: the options the two functions above read.
void AddResponseEstimateOptions(po::options_description& d);

}  // namespace crossid::cli
