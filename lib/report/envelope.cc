#include "report/envelope.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace crossid {

EnvelopeTable MinMaxEnvelope(std::span<const double> x, const std::vector<std::span<const double>>& ys,
                             std::size_t columns) {
  for (const auto& y : ys) {
    if (y.size() != x.size()) throw std::invalid_argument("MinMaxEnvelope: a series is not as long as x");
  }
  EnvelopeTable out;
  const std::size_t n = x.size();
  if (columns == 0 || n <= 2 * columns) {
    out.x.assign(x.begin(), x.end());
    for (const auto& y : ys) out.y.emplace_back(y.begin(), y.end());
    return out;
  }
  out.decimated = true;
  out.x.reserve(2 * columns);
  out.y.assign(ys.size(), {});
  for (auto& y : out.y) y.reserve(2 * columns);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t c = 0; c < columns; ++c) {
    // Bucket c holds samples [c n / columns, (c + 1) n / columns): each at least 2 (n > 2 columns).
    const std::size_t a = c * n / columns, b = (c + 1) * n / columns;
    out.x.push_back(x[a]);
    out.x.push_back(x[b - 1]);
    for (std::size_t s = 0; s < ys.size(); ++s) {
      const std::span<const double> y = ys[s];
      std::size_t lo = b, hi = b;
      for (std::size_t k = a; k < b; ++k) {
        if (!std::isfinite(y[k])) continue;
        if (lo == b || y[k] < y[lo]) lo = k;
        if (hi == b || y[k] > y[hi]) hi = k;
      }
      if (lo == b) {
        out.y[s].push_back(nan);
        out.y[s].push_back(nan);
      } else {
        out.y[s].push_back(y[std::min(lo, hi)]);
        out.y[s].push_back(y[std::max(lo, hi)]);
      }
    }
  }
  return out;
}

std::vector<EnvelopeTable> EnvelopeLevels(std::span<const double> x,
                                          const std::vector<std::span<const double>>& ys) {
  std::vector<EnvelopeTable> levels;
  for (std::size_t columns : {2048u, 8192u, 32768u}) {
    levels.push_back(MinMaxEnvelope(x, ys, columns));
    if (!levels.back().decimated) return levels;
  }
  if (x.size() <= 65536) levels.push_back(MinMaxEnvelope(x, ys, 0));
  return levels;
}

}  // namespace crossid
