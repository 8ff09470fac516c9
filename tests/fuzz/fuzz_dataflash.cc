// libFuzzer target for the DataFlash reader (docs/import.md): any bytes parse or throw
// crossid::Error, never crash; every decodable field of every message reads back, and each type's
// CSV is one line per message plus its header.
//   clang++ -fsanitize=fuzzer,address ... (scripts/test.sh builds and runs it briefly when clang is present)
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "common/error.h"
#include "dataflash/dataflash.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const crossid::DataflashLog log = crossid::ParseDataflash(bytes, "fuzz.bin");
    for (const auto& t : log.types) {
      if (!t.decodable) continue;
      for (std::size_t r = 0; r < t.count; ++r)
        for (int c = 0; c < static_cast<int>(t.columns.size()); ++c) (void)log.Text(t, r, c);
      const std::string csv = crossid::DataflashCsv(log, t, true);
      if (static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')) < t.count + 1 &&
          t.format.find_first_of("nNZ") == std::string::npos)
        std::abort();  // a row lost (text fields may hold newlines of their own)
    }
  } catch (const crossid::Error&) {
  }
  return 0;
}
