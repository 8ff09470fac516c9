#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "common/error.h"
#include "controller/thesis_autopilot.h"
#include "flight/control.h"
#include "flight/full_model.h"
#include "flight/gyro_plant.h"
#include "flight/simulator.h"
#include "frequency/margins.h"
#include "frequency/response.h"
#include "log/log_writer.h"

namespace crossid {
namespace {

const std::string kThesis = std::string(CROSSID_SOURCE_DIR) + "/data/vehicles/thesis.yaml";

FullModelConstants Thesis() { return FullConstantsFromVehicle(VehicleFile::Load(kThesis)); }

FullState<double> Integrate(FullState<double> x, const Eigen::Vector4d& m, const FullModelConstants& c,
                            double T, const Eigen::Vector3d& wind = {0, 0, 0}) {
  const double h = 0.002;
  for (int i = 0; i < static_cast<int>(T / h); ++i) {
    auto f = [&](const FullState<double>& s) { return FullDerivative<double>(s, m, wind, c); };
    const auto k1 = f(x), k2 = f(x + h / 2 * k1), k3 = f(x + h / 2 * k2), k4 = f(x + h * k3);
    x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return x;
}

TEST(FullModel, TheTrimmedVehicleStaysInHover) {
  const FullModelConstants c = Thesis();
  FullState<double> x = FullState<double>::Zero();
  x(FullIndex::kPos + 2) = -2.3;
  const FullState<double> y = Integrate(x, Eigen::Vector4d::Constant(c.motor_trim), c, 10.0);
  EXPECT_LT((y - x).norm(), 1e-9);
  Eigen::Vector3d acc;
  FullDerivative<double>(x, Eigen::Vector4d::Constant(c.motor_trim), Eigen::Vector3d::Zero(), c, &acc);
  EXPECT_LT(acc.norm(), 1e-12);  // the log's acz is 0 in hover (ERRATA eq. 3.22)
}

TEST(FullModel, APureYawTorqueOnlyYaws) {
  const FullModelConstants c = Thesis();
  const FullState<double> x = FullState<double>::Zero();
  // Motors 1 and 3 up, 2 and 4 down by the same amount: no net thrust, roll or pitch torque.
  const Eigen::Vector4d m = MixCross(c.motor_trim, 0.0, 0.0, 0.05);
  const FullState<double> y = Integrate(x, m, c, 2.0);
  EXPECT_GT(y(FullIndex::kRate + 2), 0.1);  // it yaws right
  EXPECT_LT(std::abs(y(FullIndex::kRate)), 1e-12);
  EXPECT_LT(std::abs(y(FullIndex::kRate + 1)), 1e-12);
  EXPECT_LT(y.segment<3>(FullIndex::kPos).norm(), 1e-9);
  // Eq. 3.23 by hand: r(t) = d/Jzz * K_v * 4 * 0.05 * (t - tau (1 - e^(-t/tau))).
  const double t = 2.0, tau = c.tau_f;
  const double r = c.d / c.Jzz * c.K_v * 0.2 * (t - tau * (1 - std::exp(-t / tau)));
  EXPECT_NEAR(y(FullIndex::kRate + 2), r, 1e-6);
}

TEST(FullModel, MixerTimesItsInverseIsIdentity) {
  const Eigen::Matrix4d M = CrossMixerMatrix();
  EXPECT_LT((M * M.inverse() - Eigen::Matrix4d::Identity()).norm(), 1e-14);
  EXPECT_LT((M.transpose() * M - 4 * Eigen::Matrix4d::Identity()).norm(), 1e-14);  // orthogonal columns
  // The roll command makes roll torque only (eq. 3.11), the pitch command pitch torque (3.12).
  FullModelConstants c = Thesis();
  FullState<double> x = FullState<double>::Zero();
  const Eigen::Vector4d roll = MixCross(0.0, 0.1, 0.0, 0.0);
  for (int i = 0; i < 4; ++i) x(FullIndex::kThrust + i) = c.K_f * roll(i);
  double thrust;
  Eigen::Vector3d tau;
  RotorForces(x, c, &thrust, &tau);
  EXPECT_NEAR(thrust, c.mass * c.gravity, 1e-12);
  EXPECT_NEAR(tau(0), std::sqrt(2.0) / 2 * c.arm * 4 * c.K_f * 0.1, 1e-12);
  EXPECT_NEAR(tau(1), 0, 1e-12);
}

TEST(FullModel, FreeFallIsG) {
  const FullModelConstants c = Thesis();
  FullState<double> x = FullState<double>::Zero();
  for (int i = 0; i < 4; ++i) x(FullIndex::kThrust + i) = -c.mass * c.gravity / 4;  // rotors stopped
  Eigen::Vector3d acc;
  const FullState<double> dx =
      FullDerivative<double>(x, Eigen::Vector4d::Constant(-1.0), Eigen::Vector3d::Zero(), c, &acc);
  EXPECT_NEAR(dx(FullIndex::kVel + 2), c.gravity, 1e-12);
  EXPECT_NEAR(acc(2), c.gravity, 1e-12);
}

TEST(FullModel, WindPushesThroughDrag) {
  const FullModelConstants c = Thesis();
  const FullState<double> x = FullState<double>::Zero();
  const FullState<double> dx =
      FullDerivative<double>(x, Eigen::Vector4d::Constant(c.motor_trim), Eigen::Vector3d(2, 0, 0), c);
  EXPECT_NEAR(dx(FullIndex::kVel), c.drag * 2 * 2 / c.mass, 1e-6);  // eq. 3.6: (1/2) rho C_d |v| v
}

TEST(FullModel, CompilesAndDifferentiatesWithJets) {
  using J = ceres::Jet<double, 4>;
  const FullModelConstants c = Thesis();
  FullState<J> x = FullState<J>::Zero();
  x(FullIndex::kEul) = J(0.1, 0);
  Eigen::Matrix<J, 4, 1> m;
  for (int i = 0; i < 4; ++i) m(i) = J(c.motor_trim + 0.01 * i, 1 + (i % 3));
  const FullState<J> dx = FullDerivative<J>(x, m, Eigen::Matrix<J, 3, 1>::Zero(), c);
  // d(v_dot)/d(phi) against a finite difference.
  FullState<double> xd = FullState<double>::Zero();
  Eigen::Vector4d md;
  for (int i = 0; i < 4; ++i) md(i) = c.motor_trim + 0.01 * i;
  xd(FullIndex::kEul) = 0.1 + 1e-7;
  const double up = FullDerivative<double>(xd, md, Eigen::Vector3d::Zero(), c)(FullIndex::kVel + 1);
  xd(FullIndex::kEul) = 0.1 - 1e-7;
  const double dn = FullDerivative<double>(xd, md, Eigen::Vector3d::Zero(), c)(FullIndex::kVel + 1);
  EXPECT_NEAR(dx(FullIndex::kVel + 1).v[0], (up - dn) / 2e-7, 1e-6);
}

TEST(GyroPlant, HoverModelFollowsEq324WithItsDelay) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  GyroPlantParams p = GyroParamsFromVehicle(v);
  GyroPlant plant(p, GyroMode::kHover);
  plant.Reset({0, 0, 0}, 0);
  GyroInputs u{p.ua0 + 0.1, p.ue0, p.uth0, p.ur0};
  // Before the delay has passed nothing moves; long after, phi = phi0 + K * 0.1.
  for (int k = 0; k < 4; ++k) plant.Step(u, 0.02, {0, 0, 0});
  EXPECT_NEAR(plant.state().eul(0), p.phi0, 1e-12);
  for (int k = 0; k < 150; ++k) plant.Step(u, 0.02, {0, 0, 0});
  EXPECT_NEAR(plant.state().eul(0), p.phi0 + p.hover_roll.K * 0.1, 1e-6);
}

// A stick moving linearly between ticks (the simulated pilot's, docs/flight-core.md): the cruise
// roll rate is exactly the first-order model's response to that ramp, p(t) = K (a (t - tau (1 -
// e^(-t / tau)))) for u - u0 = a t, over every substep, the last one of each tick included (it
// had held the input at its value a quarter tick earlier).
TEST(GyroPlant, FollowsALinearStickExactly) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  GyroPlantParams p = GyroParamsFromVehicle(v);
  GyroPlant plant(p, GyroMode::kCruise);
  plant.Reset({0, 0, 0}, 0);
  const double a = 0.5, dt = 0.02, K = p.cruise_roll_rate.K, tau = p.cruise_roll_rate.tau;
  for (int k = 0; k < 10; ++k) {
    const double t0 = k * dt;
    const GyroPlant::InputSignal stick = [&](double t) {
      return GyroInputs{p.ua0 + a * t, p.ue0, p.uth0, p.ur0};
    };
    plant.Step(GyroInputs{p.ua0 + a * t0, p.ue0, p.uth0, p.ur0}, dt, {0, 0, 0}, 0.005, stick);
    const double t = t0 + dt;
    // RK4 over 5 ms substeps of a 34 ms lag: 1e-7; the held last substep was off by 4e-4.
    EXPECT_NEAR(plant.state().rate(0), K * a * (t - tau * (1 - std::exp(-t / tau))), 1e-6) << "tick " << k;
  }
}

TEST(Pid, AntiWindupAndBumpless) {
  PidLimits l;
  l.out_min = -0.2;
  l.out_max = 0.2;
  Pid pid(PidGains{1.0, 0.0, 10.0}, l);                 // kp, kd, ki
  for (int i = 0; i < 500; ++i) pid.Update(1.0, 0.02);  // saturated for 10 s
  EXPECT_DOUBLE_EQ(pid.last_output(), 0.2);
  // Error reversal: the output leaves saturation at once (no wound-up integrator to unwind).
  EXPECT_LT(pid.Update(-0.5, 0.02), 0.0);
  Pid b(PidGains{2.0, 0.5, 0.1}, PidLimits{});
  b.Preset(0.13, 0.02, 0.0);
  EXPECT_NEAR(b.Update(0.02, 0.02, 0.0), 0.13, 1e-3);
  EXPECT_EQ(b.Update(NAN, 0.02), b.last_output());  // never acts on garbage
}

class ClosedLoop : public ::testing::Test {
 protected:
  SimResult Fly(Scenario s, GyroMode m, PlantKind p, bool tuned = true, std::uint64_t seed = 1) {
    SimOptions o;
    o.scenario = s;
    o.gyro_mode = m;
    o.plant = p;
    o.seed = seed;
    o.wind = DefaultWind();
    o.tuned_gains = tuned;
    return Simulate(VehicleFile::Load(kThesis), o);
  }
};

TEST_F(ClosedLoop, PositionHoldWithinOneMetreFor120sInTheDefaultWind) {
  for (PlantKind p : {PlantKind::kGyro, PlantKind::kFull}) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      const SimResult r = Fly(Scenario::kPositionHold, GyroMode::kCruise, p, true, seed);
      EXPECT_FALSE(r.summary.diverged);
      EXPECT_GE(r.summary.duration, 120.0);
      EXPECT_LT(r.summary.max_position_error_m, 1.0) << "seed " << seed;  // Figure 4.11
    }
  }
}

