// Large sample buffers and the kernel: on these machines a fresh big allocation costs a page
// fault per 4 KiB page when it is first written. Asking for transparent huge pages on a buffer's
// interior (where the kernel offers them only on request) makes that one fault per 2 MiB.
#pragma once

#include <cstddef>
#include <vector>

namespace crossid {

/// Advises the kernel to back the 2 MiB-aligned interior of [p, p + bytes) with huge pages; a
/// no-op for small buffers or where the kernel declines. Contents are unchanged.
void AdviseHugePages(void* p, std::size_t bytes);

/// Reserves `n` values in `v` and advises huge pages for the reserved storage.
inline void ReserveLarge(std::vector<double>& v, std::size_t n) {
  v.reserve(n);
  AdviseHugePages(v.data(), v.capacity() * sizeof(double));
}

}  // namespace crossid
