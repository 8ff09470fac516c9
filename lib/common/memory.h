// Large sample buffers and the kernel: on these machines a fresh big allocation costs a page
// fault per 4 KiB page when it is first written. Asking for transparent huge pages on a buffer's
// interior (where the kernel offers them only on request) makes that one fault per 2 MiB.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

namespace crossid {

/// Advises the kernel to back the 2 MiB-aligned cover of [p, p + bytes) with huge pages; a no-op
/// for buffers under 1 MiB or where the kernel declines. Contents are unchanged.
void AdviseHugePages(void* p, std::size_t bytes);

/// Maps the pages of [p, p + bytes) in one call (MADV_POPULATE_WRITE, Linux 5.14 on) instead of a
/// fault at each first write: half the cost on these machines, where a fault traps to the
/// hypervisor. A no-op for buffers under 1 MiB or where the kernel lacks it. Contents unchanged.
void PopulatePages(void* p, std::size_t bytes);

/// Reserves `n` values in `v` that are about to be written: huge pages advised for the reserved
/// storage, and the pages of its first `mapped` values (all by default; another thread may map the
/// rest) mapped at once.
inline void ReserveLarge(std::vector<double>& v, std::size_t n,
                         std::size_t mapped = std::numeric_limits<std::size_t>::max()) {
  v.reserve(n);
  AdviseHugePages(v.data(), v.capacity() * sizeof(double));
  PopulatePages(v.data(), std::min(v.capacity(), mapped) * sizeof(double));
}

}  // namespace crossid