TEST_F(ClosedLoop, Table41PositionGainsDoNotHold) {
  // Our finding, stated in docs/flight-core.md: with Table 4.1's x / y gains (SI reading) the
  // position wanders off; the tuned gains hold it.
  const SimResult r = Fly(Scenario::kPositionHold, GyroMode::kCruise, PlantKind::kGyro, false);
  EXPECT_GT(r.summary.max_position_error_m, 5.0);
}

TEST_F(ClosedLoop, AttitudeRegulationWithinFourDegrees) {
  for (PlantKind p : {PlantKind::kGyro, PlantKind::kFull}) {
    const SimResult r = Fly(Scenario::kAttitudeRegulation, GyroMode::kCruise, p);
    EXPECT_LT(r.summary.max_attitude_error_deg, 4.0);  // Figure 4.8, with Table 4.1's attitude gains
  }
}

TEST_F(ClosedLoop, AttitudeTrackingOfTheSinusoid) {
  const SimResult cruise = Fly(Scenario::kAttitudeTracking, GyroMode::kCruise, PlantKind::kGyro);
  const SimResult hover = Fly(Scenario::kAttitudeTracking, GyroMode::kHover, PlantKind::kGyro);
  EXPECT_LT(cruise.summary.rms_attitude_error_deg, 1.5);  // Figures 4.5, 4.9
  EXPECT_LT(cruise.summary.max_attitude_error_deg, 3.0);
  // The hover mode's 0.1 s delay tracks worse (section 4.4.1), as the thesis found.
  EXPECT_GT(hover.summary.rms_attitude_error_deg, cruise.summary.rms_attitude_error_deg);
}

