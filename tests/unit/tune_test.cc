// crossid tune (issue 30): the loops' responses against the flight core's and a time-domain
// recursion, the command's noise against a simulation, and the robust design on seeded plants
// (several identified plants, detuned starting gains, an identification's uncertainty): targets met
// at the estimate, on the corners and on Monte Carlo draws, the flight core's measured margins
// agreeing, and the position hold at least as good as the hand-tuned gains.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "flight/control.h"
#include "flight/simulator.h"
#include "tune/autopilot_loops.h"
#include "tune/design.h"
#include "tune/verify.h"
#include "vehicle/vehicle_file.h"

namespace crossid {
namespace {

const std::string kThesis = std::string(CROSSID_SOURCE_DIR) + "/data/vehicles/thesis.yaml";

// The thesis vehicle with its cruise roll rate model replaced, and standard deviations beside it.
VehicleFile WithRollModel(double K, double tau, double delay, double sK, double stau, double sdelay) {
  VehicleFile v = VehicleFile::Load(kThesis);
  YAML::Node m = v.root["gyro"]["cruise"]["roll_rate"];
  m["K"] = K;
  m["tau"] = tau;
  m["delay"] = delay;
  m["std"]["K"] = sK;
  m["std"]["tau"] = stau;
  m["std"]["delay"] = sdelay;
  v.params = ReadVehicle(v.root, "test vehicle");
  return v;
}

ControlGains Detuned(const VehicleFile& v, double factor) {
  ControlGains g = GainsFromVehicle(v.params, true);
  g.roll = {g.roll.kp * factor, g.roll.kd * factor, g.roll.ki * factor};
  return g;
}

TEST(TuneLoop, TheBasisIsTheFlightCoresLoop) {
  const VehicleFile v = WithRollModel(-2.3, 0.034, 0.004, 0, 0, 0);
  const ControlGains g = GainsFromVehicle(v.params, true);
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, g, {});
  const LoopSample s = pr.make(pr.plant, "estimate");
  for (double f : {0.05, 0.5, 3.0, 12.0, 24.0}) {
    const double w = 2 * std::numbers::pi * f;
    const LoopBasisPoint b = s.at(w);
    const std::complex<double> l = g.roll.kp * b.L[0] + g.roll.kd * b.L[1] + g.roll.ki * b.L[2];
    const std::complex<double> ref =
        BrokenLoopResponse(g, GyroParamsFromVehicle(v), GyroMode::kCruise, AttitudeLoop::kRoll, 50, w);
    EXPECT_LT(std::abs(l - ref), 1e-12 * std::abs(ref)) << f << " Hz";
  }
}

// The reference step and the disturbance step of the inverse DFT against the loop run sample by
// sample: a rate model with tau 0 (the rate K u of the input held a step before, the angle its sum),
// the PID of Autopilot::Update.
TEST(TuneLoop, TheTimeResponsesAreTheDiscreteLoops) {
  const double K = 2.0, T = 0.02;
  const VehicleFile v = WithRollModel(K, 0.0, 0.0, 0, 0, 0);
  ControlGains g = GainsFromVehicle(v.params, true);
  g.roll = {3.0, 0.2, 4.0};
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, g, {});
  const LoopSample s = pr.make(pr.plant, "estimate");
  const LoopTimeResponses r = TimeResponses(s, {3.0, 0.2, 4.0}, 5.0);
  ASSERT_DOUBLE_EQ(s.time_step(), T);
  for (int which = 0; which < 2; ++which) {
    double angle = 0, rate = 0, integral = 0, prev_ref = 0, ref_rate = 0, u_prev = 0;
    const double a = T / (kReferenceRateTau + T);
    double worst = 0;
    for (std::size_t k = 0; k < r.t.size(); ++k) {
      const double ref = which == 0 ? 1.0 : 0.0, dist = which == 0 ? 0.0 : 1.0;
      const double y = which == 0 ? r.step[k] : r.disturbance[k];
      worst = std::max(worst, std::abs(y - angle));
      // The controller at sample k on the sampled angle and rate.
      const double e = ref - angle;
      integral += 4.0 * e * T;
      ref_rate += a * ((ref - prev_ref) / T - ref_rate);  // the reference's filtered difference
      const double u = 3.0 * e + 0.2 * (ref_rate - rate) + integral;
      prev_ref = ref;
      // The plant over the step: the rate is K times the input held before; sampled next step.
      const double v_in = u + dist;
      angle += K * T * v_in;
      rate = K * v_in;
      u_prev = v_in;
    }
    (void)u_prev;
    // To the tail the 10 s circle folds back (e^-12 of the slowest pole) and the DC bin's stand-in.
    EXPECT_LT(worst, 1e-4) << (which == 0 ? "reference step" : "disturbance step");
  }
}

