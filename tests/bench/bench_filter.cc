// Zero-phase Butterworth filtering (target: filtfilt at >= 50 million samples per second on one
// core) and the Welch spectrum.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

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

}  // namespace

BENCHMARK_MAIN();