TEST_F(ClosedLoop, DeterministicForASeed) {
  const SimResult a = Fly(Scenario::kChirpRoll, GyroMode::kHover, PlantKind::kFull, true, 7);
  const SimResult b = Fly(Scenario::kChirpRoll, GyroMode::kHover, PlantKind::kFull, true, 7);
  EXPECT_EQ(FormatLog(a.log), FormatLog(b.log));  // NaN columns compare as text
  const SimResult c = Fly(Scenario::kChirpRoll, GyroMode::kHover, PlantKind::kFull, true, 8);
  EXPECT_NE(a.log.Get("phi"), c.log.Get("phi"));
}

// The autopilot's roll loop as the simulator flies it, measured from the sweep the attitude-sweep
// scenario adds to the controller's output (perfect sensors, no wind), against BrokenLoopResponse
// of the vehicle file: L = -H(d -> ctl_ua) / H(d -> ua), at the 50 Hz of the thesis and at 200 Hz.
// A rate model written with tau 0 (the gain with a delay identify writes for a lag below one
// sample, issue 28): the rate is K (u - u0) once the delay has passed, at once, and the roll angle
// its integral; the hover yaw rate likewise. The lag of a tenth of a millisecond it stands for
// gives the same to within that lag.
TEST(GyroPlant, ARateModelWithTauZeroFollowsItsDelayedInputAtOnce) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  GyroPlantParams p = GyroParamsFromVehicle(v);
  p.cruise_roll_rate = {-2.3, 0.0, 0.03};
  GyroPlantParams q = p;
  q.cruise_roll_rate.tau = 1e-4;
  GyroPlant plant(p, GyroMode::kCruise), lag(q, GyroMode::kCruise);
  plant.Reset({0, 0, 0}, 0);
  lag.Reset({0, 0, 0}, 0);
  const GyroInputs u{p.ua0 + 0.1, p.ue0, p.uth0, p.ur0};
  auto step = [&] {
    plant.Step(u, 0.02, {0, 0, 0});
    lag.Step(u, 0.02, {0, 0, 0}, 0.5e-4);
  };
  step();
  EXPECT_EQ(plant.state().rate(0), 0.0);  // 20 ms: the delay has not passed
  step();
  EXPECT_NEAR(plant.state().rate(0), -0.23, 1e-12);
  // The angle: the rate's integral from 30 ms on (q = r = 0: phi' = p).
  EXPECT_NEAR(plant.state().eul(0) - p.phi0, -0.23 * 0.01, 1e-12);
  for (int k = 0; k < 25; ++k) step();
  // The lag trails by tau: K (u - u0) tau in angle.
  EXPECT_NEAR(plant.state().eul(0) - lag.state().eul(0), -0.23 * 1e-4, 0.23 * 1e-4 * 0.01);
  GyroPlantParams h = GyroParamsFromVehicle(v);
  h.hover_yaw_rate = {-4.8, 0.0, 0.0};
  GyroPlant hover(h, GyroMode::kHover);
  hover.Reset({0, 0, 0}, 0);
  hover.Step(GyroInputs{h.ua0, h.ue0, h.uth0, h.ur0 + 0.05}, 0.02, {0, 0, 0});
  EXPECT_NEAR(hover.state().rate(2), -0.24, 1e-9);
}

