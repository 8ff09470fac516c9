// ULog reading speed (target: at least 200 MB/s). A synthetic log of 200 000 messages of a
// 21-field topic is made in memory; with ../shared present, log1.ulg is read too.
#include <benchmark/benchmark.h>
#include <sys/stat.h>

#include <cstring>
#include <string>

#include "../unit/test_util.h"
#include "common/atomic_file.h"
#include "ulog/ulog.h"

namespace {

std::string Synthetic() {
  std::string b = "ULog";
  b += std::string("\x01\x12\x35\x01", 4);
  const std::uint64_t t0 = 1000;
  b.append(reinterpret_cast<const char*>(&t0), 8);
  auto msg = [&](char type, const std::string& body) {
    const auto n = static_cast<std::uint16_t>(body.size());
    b.append(reinterpret_cast<const char*>(&n), 2);
    b += type;
    b += body;
  };
  msg('F', "sensor_imu:uint64_t timestamp;float[20] x;");
  msg('A', std::string("\x00\x01\x00", 3) + "sensor_imu");
  std::string payload(2 + 8 + 80, '\0');
  payload[0] = 1;
  for (std::uint64_t i = 0; i < 200000; ++i) {
    const std::uint64_t ts = 1000 + 1000 * i;
    std::memcpy(&payload[2], &ts, 8);
    for (int k = 0; k < 20; ++k) {
      const float v = static_cast<float>(i % 1000) * 0.001f + static_cast<float>(k);
      std::memcpy(&payload[10 + 4 * k], &v, 4);
    }
    msg('D', payload);
  }
  return b;
}

void BM_ParseUlogSynthetic(benchmark::State& state) {
  static const std::string bytes = Synthetic();
  for (auto _ : state) benchmark::DoNotOptimize(crossid::ParseUlog(bytes, "synthetic.ulg"));
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_ParseUlogSynthetic)->Unit(benchmark::kMillisecond);

// As `crossid ulog --csv` reads: every message's bytes kept too (exact 64-bit integers).
void BM_ParseUlogSyntheticKeepingBytes(benchmark::State& state) {
  static const std::string bytes = Synthetic();
  for (auto _ : state) benchmark::DoNotOptimize(crossid::ParseUlog(bytes, "synthetic.ulg", true));
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_ParseUlogSyntheticKeepingBytes)->Unit(benchmark::kMillisecond);

void BM_ReadUlogLog1(benchmark::State& state) {
  const std::string p = crossid::test::SharedDir() +
                        "/data/real/kd0aij-impulse-response/sample_ulogs/1KHz/S250/flight3/log1.ulg";
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) {
    state.SkipWithError("../shared is absent");
    return;
  }
  for (auto _ : state) benchmark::DoNotOptimize(crossid::ReadUlog(p));
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(st.st_size));
}
BENCHMARK(BM_ReadUlogLog1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