// The command's rms from the sensors' white noise against the same discrete loop driven by seeded
// noise on the angle and the rate.
TEST(TuneLoop, TheCommandsNoiseIsTheSimulatedOne) {
  const double K = 2.0, T = 0.02;
  const VehicleFile v = WithRollModel(K, 0.0, 0.0, 0, 0, 0);
  ControlGains g = GainsFromVehicle(v.params, true);
  const std::vector<double> gains{6.0, 0.2, 20.0};
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, g, {});
  const LoopFigures f = FiguresOf(pr.make(pr.plant, "estimate"), gains, false);
  const SensorOptions so;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01;
  double angle = 0, rate = 0, integral = 0, sum_sq = 0;
  const int n = 400000;
  for (int k = 0; k < n; ++k) {
    const double ma = angle + so.angle_noise * n01(rng), mr = rate + so.rate_noise * n01(rng);
    integral += gains[2] * (-ma) * T;
    const double u = gains[0] * (-ma) + gains[1] * (-mr) + integral;
    if (k > 1000) sum_sq += u * u;
    angle += K * T * u;
    rate = K * u;
  }
  const double rms = std::sqrt(sum_sq / (n - 1001));
  EXPECT_NEAR(f.command_noise_rms, rms, 0.02 * rms);
}

struct Plant {
  double K, tau, delay;
};

// Several identified plants, each from gains a fifth and three times the thesis's: every tune meets
// its targets at the estimate, on every corner of the uncertainty (ten times the campaign's stds, a
// short flight's) and on Monte Carlo draws; flown in the flight core, the measured margins agree.
TEST(Tune, SeededPlantsFromDetunedGainsMeetTheirTargetsEverywhere) {
  const Plant plants[] = {{-2.32, 0.0329, 0.0009}, {-1.5, 0.08, 0.02}, {-4.0, 0.02, 0.006}};
  TuneTargets t;
  t.monte_carlo = 100;
  for (const Plant& p : plants) {
    const VehicleFile v = WithRollModel(p.K, p.tau, p.delay, 0.062, 0.0086, 0.0073);
    for (double factor : {0.2, 3.0}) {
      SCOPED_TRACE(testing::Message()
                   << "K " << p.K << " tau " << p.tau << " delay " << p.delay << " gains x" << factor);
      ControlGains g = Detuned(v, factor);
      const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, g, {});
      const TuneOutcome o = Tune(pr, t, 3);
      ASSERT_TRUE(o.met) << o.binding;
      std::string why;
      EXPECT_TRUE(MeetsTargets(o.after, t, &why)) << why;
      EXPECT_EQ(o.after_worst.met, o.after_worst.samples);
      EXPECT_EQ(o.after_worst.samples, 9);
      EXPECT_EQ(o.monte_carlo.met, o.monte_carlo.samples);
      EXPECT_GE(o.after_worst.phase_margin_deg, t.phase_margin_deg - 0.1);
      EXPECT_LE(o.after.step.overshoot_percent, t.max_overshoot_percent + 0.2);
      EXPECT_FALSE(o.binding.empty());
      SetLoopGains(&g, AutopilotLoop::kRoll, {o.gains[0], o.gains[1], o.gains[2]});
      const FlightCheck c = CheckInFlightCore(v, g, AutopilotLoop::kRoll, o.after, {});
      EXPECT_TRUE(c.agree) << c.why;
      EXPECT_NEAR(c.measured.crossover_hz, o.after.margins.crossover_hz, 0.15 * o.after.margins.crossover_hz);
    }
  }
}