// The broken loop of a rate model with tau 0 is the limit of its first order's as tau -> 0.
TEST(BrokenLoop, ARateModelWithTauZeroIsTheLimitOfTheFirstOrder) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  const ControlGains g = GainsFromVehicle(v.params, true);
  GyroPlantParams zero = GyroParamsFromVehicle(v), small = zero;
  zero.cruise_roll_rate = {-2.3, 0.0, 0.01};
  small.cruise_roll_rate = {-2.3, 1e-6, 0.01};
  for (double f : {0.1, 1.0, 5.0, 20.0}) {
    const double w = 2 * std::numbers::pi * f;
    const std::complex<double> a = BrokenLoopResponse(g, zero, GyroMode::kCruise, AttitudeLoop::kRoll, 50, w),
                               b = BrokenLoopResponse(g, small, GyroMode::kCruise, AttitudeLoop::kRoll, 50,
                                                      w);
    EXPECT_LT(std::abs(a - b), 1e-3 * std::abs(b)) << f << " Hz: " << a << " vs " << b;
  }
}

TEST(BrokenLoop, TheSimulatedLoopIsTheVehicleFilesController) {
  const VehicleFile v = VehicleFile::Load(kThesis);
  for (const double rate : {50.0, 200.0}) {
    SCOPED_TRACE(rate);
    SimOptions o;
    o.scenario = Scenario::kAttitudeSweep;
    o.gyro_mode = GyroMode::kCruise;
    o.rate_hz = rate;
    o.sensors.noiseless = true;
    const SimResult r = Simulate(v, o);
    const Dataset d = r.log.Slice(10, 130);
    const auto& u = d.Get("ctl_ua");
    const auto& w = d.Get("ua");
    std::vector<double> inj(u.size());
    for (std::size_t k = 0; k < u.size(); ++k) inj[k] = w[k] - u[k];
    CompositeOptions co;
    co.f_max_hz = 0.35 * rate;
    const FrequencyResponseEstimate to_u = CompositeFrequencyResponse({{inj, u}}, rate, co);
    const FrequencyResponseEstimate to_v = CompositeFrequencyResponse({{inj, w}}, rate, co);
    const ControlGains g = GainsFromVehicle(v.params, true);
    const GyroPlantParams gp = GyroParamsFromVehicle(v);
    FrequencyResponseEstimate measured = ClosedLoopResponse(to_v, to_u), model = measured;
    double worst = 0, worst_f = 0;
    for (std::size_t k = 0; k < measured.freq_hz.size(); ++k) {
      const double f = measured.freq_hz[k];
      measured.h[k] = -measured.h[k];
      model.h[k] =
          BrokenLoopResponse(g, gp, GyroMode::kCruise, AttitudeLoop::kRoll, rate, 2 * std::numbers::pi * f);
      model.coherence[k] = 1;
      if (f < 0.3) continue;  // below the sweep's first seconds
      const double e = std::abs(measured.h[k] / model.h[k] - 1.0);
      if (e > worst) worst = e, worst_f = f;
    }
    EXPECT_LT(worst, 0.05) << "at " << worst_f << " Hz";
    const LoopMargins mm = BrokenLoopMargins(measured), pm = BrokenLoopMargins(model);
    EXPECT_NEAR(mm.crossover_hz, pm.crossover_hz, 0.01 * pm.crossover_hz);
    EXPECT_NEAR(mm.phase_margin_deg, pm.phase_margin_deg, 1.0);
  }
  // Hover roll: the gyro holds the angle, the autopilot closes no loop.
  EXPECT_THROW(BrokenLoopResponse(GainsFromVehicle(v.params, true), GyroParamsFromVehicle(v),
                                  GyroMode::kHover, AttitudeLoop::kRoll, 50, 1.0),
               Error);
  EXPECT_THROW(ParseAttitudeLoop("elevator"), Error);
}

