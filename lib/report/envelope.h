// Decimation for the screen: a series of a million samples drawn in a figure 1,000 pixels wide
// keeps, per pixel column, the smallest and largest value the column holds (the min/max envelope
// of Blackbox Explorer and PlotJuggler), so that no spike a flight holds disappears from the
// picture, in 2 points per column instead of a thousand.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

namespace crossid {

/// Series sharing one x, decimated.
struct EnvelopeTable {
  std::vector<double> x;
  std::vector<std::vector<double>> y;  ///< one per series given
  bool decimated = false;              ///< false: the samples themselves
};

/// The samples of `ys` (each as long as `x`, which is sorted) in `columns` buckets of consecutive
/// samples, two points per bucket: x at the bucket's first and last sample, and each series'
/// smallest and largest value in the order they occur in the bucket. Non-finite samples are skipped
/// (a bucket of only those gives NaN, a gap). With at most 2 `columns` samples: the samples
/// themselves (`decimated` false). Throws std::invalid_argument when a series' length is not x's.
EnvelopeTable MinMaxEnvelope(std::span<const double> x, const std::vector<std::span<const double>>& ys,
                             std::size_t columns);

/// The levels an interactive figure ships of such a table, coarsest first: envelopes of 2,048,
/// 8,192 and 32,768 columns while the samples are more than twice that, then the samples
/// themselves when there are at most 65,536 (the page draws, for the range on screen, the coarsest
/// level with at least a point per pixel).
std::vector<EnvelopeTable> EnvelopeLevels(std::span<const double> x,
                                          const std::vector<std::span<const double>>& ys);

}  // namespace crossid
