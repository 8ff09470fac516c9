// crossid tune's design (issue 30) at the sizes users have: one loop of chapter 4's autopilot with an
// identification's uncertainty (the estimate and 8 corners, 200 Monte Carlo draws after), its
// position loop around it, and a firmware's rate loop (ArduPilot's AC_PID at 400 Hz around a P2D
// process model, 16 corners). scripts/bench-tune.sh runs these beside the SciPy peer.
#include <benchmark/benchmark.h>

#include "flight/control.h"
#include "tune/autopilot_loops.h"
#include "tune/design.h"
#include "tune/firmware_loops.h"
#include "vehicle/vehicle_file.h"

namespace crossid {
namespace {

VehicleFile Vehicle() {
  VehicleFile v = VehicleFile::Load(std::string(CROSSID_SOURCE_DIR) + "/data/vehicles/thesis.yaml");
  YAML::Node m = v.root["gyro"]["cruise"]["roll_rate"];
  m["K"] = -2.32;
  m["tau"] = 0.0329;
  m["delay"] = 0.0009;
  m["std"]["K"] = 0.0062;
  m["std"]["tau"] = 0.00086;
  m["std"]["delay"] = 0.00073;
  v.params = ReadVehicle(v.root, "bench");
  return v;
}

void BM_TuneAttitudeRoll(benchmark::State& s) {
  const VehicleFile v = Vehicle();
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, GainsFromVehicle(v.params, true), {});
  for (auto _ : s) benchmark::DoNotOptimize(Tune(pr, TuneTargets{}, 1));
}

void BM_TunePositionY(benchmark::State& s) {
  const VehicleFile v = Vehicle();
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kY, GainsFromVehicle(v.params, true), {});
  for (auto _ : s) benchmark::DoNotOptimize(Tune(pr, TuneTargets{}, 1));
}

void BM_TuneArduPilotRate(benchmark::State& s) {
  Dataset log;
  log.set_source("bench.log");
  for (const auto& [k, x] : std::vector<std::pair<const char*, const char*>>{{"ap_ATC_RAT_RLL_P", "0.135"},
                                                                             {"ap_ATC_RAT_RLL_I", "0.135"},
                                                                             {"ap_ATC_RAT_RLL_D", "0.0036"},
                                                                             {"ap_ATC_RAT_RLL_FLTT", "20"},
                                                                             {"ap_ATC_RAT_RLL_FLTD", "20"},
                                                                             {"ap_ATC_RAT_RLL_IMAX", "0.5"}})
    log.metadata().Set(k, x);
  ProcessP2<> m;
  m.K = 28, m.Tp1 = 0.62, m.Tp2 = 0.024, m.Td = 0.0077;
  const TuneProblem pr = FirmwareTuneProblem(FirmwareRateLoopOf(log, 0, 1 / 400.0), m,
                                             {0.03, 0.0008, 0.00007, 0.00005}, 0.01, "roll");
  TuneTargets t;
  t.monte_carlo = static_cast<int>(s.range(0));
  for (auto _ : s) benchmark::DoNotOptimize(Tune(pr, t, 1));
}

// One evaluation of every figure of one sample (what the design's residuals cost, a time response
// included).
void BM_FiguresOfOneSample(benchmark::State& s) {
  const VehicleFile v = Vehicle();
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, GainsFromVehicle(v.params, true), {});
  const LoopSample sample = pr.make(pr.plant, "estimate");
  for (auto _ : s) benchmark::DoNotOptimize(FiguresOf(sample, {10.6, 0.61, 59.0}, true));
}

BENCHMARK(BM_TuneAttitudeRoll)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TunePositionY)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TuneArduPilotRate)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FiguresOfOneSample)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace crossid

BENCHMARK_MAIN();