TEST(Simulator, RefusesWhatItCannotFly) {
  EXPECT_THROW(ParseScenario("barrel-roll"), Error);
  VehicleFile v = VehicleFile::Parse("vehicle: {mass: 1}\n", "thin.yaml");
  SimOptions o;
  EXPECT_THROW(Simulate(v, o), Error);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The chapter 4 attitude loop as the closed-loop fit takes it (controller/thesis_autopilot.h) is the
// flight core's Pid as Autopilot::Update runs it in cruise mode (kd on the reference's rate less the
// measured rate, the sign of the gyro's gain), the attitude the measured rate's integral, below the
// limits: equal to 1e-12 on random references and rates.
TEST(ThesisAttitudeLoop, IsTheAutopilotsPid) {
  const PidGains g = AttitudeGainsFromTable(PidGains{50, 10, 0.02});
  const double h = 0.02, sign = -1;
  const LinearLoopController c = ThesisAttitudeLoop(g.kp, g.ki, g.kd, sign, h, "roll");
  ASSERT_EQ(c.free_states(), 2);
  PidLimits wide;
  wide.out_min = -1e9;
  wide.out_max = 1e9;
  Pid pid(g, wide);
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 0.02);
  const double i0 = 0.01, att0 = 0.03, r0 = 0.02, y0 = -0.1;
  Eigen::VectorXd v(4);
  v << r0, y0, i0, att0;
  Eigen::VectorXd x = c.X0 * v;
  // The Pid's integral starts at i0: one Preset of an output with no error and no rate.
  pid.Preset(i0, 0.0, 0.0);
  double att = att0, last_y = y0, last_r = r0, worst = 0;
  for (int k = 0; k < 500; ++k) {
    const double r = k == 0 ? r0 : 0.05 * std::sin(0.1 * k) + n(rng), y = k == 0 ? y0 : n(rng) * 10;
    const Eigen::Vector2d in(r, y);
    const double u = (c.C * x + c.D * in)(0);
    x = c.A * x + c.B * in;
    if (k > 0) att += h * 0.5 * (y + last_y);
    const double reference_rate = k == 0 ? 0.0 : (r - last_r) / h;
    last_y = y;
    last_r = r;
    worst = std::max(worst, std::abs(u - sign * pid.Update(r - att, h, reference_rate - y)));
  }
  EXPECT_LT(worst, 1e-12);
}

}  // namespace
}  // namespace crossid
