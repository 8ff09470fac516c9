// The dot product of long sample series, the inner loop of the estimator's grid start and of the
// residual tests' correlations and Gram matrices.
#pragma once

#include <cstddef>

namespace crossid {

/// sum a[k] b[k], k < n, with eight accumulators (one sum would be a single dependency chain),
/// built for AVX2 with FMA and for the baseline, the loader choosing the one the processor runs.
double Dot(const double* a, const double* b, std::size_t n);

}  // namespace crossid
