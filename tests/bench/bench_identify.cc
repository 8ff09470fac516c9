// In-process speed of the output-error fits on 100 s of 50 Hz data (the whole-process figures,
// and the SciPy comparison, come from scripts/bench-identify.sh).
#include <benchmark/benchmark.h>

#include "../unit/synthetic.h"
#include "fit/estimator.h"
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

Experiment Cruise() {
  Eigen::Matrix<double, 1, 1> A, B1;
  FirstOrderRate<>{-2.3167, 0.033855, 0.0}.StateSpace(&A, &B1);
  Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
  test::SweepInput in;
  in.lead = 5;
  in.duration = 90;
  return test::Synthesize<1>(A, B, in, nullptr, 0, 50, 100, 0.03, 1);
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

}  // namespace

BENCHMARK_MAIN();
