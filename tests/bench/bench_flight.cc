// The flight core against the clock (target: the full model with its controllers at least
// 5000 times faster than real time on one core).
#include <benchmark/benchmark.h>

#include <string>

#include "flight/simulator.h"

namespace {

using namespace crossid;

const VehicleFile& Thesis() {
  static const VehicleFile v =
      VehicleFile::Load(std::string(CROSSID_SOURCE_DIR) + "/data/vehicles/thesis.yaml");
  return v;
}

void Fly(benchmark::State& state, Scenario s, PlantKind p) {
  SimOptions o;
  o.scenario = s;
  o.gyro_mode = GyroMode::kCruise;
  o.plant = p;
  o.wind = DefaultWind();
  double simulated = 0;
  for (auto _ : state) {
    SimResult r = Simulate(Thesis(), o);
    simulated += r.summary.duration;
    benchmark::DoNotOptimize(r);
  }
  state.counters["x_realtime"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}

void BM_PositionHoldFullModel(benchmark::State& s) { Fly(s, Scenario::kPositionHold, PlantKind::kFull); }
void BM_PositionHoldGyroPlant(benchmark::State& s) { Fly(s, Scenario::kPositionHold, PlantKind::kGyro); }
void BM_ChirpRollFullModel(benchmark::State& s) { Fly(s, Scenario::kChirpRoll, PlantKind::kFull); }
BENCHMARK(BM_PositionHoldFullModel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PositionHoldGyroPlant)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ChirpRollFullModel)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
