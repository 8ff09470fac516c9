#include "common/memory.h"

#include <sys/mman.h>

#include <cstdint>

namespace crossid {

void AdviseHugePages(void* p, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;
  if (bytes < kHuge / 2) return;
  // The 2 MiB-aligned cover of the buffer, not only its interior: a big allocation is its own
  // mapping, placed anywhere, and its ends would otherwise stay in 4 KiB pages, a page fault
  // each (11 us apiece on these machines: for a 2.4 MB column most of its cost). The kernel
  // gives a huge page only where the whole 2 MiB lies in one mapping (adjacent allocations
  // merge into one); the advice changes no contents, and parts of the cover that are not
  // mapped are skipped.
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = begin & ~(kHuge - 1);
  const std::uintptr_t last = (begin + bytes + kHuge - 1) & ~(kHuge - 1);
#ifdef MADV_HUGEPAGE
  ::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

void PopulatePages(void* p, std::size_t bytes) {
  if (bytes < (std::size_t{1} << 20)) return;
  constexpr int kPopulateWrite = 23;  // MADV_POPULATE_WRITE, absent from older headers
  // Whole pages inside the buffer only (the pages at its ends may hold other live data; touching
  // them is harmless, but madvise wants page-aligned bounds).
  constexpr std::uintptr_t kPage = 4096;
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = (begin + kPage - 1) & ~(kPage - 1);
  const std::uintptr_t last = (begin + bytes) & ~(kPage - 1);
  if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, kPopulateWrite);
}

}  // namespace crossid
