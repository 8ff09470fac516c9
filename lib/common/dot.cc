#include "common/dot.h"

namespace crossid {

[[gnu::target_clones("avx2,fma", "default")]] double Dot(const double* a, const double* b, std::size_t n) {
  double s[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8)
    for (int i = 0; i < 8; ++i)
      s[i] += a[k + static_cast<std::size_t>(i)] * b[k + static_cast<std::size_t>(i)];
  for (; k < n; ++k) s[0] += a[k] * b[k];
  return ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
}

}  // namespace crossid
