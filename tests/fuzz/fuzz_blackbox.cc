// libFuzzer target for the blackbox decoder (docs/import.md): any bytes decode or throw
// crossid::Error, never crash; every log of a file decodes, its rows are whole, and its CSV has one
// line per main frame plus the header.
//   clang++ -fsanitize=fuzzer,address ... (scripts/test.sh builds and runs it briefly when clang is present)
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "blackbox/blackbox.h"
#include "common/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::size_t logs = crossid::FindBlackboxLogs(bytes).size();
  for (std::size_t k = 1; k <= logs; ++k) {
    try {
      const crossid::BlackboxLog log = crossid::DecodeBlackbox(bytes, static_cast<int>(k), "fuzz.bbl");
      if (log.main.size() != log.rows() * log.i.size() || log.slow.size() != log.rows() * log.s.size())
        std::abort();  // a partial row
      const std::string csv = crossid::BlackboxCsv(log);
      if (static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')) != log.rows() + 1) std::abort();
    } catch (const crossid::Error&) {
    }
  }
  return 0;
}