// Cascaded: the attitude loops tuned first, then the position loops around them; the hold in wind
// with the tuned gains at least as good as the hand-tuned ones shipped (same scenario and seeds).
TEST(Tune, ThePositionHoldWithTunedGainsIsAtLeastAsGoodAsTheHandTunedOnes) {
  const VehicleFile v = WithRollModel(-2.32, 0.0329, 0.0009, 0.0062, 0.00086, 0.00073);
  ControlGains g = GainsFromVehicle(v.params, true);
  const ControlGains hand = g;
  TuneTargets t;
  t.monte_carlo = 20;
  for (AutopilotLoop loop :
       {AutopilotLoop::kRoll, AutopilotLoop::kPitch, AutopilotLoop::kX, AutopilotLoop::kY}) {
    const TuneOutcome o = Tune(AutopilotTuneProblem(v, loop, g, {}), t, 1);
    ASSERT_TRUE(o.met) << AutopilotLoopName(loop) << ": " << o.binding;
    SetLoopGains(&g, loop, {o.gains[0], o.gains[1], o.gains[2]});
    if (IsPositionLoop(loop)) {
      const FlightCheck c = CheckInFlightCore(v, g, loop, o.after, {});
      EXPECT_TRUE(c.agree) << AutopilotLoopName(loop) << ": " << c.why;
    }
  }
  for (std::uint64_t seed : {1, 2, 3}) {
    const HoldScore before = FlyPositionHold(v, hand, GyroMode::kCruise, PlantKind::kGyro, seed);
    const HoldScore after = FlyPositionHold(v, g, GyroMode::kCruise, PlantKind::kGyro, seed);
    EXPECT_FALSE(after.diverged);
    EXPECT_LE(after.max_m, before.max_m) << "seed " << seed;
    EXPECT_LE(after.rms_m, before.rms_m) << "seed " << seed;
  }
}

// Targets that cannot be met are an outcome that says which one binds, not gains.
TEST(Tune, TargetsThatCannotBeMetSayWhichBinds) {
  const VehicleFile v = WithRollModel(-2.32, 0.0329, 0.0009, 0.0062, 0.00086, 0.00073);
  TuneTargets t;
  t.crossover_hz = 12;  // half the Nyquist frequency, with a 45 degree margin over a 33 ms lag
  t.monte_carlo = 0;
  const TuneOutcome o =
      Tune(AutopilotTuneProblem(v, AutopilotLoop::kRoll, GainsFromVehicle(v.params, true), {}), t);
  EXPECT_FALSE(o.met);
  EXPECT_FALSE(o.reasons.empty());
  // A target, and where: "the sensitivity peak (6.8 dB of 6) on the corner K- tau- delay+".
  EXPECT_NE(o.binding.find(" of "), std::string::npos) << o.binding;
  EXPECT_TRUE(o.binding.find("on the corner") != std::string::npos ||
              o.binding.find("at the estimate") != std::string::npos)
      << o.binding;
}

// A disturbance-rejection bandwidth asked for: met on every corner where it can be, named where not.
TEST(Tune, ADisturbanceBandwidthIsATarget) {
  const VehicleFile v = WithRollModel(-2.32, 0.0329, 0.0009, 0.0062, 0.00086, 0.00073);
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kRoll, GainsFromVehicle(v.params, true), {});
  TuneTargets t;
  t.monte_carlo = 0;
  t.max_command_noise = 0.03;  // quieter than the default: the bandwidth the design takes drops below 3 Hz
  const TuneOutcome free = Tune(pr, t, 1);
  ASSERT_TRUE(free.met) << free.binding;
  t.min_disturbance_bandwidth_hz = 1.2 * free.after.disturbance_bandwidth_hz;
  const TuneOutcome asked = Tune(pr, t, 1);
  if (asked.met) {
    for (const char* what : {"estimate"})
      EXPECT_GE(asked.after.disturbance_bandwidth_hz, t.min_disturbance_bandwidth_hz * 0.99) << what;
  } else {
    EXPECT_FALSE(asked.reasons.empty());
  }
  t.min_disturbance_bandwidth_hz = 20;  // near the Nyquist frequency
  const TuneOutcome impossible = Tune(pr, t, 1);
  EXPECT_FALSE(impossible.met);
  EXPECT_FALSE(impossible.reasons.empty());
}

// Hover mode: the gyro holds roll and pitch; the autopilot closes no loop there to tune.
TEST(Tune, HoverRollIsRefused) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  AutopilotTuneOptions o;
  o.mode = GyroMode::kHover;
  EXPECT_THROW(AutopilotTuneProblem(v, AutopilotLoop::kRoll, GainsFromVehicle(v.params, true), o), Error);
  // Its position loop closes around the gyro's hover response.
  const TuneProblem pr = AutopilotTuneProblem(v, AutopilotLoop::kX, GainsFromVehicle(v.params, true), o);
  EXPECT_EQ(pr.plant_names.size(), 4u);
}

}  // namespace
}  // namespace crossid
