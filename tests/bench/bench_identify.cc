// In-process speed of the output-error fits on 100 s of 50 Hz data, and at the sizes of real
// rate-loop logs (1 and 10 minutes at 2 kHz: 120 000 and 1.2 M samples) with the streaming
// solver beside the dense Ceres reference (the whole-process figures, and the SciPy comparison,
// come from scripts/bench-identify.sh and scripts/bench-identify-scale.sh).
#include <benchmark/benchmark.h>

#include <map>
#include <random>

#include "../unit/synthetic.h"
#include "fit/estimator.h"
#include "fit/residuals.h"
#include "model/models.h"

namespace {

using namespace crossid;

Experiment Hover() {
  Eigen::Matrix<double, 2, 2> A;
  Eigen::Matrix<double, 2, 1> B1;
  GyroHover<>{-0.8628, 0.076615, 0.076615, 0.0}.StateSpace(&A, &B1);
  Eigen::Matrix<double, 2, Eigen::Dynamic> B = B1;
  test::SweepInput in;
  in.lead = 5;
  in.duration = 90;
  in.offset = 0.066;
  in.amplitude = 0.1;
  return test::Synthesize<2>(A, B, in, nullptr, 0.1, 50, 100, 0.01, 1);
}

Experiment Cruise(double rate = 50, double duration = 100) {
  Eigen::Matrix<double, 1, 1> A, B1;
  FirstOrderRate<>{-2.3167, 0.033855, 0.0}.StateSpace(&A, &B1);
  Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
  test::SweepInput in;
  in.lead = 5;
  in.duration = duration - 10;
  return test::Synthesize<1>(A, B, in, nullptr, 0, rate, duration, 0.03, 1);
}

void BM_FitCruiseFirstOrder(benchmark::State& state) {
  const Experiment e = Cruise();
  ModelStructure s;
  for (auto _ : state) benchmark::DoNotOptimize(FitProcessModel({e}, s, {}));
}
BENCHMARK(BM_FitCruiseFirstOrder)->Unit(benchmark::kMillisecond);

void BM_FitHoverSecondOrderDelay(benchmark::State& state) {
  const Experiment e = Hover();
  ModelStructure s;
  s.kind = state.range(0) ? ModelKind::kSecondOrderTied : ModelKind::kSecondOrder;
  s.estimate_delay = true;
  for (auto _ : state) benchmark::DoNotOptimize(FitProcessModel({e}, s, {}));
}
BENCHMARK(BM_FitHoverSecondOrderDelay)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// A first-order rate fit of a 2 kHz log of range(0) seconds, by the solver range(1) (0 streaming,
// 1 dense): the flight of `make_synthetic_log cruise-roll --rate 2000 --duration range(0)`, whose
// log scripts/bench-identify-scale.sh gives SciPy. Cost linear in N: 10x the samples, about 10x
// the time.
void BM_FitCruiseAtScale(benchmark::State& state) {
  // Made once (not timed) and not copied per fit: the fit alone is timed, as SciPy's is.
  static std::map<int, std::vector<Experiment>> logs;
  const int seconds = static_cast<int>(state.range(0));
  if (!logs.count(seconds)) logs[seconds] = {test::CruiseRollFlight(2000, seconds)};
  const std::vector<Experiment>& ex = logs[seconds];
  ModelStructure s;
  FitOptions o;
  o.solver = state.range(1) ? FitSolver::kDense : FitSolver::kStreaming;
  for (auto _ : state) benchmark::DoNotOptimize(FitProcessModel(ex, s, o));
  const auto n = static_cast<double>(ex[0].y.size());
  state.counters["samples"] = n;
  state.counters["samples/s"] = benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_FitCruiseAtScale)
    ->Args({60, 0})
    ->Args({600, 0})
    ->Args({60, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

// The hover model (second order) on the 10-minute 2 kHz flight of `make_synthetic_log hover-roll`:
// range(0) 0 with the delay held at its true 0.1 s, else searched over 0..range(0) ms (0.5 s:
// 1000 samples); range(1) 1 ties the poles (the flight's are equal). The delay search should cost
// at most twice the fit without it, whatever its range.
void BM_FitHoverAtScale(benchmark::State& state) {
  static const std::vector<Experiment> ex = {test::HoverRollFlight(2000, 600)};
  ModelStructure s;
  s.kind = state.range(1) ? ModelKind::kSecondOrderTied : ModelKind::kSecondOrder;
  s.estimate_delay = state.range(0) > 0;
  s.fixed_delay = 0.1;
  FitOptions o;
  if (s.estimate_delay) o.max_delay_s = static_cast<double>(state.range(0)) / 1000.0;
  for (auto _ : state) benchmark::DoNotOptimize(FitProcessModel(ex, s, o));
}
BENCHMARK(BM_FitHoverAtScale)
    ->ArgsProduct({{0, 150, 500}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

// The residual tests of a fit (fit/residuals.h) on the 10-minute 2 kHz cruise flight with its true
// model's output: the noise model, the prewhitened dependence regression, whiteness and the
// correlations; range(0) 1 adds a coloured (AR(1) 0.9) noise, whose whitening the white case skips.
void BM_ResidualTests(benchmark::State& state) {
  static const Experiment e = test::CruiseRollFlight(2000, 600);
  static std::vector<double> yhat_white, y_coloured;
  if (yhat_white.empty()) {
    ModelStructure s;
    yhat_white = SimulateWithEstimatedInitialState(e, s, FirstOrderRate<>{-2.3167, 0.033855, 0.0});
    y_coloured = e.y.ToVector();
    std::mt19937_64 rng(5);
    std::normal_distribution<double> g(0, 0.02);
    double c = 0;
    for (double& v : y_coloured) v += (c = 0.9 * c + g(rng));
  }
  const std::span<const double> y = state.range(0) ? std::span<const double>(y_coloured) : e.y.span();
  ResidualTestOptions o;
  o.h = e.h;
  o.time_scale_s = 0.033855;
  for (auto _ : state) benchmark::DoNotOptimize(AnalyseResiduals({{y, yhat_white, e.u}}, o));
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(e.y.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ResidualTests)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace

BENCHMARK_MAIN();
