// Throughput of the crossid log reader (target: >= 300 MB/s of log text on one core) and its
// memory (target: the parsed doubles plus a small constant); of the DataFlash reader (target:
// >= 200 MB/s), in memory and from a file; of the blackbox decoder (target: >= 100 MB/s).
//   build/tests/bench_log_reader [--benchmark_filter=...]
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>

#include "../unit/test_util.h"
#include "blackbox/blackbox.h"
#include "dataflash/dataflash.h"
#include "log/log_reader.h"

namespace {

// A realistic flight log: the default 25 columns at 50 Hz, numbers as the logger prints them.
const std::string& BenchLog(std::size_t rows) {
  static std::string path;
  if (!path.empty()) return path;
  path = "/tmp/crossid-bench-" + std::to_string(::getpid()) + ".log";
  std::ofstream out(path);
  out << "# crossid-log 1\n# rate_hz: 50\n# gyro_mode: cruise\n"
         "# columns: t x y z u v w phi theta psi p q r acx acy acz ua ue uth ur m1 m2 m3 m4 mode\n";
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 1);
  char buf[64];
  for (std::size_t i = 0; i < rows; ++i) {
    std::snprintf(buf, sizeof buf, "%.2f", static_cast<double>(i) * 0.02);
    out << buf;
    for (int c = 1; c < 24; ++c) {
      std::snprintf(buf, sizeof buf, " %.6g", g(rng) * (c < 4 ? 10 : 0.1));
      out << buf;
    }
    out << " 1\n";
  }
  return path;
}

void BM_ReadLog(benchmark::State& state) {
  const std::string& path = BenchLog(static_cast<std::size_t>(state.range(0)));
  std::ifstream in(path, std::ios::ate | std::ios::binary);
  const auto bytes = static_cast<std::int64_t>(in.tellg());
  std::size_t storage = 0, doubles = 0;
  // Peak resident memory of the process before and after the first read: what the read
  // adds beyond the doubles it returns is the reader's overhead.
  // Measured on the first run in this process only (later runs start at the peak already).
  static double peak_growth = -1;
  rusage before{}, after{};
  getrusage(RUSAGE_SELF, &before);
  for (auto _ : state) {
    crossid::LogReadResult r = crossid::ReadLog(path);
    storage = r.data.StorageBytes();
    doubles = r.data.size() * (r.data.channels().size() + 1);
    benchmark::DoNotOptimize(r);
  }
  getrusage(RUSAGE_SELF, &after);
  if (peak_growth < 0) peak_growth = static_cast<double>(after.ru_maxrss - before.ru_maxrss) * 1024.0;
  state.counters["doubles_MB"] = static_cast<double>(doubles * 8) / 1e6;
  state.counters["peak_rss_growth_MB"] = peak_growth / 1e6;
  state.SetBytesProcessed(state.iterations() * bytes);
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
  state.counters["storage_over_doubles"] = static_cast<double>(storage) / static_cast<double>(doubles * 8);
}
BENCHMARK(BM_ReadLog)->Arg(300000)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// The same text parsed from memory: the parser alone, without file I/O and the counting pass.
void BM_ParseLogInMemory(benchmark::State& state) {
  const std::string& path = BenchLog(static_cast<std::size_t>(state.range(0)));
  std::ifstream in(path, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (auto _ : state) {
    crossid::LogReadResult r = crossid::ParseLog(text, path);
    benchmark::DoNotOptimize(r);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(text.size()));
}
BENCHMARK(BM_ParseLogInMemory)->Arg(300000)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// A DataFlash log of `megabytes` MB as ArduCopter writes one in a rate-loop flight: FMT messages,
// then RATE and ATT at 400 Hz and IMU (seeded values), target >= 200 MB/s.
std::string DataflashBytes(std::size_t megabytes) {
  std::string b;
  auto fmt = [&](int id, int len, const char* name, const char* format, const char* cols) {
    std::string p(86, '\0');
    p[0] = static_cast<char>(id);
    p[1] = static_cast<char>(len);
    std::memcpy(&p[2], name, std::strlen(name));
    std::memcpy(&p[6], format, std::strlen(format));
    std::memcpy(&p[22], cols, std::strlen(cols));
    b += std::string("\xA3\x95\x80", 3) + p;
  };
  fmt(75, 63, "RATE", "Qfffffffffffff", "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut,AOutSlew");
  fmt(72, 36, "ATT", "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF");
  fmt(163, 54, "IMU", "QBffffffIIfBBHH", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz");
  std::mt19937_64 rng(3);
  std::uint64_t t = 60000000;
  const int ids[3] = {75, 72, 163}, lens[3] = {63, 36, 54};
  while (b.size() < megabytes * 1000000) {
    for (int k = 0; k < 3; ++k) {
      std::string m = std::string("\xA3\x95", 2) + static_cast<char>(ids[k]);
      m.append(reinterpret_cast<const char*>(&t), 8);
      while (static_cast<int>(m.size()) < lens[k]) {
        const float v = static_cast<float>(rng() % 20001) * 0.001f - 10.0f;
        m.append(reinterpret_cast<const char*>(&v),
                 std::min<std::size_t>(4, static_cast<std::size_t>(lens[k]) - m.size()));
      }
      b += m;
    }
    t += 2500;
  }
  return b;
}

void BM_ParseDataflash(benchmark::State& state) {
  static const std::string bytes = DataflashBytes(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(crossid::ParseDataflash(bytes, "bench.bin"));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_ParseDataflash)->Arg(64)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ReadDataflash(benchmark::State& state) {
  static std::string path;
  static std::size_t size = 0;
  if (path.empty()) {
    path = "/tmp/crossid-bench-" + std::to_string(::getpid()) + ".bin";
    const std::string bytes = DataflashBytes(static_cast<std::size_t>(state.range(0)));
    std::ofstream(path, std::ios::binary) << bytes;
    size = bytes.size();
  }
  for (auto _ : state) benchmark::DoNotOptimize(crossid::ReadDataflash(path));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(size));
  std::remove(path.c_str());
  path.clear();
}
BENCHMARK(BM_ReadDataflash)->Arg(64)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// The blackbox decoder (target: >= 100 MB/s) on a real Betaflight 4.2 log, 500 Hz, 38 fields: the
// shared btfl_002.bbl (1.9 MB, 66 640 main frames), decoded whole from memory each time.
void BM_DecodeBlackbox(benchmark::State& state) {
  const std::string path =
      crossid::test::SharedDir() + "/data/real/ilya-epifanov-fc-blackbox/src/test-data/btfl_002.bbl";
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    state.SkipWithError("../shared/data/real is absent");
    return;
  }
  const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  for (auto _ : state) benchmark::DoNotOptimize(crossid::DecodeBlackbox(bytes, 1, "bench.bbl"));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_DecodeBlackbox)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::remove(BenchLog(0).c_str());
  return 0;
}
