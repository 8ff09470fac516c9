#include "dataset/summary.h"

#include <algorithm>
#include <cmath>

namespace crossid {

ChannelSummary Summarise(std::span<const double> values) {
  ChannelSummary s;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0, sum2 = 0;
  for (double x : values) {
    if (!std::isfinite(x)) {
      ++s.missing;
      continue;
    }
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    sum += x;
    sum2 += x * x;
    ++s.finite;
  }
  if (s.finite) {
    const auto n = static_cast<double>(s.finite);
    s.min = lo;
    s.max = hi;
    s.mean = sum / n;
    if (s.finite > 1) s.std = std::sqrt(std::max(0.0, sum2 / n - s.mean * s.mean));
  }
  return s;
}

}  // namespace crossid
