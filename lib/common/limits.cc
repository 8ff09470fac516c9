#include "common/limits.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace crossid {

std::size_t GridSamples(double span_s, double rate_hz, std::size_t columns, std::string* why) {
  auto fail = [&](std::string m) -> std::size_t {
    if (why) *why = std::move(m);
    return 0;
  };
  if (!std::isfinite(rate_hz) || !(rate_hz > 0))
    return fail(fmt::format("the rate must be a positive number of Hz, found {}", rate_hz));
  if (!std::isfinite(span_s) || span_s < 0)
    return fail(fmt::format("the time span must be a finite number >= 0 s, found {}", span_s));
  // Computed in double first: span * rate may exceed every integer type.
  const double n = std::floor(span_s * rate_hz * (1 + 1e-12)) + 1;
  if (!(n <= static_cast<double>(kMaxGridSamples))) {
    return fail(fmt::format("{:g} s at {:g} Hz is a grid of {:.4g} samples, above the limit of {} M samples",
                            span_s, rate_hz, n, kMaxGridSamples / 1'000'000));
  }
  const double values = n * static_cast<double>(std::max<std::size_t>(columns, 1));
  if (values > static_cast<double>(kMaxGridValues)) {
    return fail(fmt::format(
        "{:g} s at {:g} Hz is {:.4g} samples of {} channels, {:.4g} values: above the limit of {} M "
        "values ({:.2g} GB)",
        span_s, rate_hz, n, columns, values, kMaxGridValues / 1'000'000, 8e-9 * kMaxGridValues));
  }
  return static_cast<std::size_t>(n);
}

}  // namespace crossid
