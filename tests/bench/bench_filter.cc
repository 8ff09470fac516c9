// Zero-phase Butterworth filtering (target: filtfilt at >= 50 million samples per second on one
// core) and the Welch spectrum.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "frequency/response.h"
#include "preprocess/filter.h"
#include "preprocess/signal.h"

namespace {

std::vector<double> Signal(std::size_t n) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = std::sin(0.01 * static_cast<double>(i)) + 0.1 * g(rng);
  return x;
}

void BM_FiltFilt(benchmark::State& state) {
  const auto order = static_cast<int>(state.range(0));
  const std::vector<double> x = Signal(static_cast<std::size_t>(state.range(1)));
  const crossid::FilterCoefficients f = crossid::ButterworthLowPass(order, 5.0, 50.0);
  for (auto _ : state) {
    std::vector<double> y = crossid::FiltFilt(f, x);
    benchmark::DoNotOptimize(y.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(1));
}
BENCHMARK(BM_FiltFilt)->ArgsProduct({{2, 4, 8}, {5000, 1000000}})->Unit(benchmark::kMicrosecond);
// The size of a long high-rate log, beside SciPy in scripts/bench-filtfilt.sh.
BENCHMARK(BM_FiltFilt)->Args({4, 10000000})->Unit(benchmark::kMillisecond);

void BM_Welch(benchmark::State& state) {
  const std::vector<double> x = Signal(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(crossid::WelchSpectrum(x, 50.0));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_Welch)->Arg(5000)->Arg(1000000)->Unit(benchmark::kMicrosecond);

// The frequency response of a 10-minute 2 kHz log (1.2 M samples): a plain Welch H1 with
// coherence, 4096-sample Hann window (range 0), and the 5-window composite (range 1); beside
// SciPy's csd + welch in scripts/bench-frf.sh.
void BM_FrequencyResponse(benchmark::State& state) {
  static const std::vector<double> x = Signal(1200000), y = [] {
    std::vector<double> v = Signal(1200000);
    double z = 0;
    for (double& e : v) e = z = 0.9 * z + 0.1 * e;
    return v;
  }();
  const std::vector<crossid::Record> rec = {{x, y}};
  crossid::WelchOptions w;
  w.window = 4096;
  for (auto _ : state) {
    benchmark::DoNotOptimize(state.range(0) ? crossid::CompositeFrequencyResponse(rec, 2000.0, {})
                                            : crossid::WelchFrequencyResponse(rec, 2000.0, w));
  }
  state.SetItemsProcessed(state.iterations() * 1200000);
}
BENCHMARK(BM_FrequencyResponse)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
