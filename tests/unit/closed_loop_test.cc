// The closed-loop fit through the known controller (fit/closed_loop.h) and ArduPilot's rate PID as a
// model (controller/ardupilot_rate.h): the PID against hand-computed loops, its linear form against
// the PID itself, and seeded closed-loop flights whose measurement noise enters the loop, made here by
// a generator of their own (the continuous plant integrated by RK4 between the controller's samples,
// the PID written out again), on which the direct method is biased and the closed-loop one is not.
#include "fit/closed_loop.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "controller/ardupilot_rate.h"
#include "controller/px4_rate.h"
#include "flight/process_flight.h"
#include "frequency/fit.h"

namespace crossid {
namespace {

ArduPilotRateGains Gains() {
  ArduPilotRateGains g;
  g.axis = "RLL";
  g.P = 0.135;
  g.I = 0.135;
  g.D = 0.0036;
  g.FF = 0.05;
  g.IMAX = 0.5;
  g.FLTT = 20;
  g.FLTE = 0;
  g.FLTD = 20;
  g.angle_P = 4.5;
  return g;
}

TEST(ArduPilotRate, ReadsTheGainsAndNamesWhatIsAbsent) {
  const std::vector<std::pair<std::string, double>> params{
      {"ATC_RAT_RLL_P", 0.1},   {"ATC_RAT_RLL_I", 0.2}, {"ATC_RAT_RLL_D", 0.003}, {"ATC_RAT_RLL_FLTD", 30},
      {"ATC_RAT_RLL_P", 0.135}, {"ATC_ANG_RLL_P", 4.5}, {"SCHED_LOOP_RATE", 400}};
  const ArduPilotRateGains g = ArduPilotRateGainsFromParameters(params, 0, "a.bin");
  EXPECT_DOUBLE_EQ(g.P, 0.135);  // the last value of a name
  EXPECT_DOUBLE_EQ(g.I, 0.2);
  EXPECT_DOUBLE_EQ(g.FLTD, 30);
  EXPECT_DOUBLE_EQ(g.angle_P, 4.5);
  EXPECT_DOUBLE_EQ(g.loop_hz, 400);
  EXPECT_EQ(g.absent, (std::vector<std::string>{"ATC_RAT_RLL_FF", "ATC_RAT_RLL_D_FF", "ATC_RAT_RLL_IMAX",
                                                "ATC_RAT_RLL_FLTT", "ATC_RAT_RLL_FLTE"}));
  EXPECT_NE(g.Describe().find("not in the log, taken as 0: ATC_RAT_RLL_FF"), std::string::npos);
  try {
    ArduPilotRateGainsFromParameters(params, 1, "a.bin");
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("a.bin: the log holds no ATC_RAT_PIT_P"), std::string::npos)
        << e.what();
  }
}

TEST(ArduPilotRate, OneLoopByHand) {
  const ArduPilotRateGains g = Gains();
  const double dt = 0.0025;
  AcPidState s;
  // The first loop resets the filters: T = target, E = T - y, no derivative.
  AcPidTerms t = StepAcPid(g, dt, 1.0, 0.2, false, &s);
  EXPECT_DOUBLE_EQ(t.error, 0.8);
  EXPECT_DOUBLE_EQ(t.P, 0.135 * 0.8);
  EXPECT_DOUBLE_EQ(t.I, 0.135 * 0.8 * dt);
  EXPECT_DOUBLE_EQ(t.D, 0.0);
  EXPECT_DOUBLE_EQ(t.FF, 0.05);
  // The second: the target through FLTT's alpha, the derivative through FLTD's.
  const double a = dt / (dt + 1 / (2 * std::numbers::pi * 20));
  t = StepAcPid(g, dt, 2.0, 0.3, false, &s);
  const double T = 1.0 + a * (2.0 - 1.0), E = T - 0.3, Dv = a * (E - 0.8) / dt;
  EXPECT_NEAR(t.target, T, 1e-15);
  EXPECT_NEAR(t.error, E, 1e-15);
  EXPECT_NEAR(t.D, 0.0036 * Dv, 1e-15);
  EXPECT_NEAR(t.I, 0.135 * dt * (0.8 + E), 1e-15);
  EXPECT_NEAR(t.out, 0.135 * E + t.I + 0.0036 * Dv + 0.05 * T, 1e-14);
  // IMAX, and at a motor limit the integrator only shrinks.
  s.integrator = 0.49;
  t = StepAcPid(g, 1.0, 5.0, 0.0, false, &s);  // a whole second: alpha near 1
  EXPECT_DOUBLE_EQ(t.I, 0.5);
  const double before = s.integrator;
  StepAcPid(g, dt, 5.0, 0.0, true, &s);
  EXPECT_DOUBLE_EQ(s.integrator, before);
  StepAcPid(g, 1.0, -5.0, 0.0, true, &s);
  EXPECT_LT(s.integrator, before);
}

// The linear form run on a sequence equals the PID run loop by loop (below the integrator's limit).
TEST(ArduPilotRate, TheLinearFormIsThePid) {
  for (const bool attitude : {false, true}) {
    ArduPilotRateGains g = Gains();
    g.D_FF = 0.001;
    const double h = 0.0025;
    const LinearLoopController c = ArduPilotRateLoop(g, h, attitude);
    ASSERT_EQ(c.states(), attitude ? 6 : 4);
    std::mt19937 rng(3);
    std::normal_distribution<double> n(0, 0.2);
    const double i0 = 0.01, att0 = 0.02;
    Eigen::VectorXd x(c.states());
    {
      const double r0 = 0.1, y0 = -0.05;
      Eigen::VectorXd v(2 + c.free_states());
      if (attitude) {
        v << r0, y0, i0, att0;
      } else {
        v << r0, y0, i0;
      }
      x = c.X0 * v;
    }
    AcPidState s;
    s.integrator = i0;
    double attitude_state = att0, last = -0.05;
    double worst = 0;
    for (int k = 0; k < 400; ++k) {
      const double r = k == 0 ? 0.1 : n(rng), y = k == 0 ? -0.05 : n(rng);
      Eigen::Vector2d v(r, y);
      const double u = (c.C * x + c.D * v)(0);
      x = c.A * x + c.B * v;
      double target = r;
      if (attitude) {
        attitude_state += h * 0.5 * (y + last);
        last = y;
        target = g.angle_P * (r - attitude_state);
      }
      g.IMAX = 0;
      const double ref = StepAcPid(g, h, target, y, false, &s).out;
      worst = std::max(worst, std::abs(u - ref));
    }
    EXPECT_LT(worst, 1e-12) << "attitude " << attitude;
  }
  // Its response from the output: -(P + I h / (1 - z^-1) + D (1 - z^-1) / h) without filters.
  ArduPilotRateGains g = Gains();
  g.FLTT = g.FLTD = 0;
  g.FF = 0;
  const double h = 0.0025, w = 2 * std::numbers::pi * 3;
  const LinearLoopController c = ArduPilotRateLoop(g, h, false);
  const std::complex<double> zi = std::exp(std::complex<double>(0, -w * h));
  const std::complex<double> pid = g.P + g.I * h / (1.0 - zi) + g.D * (1.0 - zi) / h;
  EXPECT_LT(std::abs(c.FromOutput(w) + pid), 1e-12 * std::abs(pid));
  EXPECT_LT(std::abs(c.FromReference(w) - pid), 1e-12 * std::abs(pid));
  EXPECT_THROW(ArduPilotRateLoop(
                   [] {
                     ArduPilotRateGains a = Gains();
                     a.angle_P = 0;
                     return a;
                   }(),
                   h, true),
               std::exception);
}

// The plant K / ((Tp1 s + 1)(Tp2 s + 1)) e^(-Td s) in a rate loop at 400 Hz, the controller reading
// the gyro with its noise; the pilot sweeps the rate target (or, `injected`, a chirp is added at the
// mixer as ArduPilot's SystemID does and the target is held). Integrated by RK4 on 20 steps a loop,
// the delay a whole number of them.
struct Truth {
  double K = 28.125, Tp1 = 0.625, Tp2 = 0.024, Td = 0.008125;
};
struct Weather {
  double noise = 0.005;        ///< the gyro's white noise, rad/s
  double turbulence = 0.0;     ///< a torque disturbance at the plant's input, command units (rms)
  double turbulence_hz = 2.0;  ///< its bandwidth (a first-order lowpass of white noise)
};
ClosedLoopExperiment Flight(const Truth& tr, const ArduPilotRateGains& g, unsigned seed, const Weather& w,
                            bool injected, double seconds = 30, bool attitude_loop = false,
                            const Px4RateGains* px4 = nullptr) {
  const double h = 0.0025;
  const int sub = 20, n = static_cast<int>(seconds / h);
  const double dt = h / sub;
  const int delay_steps = static_cast<int>(std::lround(tr.Td / dt));
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  ClosedLoopExperiment e;
  e.data.source = "seeded";
  e.data.h = h;
  e.data.t0 = 0;
  e.data.t1 = (n - 1) * h;
  double p = 0, m = 0;          // the rate, and the motors' lagged command
  std::vector<double> applied;  // the command per RK4 step, for the delay
  AcPidState s;
  Px4RateState ps;
  double pilot = 0, attitude = 0, gust = 0;
  const double a = std::exp(-2 * std::numbers::pi * w.turbulence_hz * h);
  for (int k = 0; k < n; ++k) {
    const double t = k * h;
    // A sweep from 0.3 to 8 Hz over the flight with the pilot's own wander, or a SystemID chirp.
    const double f0 = 0.3, f1 = 8,
                 phase = 2 * std::numbers::pi * (f0 * t + (f1 - f0) * t * t / (2 * seconds));
    pilot = 0.995 * pilot + 0.02 * gauss(rng);
    const double r = injected ? 0.0 : 0.5 * std::sin(phase) + pilot;
    const double d = injected ? 0.1 * std::sin(phase) : 0.0;
    const double y = p + w.noise * gauss(rng);
    gust = a * gust + std::sqrt(1 - a * a) * w.turbulence * gauss(rng);
    double target = r;
    if (attitude_loop) target = g.angle_P * (r - attitude);  // the attitude: the true rate's integral
    const double u =
        (px4 ? StepPx4Rate(*px4, h, target, y, false, &ps).out : StepAcPid(g, h, target, y, false, &s).out) +
        d;
    e.data.y.Mutable().push_back(y);
    e.data.u.Mutable().push_back(u);
    e.reference.Mutable().push_back(r);
    if (injected) e.injection.Mutable().push_back(d);
    for (int i = 0; i < sub; ++i) {
      applied.push_back(u);
      const int back = static_cast<int>(applied.size()) - 1 - delay_steps;
      const double ud = (back >= 0 ? applied[static_cast<std::size_t>(back)] : 0.0) + gust;
      const auto f = [&](double pp, double mm, double* dp, double* dm) {
        *dm = (ud - mm) / tr.Tp2;
        *dp = (tr.K * mm - pp) / tr.Tp1;
      };
      double k1p, k1m, k2p, k2m, k3p, k3m, k4p, k4m;
      f(p, m, &k1p, &k1m);
      f(p + dt / 2 * k1p, m + dt / 2 * k1m, &k2p, &k2m);
      f(p + dt / 2 * k2p, m + dt / 2 * k2m, &k3p, &k3m);
      f(p + dt * k3p, m + dt * k3m, &k4p, &k4m);
      attitude += dt / 6 * (p + 2 * (p + dt / 2 * k1p) + 2 * (p + dt / 2 * k2p) + (p + dt * k3p));
      p += dt / 6 * (k1p + 2 * k2p + 2 * k3p + k4p);
      m += dt / 6 * (k1m + 2 * k2m + 2 * k3m + k4m);
    }
  }
  e.data.input_name = "ctl_roll";
  return e;
}

Weather Gusty() {
  Weather w;
  w.noise = 0.005;
  w.turbulence = 0.02;
  return w;
}

ArduPilotRateGains HighGain() {
  ArduPilotRateGains g;
  g.axis = "RLL";
  g.P = 0.25;
  g.I = 0.25;
  g.D = 0.006;
  g.FLTD = 40;
  return g;
}

ModelStructure P2D() {
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP2);
  s.estimate_delay = true;
  s.zero_order_hold = true;
  return s;
}

TEST(ClosedLoopFit, RecoversTheBarePlantWhereTheDirectMethodIsBiased) {
  const Truth tr;
  const ArduPilotRateGains g = HighGain();
  const LinearLoopController c = ArduPilotRateLoop(g, 0.0025, false);
  const ClosedLoopResult r = FitClosedLoop({Flight(tr, g, 11, Gusty(), false)}, c, P2D(), FitOptions{});
  const auto& m = r.fit.Model<ProcessP2<>>();
  const auto& sd = r.fit.ModelStd<ProcessP2<>>();
  EXPECT_TRUE(r.fit.IsUsable()) << r.fit.BriefReport();
  EXPECT_NEAR(m.K, tr.K, 2 * sd.K) << r.fit.BriefReport();
  EXPECT_NEAR(m.Tp1, tr.Tp1, 2 * sd.Tp1);
  EXPECT_NEAR(m.Tp2, tr.Tp2, 2 * sd.Tp2);
  EXPECT_NEAR(m.Td, tr.Td, 2 * sd.Td);
  // The direct method on the same flight: the command reacts to the turbulence the loop feeds back,
  // and its estimate is off by many of its standard deviations; its verdict sees the dependence.
  EXPECT_GT(r.command_reacts_to_noise_percent, 5);
  ASSERT_TRUE(r.direct_fitted) << r.direct_error;
  const auto& d = r.direct.Model<ProcessP2<>>();
  const auto& dsd = r.direct.ModelStd<ProcessP2<>>();
  EXPECT_GT(std::abs(d.K - tr.K), 3 * dsd.K) << r.direct.BriefReport();
  EXPECT_FALSE(r.direct.IsUsable());
  // Without turbulence (white gyro noise alone) the direct output-error fit is consistent too.
  const ClosedLoopResult calm = FitClosedLoop({Flight(tr, g, 11, Weather{}, false)}, c, P2D(), FitOptions{});
  EXPECT_NEAR(calm.direct.Model<ProcessP2<>>().K, tr.K, 3 * calm.direct.ModelStd<ProcessP2<>>().K);
  EXPECT_NEAR(calm.fit.Model<ProcessP2<>>().K, tr.K, 3 * calm.fit.ModelStd<ProcessP2<>>().K);
  EXPECT_GT(calm.command_fit_percent, -100);
}

TEST(ClosedLoopFit, AnInjectedChirpWithTheAttitudeLoopClosed) {
  const Truth tr;
  ArduPilotRateGains g = HighGain();
  g.angle_P = 4.5;
  const double h = 0.0025;
  const ClosedLoopExperiment e = Flight(tr, g, 5, Weather{}, true, 20, true);
  const ClosedLoopResult r = FitClosedLoop({e}, ArduPilotRateLoop(g, h, true), P2D(), FitOptions{});
  const auto& m = r.fit.Model<ProcessP2<>>();
  const auto& sd = r.fit.ModelStd<ProcessP2<>>();
  EXPECT_TRUE(r.fit.IsUsable()) << r.fit.BriefReport();
  EXPECT_NEAR(m.K, tr.K, 3 * sd.K) << r.fit.BriefReport();
  EXPECT_NEAR(m.Tp1, tr.Tp1, 3 * sd.Tp1);
  EXPECT_NEAR(m.Tp2, tr.Tp2, 3 * sd.Tp2);
  EXPECT_NEAR(m.Td, tr.Td, 3 * sd.Td);
  EXPECT_EQ(r.free_names, (std::vector<std::string>{"integrator0", "attitude0"}));
  // Without the attitude loop the same flight's command is not the controller's.
  const ClosedLoopResult wrong = FitClosedLoop({e}, ArduPilotRateLoop(g, h, false), P2D(), FitOptions{});
  EXPECT_LT(wrong.command_fit_percent, r.command_fit_percent - 5);
}

// Coverage: over seeded flights, the truth lies within two standard deviations of the closed-loop
// estimate about 95 % of the time (issue 14's test for the open loop, here through the loop).
TEST(ClosedLoopFit, MonteCarloCoverage) {
  const Truth tr;
  const ArduPilotRateGains g = HighGain();
  const LinearLoopController c = ArduPilotRateLoop(g, 0.0025, false);
  const int runs = getenv("CROSSID_MC_RUNS") ? atoi(getenv("CROSSID_MC_RUNS")) : 24;
  int inside[4] = {0, 0, 0, 0};
  double direct_bias = 0;
  for (int i = 0; i < runs; ++i) {
    const ClosedLoopResult r =
        FitClosedLoop({Flight(tr, g, 100 + i, Gusty(), false, 15)}, c, P2D(), FitOptions{});
    const auto& m = r.fit.Model<ProcessP2<>>();
    const auto& sd = r.fit.ModelStd<ProcessP2<>>();
    inside[0] += std::abs(m.K - tr.K) < 2 * sd.K;
    inside[1] += std::abs(m.Tp1 - tr.Tp1) < 2 * sd.Tp1;
    inside[2] += std::abs(m.Tp2 - tr.Tp2) < 2 * sd.Tp2;
    inside[3] += std::abs(m.Td - tr.Td) < 2 * sd.Td;
    direct_bias += (r.direct.Model<ProcessP2<>>().K - tr.K) / tr.K / runs;
  }
  for (int j = 0; j < 4; ++j)
    EXPECT_GE(inside[j], runs * 19 / 24) << "parameter " << j << ": " << inside[j] << " of " << runs;
  EXPECT_GT(std::abs(direct_bias), 0.05);
}

// Two flights of one plant under two tunes, fitted together, each through its own controller; through
// one controller for both, the second flight's loop is not the one that flew.
TEST(ClosedLoopFit, EachRecordThroughItsOwnController) {
  const Truth tr;
  ArduPilotRateGains soft = HighGain();
  soft.P = 0.12;
  soft.I = 0.1;
  const ArduPilotRateGains hard = HighGain();
  const std::vector<ClosedLoopExperiment> ex = {Flight(tr, soft, 31, Weather{}, false, 10),
                                                Flight(tr, hard, 32, Weather{}, false, 10)};
  const std::vector<LinearLoopController> own = {ArduPilotRateLoop(soft, 0.0025, false),
                                                 ArduPilotRateLoop(hard, 0.0025, false)};
  const ClosedLoopResult r = FitClosedLoop(ex, own, P2D(), FitOptions{});
  const auto& m = r.fit.Model<ProcessP2<>>();
  const auto& sd = r.fit.ModelStd<ProcessP2<>>();
  EXPECT_TRUE(r.fit.IsUsable()) << r.fit.BriefReport();
  EXPECT_NEAR(m.K, tr.K, 3 * sd.K) << r.fit.BriefReport();
  EXPECT_NEAR(m.Td, tr.Td, 3 * sd.Td);
  ASSERT_EQ(r.fit.fit_per_experiment.size(), 2u);
  const ClosedLoopResult wrong = FitClosedLoop(ex, own[0], P2D(), FitOptions{});
  EXPECT_LT(wrong.fit.fit_per_experiment[1], r.fit.fit_per_experiment[1] - 1);
  EXPECT_THROW(
      FitClosedLoop(ex, std::vector<LinearLoopController>{own[0], own[1], own[0]}, P2D(), FitOptions{}),
      std::exception);
}

// An input that reacts to earlier residuals reads as feedback; a closed-loop fit's excitation is
// external to the loop, and its reading says so instead.
TEST(ClosedLoopFit, AnExternalExcitationIsNotReadAsFeedback) {
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> e(4000), u(4000);
  for (std::size_t k = 0; k < e.size(); ++k) {
    e[k] = n(rng);
    u[k] = 0.3 * n(rng) + (k ? 0.8 * e[k - 1] : 0.0) + (k > 1 ? 0.5 * e[k - 2] : 0.0);
  }
  ResidualAnalysis r = AnalyseResiduals(e, u);
  ASSERT_TRUE(r.feedback) << r.reading;
  ASSERT_NE(r.reading.find("expect some bias"), std::string::npos) << r.reading;
  ReadAsExternalExcitation(&r);
  EXPECT_FALSE(r.feedback);
  EXPECT_EQ(r.reading.find("expect some bias"), std::string::npos) << r.reading;
  EXPECT_NE(r.reading.find("is external to the loop"), std::string::npos) << r.reading;
}

TEST(ClosedLoopFit, Refusals) {
  const ArduPilotRateGains g = HighGain();
  const LinearLoopController c = ArduPilotRateLoop(g, 0.0025, false);
  ClosedLoopExperiment e = Flight(Truth{}, g, 1, Gusty(), false, 2);
  ModelStructure p0 = P2D();
  p0.kind = ProcessKind(ProcessStructure::kP0);
  EXPECT_THROW(FitClosedLoop({e}, c, p0, FitOptions{}), std::exception);
  ClosedLoopExperiment shorter = e;
  shorter.reference.Mutable().pop_back();
  EXPECT_THROW(FitClosedLoop({shorter}, c, P2D(), FitOptions{}), std::exception);
  EXPECT_THROW(FitClosedLoop({e}, ArduPilotRateLoop(g, 0.005, false), P2D(), FitOptions{}), std::exception);
  ClosedLoopExperiment gap = e;
  gap.reference.Mutable()[100] = std::nan("");
  try {
    FitClosedLoop({gap}, c, P2D(), FitOptions{});
    FAIL();
  } catch (const std::exception& err) {
    EXPECT_NE(std::string(err.what()).find("seeded: reference is not finite at 0.250 s"), std::string::npos)
        << err.what();
  }
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The same in the frequency domain (frequency/fit.h): the plant as (reference -> output) /
// (reference -> command), which the turbulence the loop feeds back does not bias, over the band from
// 1 Hz (the sweep starts at 0.3 Hz; below 1 Hz the ratio's bins are few and turbulent); the direct
// response (command -> output) leans towards the controller's inverse. The standard deviations are the
// response's own random error through the fit, its points within a window's noise bandwidth counted as
// one (docs/frequency-domain.md): the truth within 2 of them in near 95 % of the seeds.
TEST(ClosedLoopFit, FrequencyDomainThroughTheReference) {
  const Truth tr;
  const ArduPilotRateGains g = HighGain();
  const int runs = getenv("CROSSID_MC_RUNS") ? atoi(getenv("CROSSID_MC_RUNS")) : 24;
  int inside[4] = {0, 0, 0, 0};
  std::vector<double> k_closed, b_closed, k_direct;
  for (int i = 0; i < runs; ++i) {
    const ClosedLoopExperiment e = Flight(tr, g, 200 + i, Gusty(), false, 30);
    ProcessP2<> start;  // far from the truth: 30 % off each
    start.K = 20;
    start.Tp1 = 0.4;
    start.Tp2 = 0.03;
    start.Td = 0.005;
    FrequencyFitOptions fo;
    fo.references = {e.reference};
    fo.f_min_hz = 1.0;
    const FrequencyFitResult f = FitFrequencyDomain({e.data}, P2D(), start, fo);
    const auto& m = std::get<ProcessP2<>>(f.model);
    const auto& sd = std::get<ProcessP2<>>(f.model_std);
    inside[0] += std::abs(m.K - tr.K) < 2 * sd.K;
    inside[1] += std::abs(m.Tp1 - tr.Tp1) < 2 * sd.Tp1;
    inside[2] += std::abs(m.Tp2 - tr.Tp2) < 2 * sd.Tp2;
    inside[3] += std::abs(m.Td - tr.Td) < 2 * sd.Td;
    k_closed.push_back(m.K);
    b_closed.push_back(m.K / m.Tp1);
    FrequencyFitOptions plain;
    plain.f_min_hz = 1.0;
    k_direct.push_back(std::get<ProcessP2<>>(FitFrequencyDomain({e.data}, P2D(), start, plain).model).K);
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  // The slow pole lies below the band: K and Tp1 trade off (median K 9 % high over 100 seeds), their
  // ratio b = K / Tp1, the band's gain, does not.
  EXPECT_NEAR(median(k_closed), tr.K, 0.15 * tr.K);
  EXPECT_NEAR(median(b_closed), tr.K / tr.Tp1, 0.03 * tr.K / tr.Tp1);
  EXPECT_GT(median(k_direct), 2 * tr.K);  // the direct response's bias
  // Over 100 seeds 95, 95, 93 and 94 % (CIFER's Cramer-Rao bounds: 84, 84, 80, 95 %); here 24, 24, 22, 23
  // of 24.
  for (int j = 0; j < 4; ++j) EXPECT_GE(inside[j], runs * 7 / 8) << "parameter " << j << ": " << inside[j];
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The flight core's rotation for process-model flights (flight/process_flight.h): the Euler angles and
// the quaternion agree both ways, a rate of fixed direction is integrated exactly, and varying rates as
// a fine Runge-Kutta integration of q' = q (0, w) / 2 with the rates linear between samples does.
TEST(ProcessFlight, TheKinematicsAreTheRigidBodys) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d e(3 * u(rng), 1.5 * u(rng), 3 * u(rng));
    EXPECT_LT((EulerOf(QuaternionOf(e)) - e).norm(), 1e-12) << e.transpose();
  }
  const double h = 0.01;
  const std::size_t n = 301;
  {
    const Eigen::Vector3d w = Eigen::Vector3d(0.3, -0.2, 0.5);
    std::array<std::vector<double>, 3> rate;
    for (int j = 0; j < 3; ++j) rate[static_cast<std::size_t>(j)].assign(n, w(j));
    const Eigen::Vector3d start(0.1, 0.2, -0.3);
    const auto att = IntegrateAttitude(rate, h, start);
    const double T = static_cast<double>(n - 1) * h;
    const Eigen::Quaterniond exact =
        QuaternionOf(start) * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm() * T, w.normalized()));
    const Eigen::Vector3d e = EulerOf(exact);
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(att[static_cast<std::size_t>(j)].back(), e(j), 1e-12);
  }
  std::array<std::vector<double>, 3> rate;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * h;
    rate[0].push_back(2 * std::sin(3 * t));  // a flip's worth of roll, a coning pitch and yaw
    rate[1].push_back(1.5 * std::cos(3 * t));
    rate[2].push_back(0.5 + 0.3 * t);
  }
  const auto att = IntegrateAttitude(rate, h, Eigen::Vector3d::Zero());
  Eigen::Vector4d q(1, 0, 0, 0);  // w x y z
  const auto deriv = [](const Eigen::Vector4d& q, const Eigen::Vector3d& w) {
    const Eigen::Quaterniond a(q(0), q(1), q(2), q(3)), b(0, w(0), w(1), w(2));
    const Eigen::Quaterniond d = a * b;
    return Eigen::Vector4d(0.5 * d.w(), 0.5 * d.x(), 0.5 * d.y(), 0.5 * d.z());
  };
  double worst = 0;
  const int sub = 100;
  for (std::size_t k = 1; k < n; ++k) {
    const Eigen::Vector3d w0(rate[0][k - 1], rate[1][k - 1], rate[2][k - 1]),
        w1(rate[0][k], rate[1][k], rate[2][k]);
    const auto w = [&](double s) { return w0 + s * (w1 - w0); };
    for (int i = 0; i < sub; ++i) {
      const double s = static_cast<double>(i) / sub, ds = 1.0 / sub, dt = h / sub;
      const Eigen::Vector4d k1 = deriv(q, w(s)), k2 = deriv(q + dt / 2 * k1, w(s + ds / 2)),
                            k3 = deriv(q + dt / 2 * k2, w(s + ds / 2)), k4 = deriv(q + dt * k3, w(s + ds));
      q += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    q.normalize();
    const Eigen::Vector3d e = EulerOf(Eigen::Quaterniond(q(0), q(1), q(2), q(3)));
    for (int j = 0; j < 3; ++j)
      worst = std::max(
          worst, std::abs(std::remainder(att[static_cast<std::size_t>(j)][k] - e(j), 2 * std::numbers::pi)));
  }
  EXPECT_LT(worst, 1e-7);
}

// A process model flown by the flight core through the flight's controller: each axis is the closed-loop
// simulation validate runs, its rate integrated into the attitude with the held axes' rates; the flight's
// own roll attitude (the integral of its true rate) is followed; what cannot be flown is refused.
TEST(ProcessFlight, FliesTheModelThroughTheFlightsController) {
  const Truth tr;
  const ArduPilotRateGains g = HighGain();
  ProcessP2<> truth;
  truth.K = tr.K;
  truth.Tp1 = tr.Tp1;
  truth.Tp2 = tr.Tp2;
  truth.Td = tr.Td;
  ProcessAxisFlight roll;
  roll.axis = 0;
  roll.name = "roll";
  roll.experiment = Flight(tr, g, 21, Weather{}, false, 10);
  roll.controller = ArduPilotRateLoop(g, roll.experiment.data.h, false);
  roll.model = truth;
  const std::size_t n = roll.experiment.data.y.size();
  std::array<std::vector<double>, 3> held;
  held[1].assign(n, 0.0);  // pitch held level, yaw not logged
  const ProcessFlight f = FlyProcessModels({roll}, held, Eigen::Vector3d(0.05, 0, 0));
  ASSERT_EQ(f.samples, n);
  const ClosedLoopSimulation alone =
      SimulateClosedLoopWithEstimatedInitialState(roll.experiment, roll.controller, truth);
  EXPECT_EQ(f.axes[0].y, alone.y);
  EXPECT_EQ(f.axes[0].u, alone.u);
  EXPECT_GT(FitPercent(roll.experiment.data.y, f.axes[0].y), 95);
  // The roll attitude: the logged rate's running integral (its gyro noise integrates to 0.4 mrad).
  double phi = 0.05, worst = 0;
  for (std::size_t k = 1; k < n; ++k) {
    phi += 0.5 * roll.experiment.data.h * (roll.experiment.data.y[k - 1] + roll.experiment.data.y[k]);
    worst = std::max(worst, std::abs(f.attitude[0][k] - phi));
    ASSERT_NEAR(f.attitude[1][k], 0, 1e-12);
  }
  EXPECT_LT(worst, 0.01);
  // Refused: two roll models, a record on another grid, a held rate too short.
  ProcessAxisFlight again = roll;
  again.name = "roll2";
  EXPECT_THROW(FlyProcessModels({roll, again}, held, Eigen::Vector3d::Zero()), Error);
  ProcessAxisFlight pitch = roll;
  pitch.axis = 1;
  pitch.name = "pitch";
  pitch.experiment.data.t0 += roll.experiment.data.h;
  try {
    FlyProcessModels({roll, pitch}, {}, Eigen::Vector3d::Zero());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("process.pitch's record"), std::string::npos) << e.what();
  }
  held[1].resize(n / 2);
  EXPECT_THROW(FlyProcessModels({roll}, held, Eigen::Vector3d::Zero()), Error);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// PX4's rate controller (controller/px4_rate.h): its parameters, one loop by hand, its linear form, and
// the bare plant recovered through it from a seeded closed-loop flight.
TEST(Px4Rate, ReadsTheGainsAndNamesWhatIsAbsent) {
  const std::vector<std::pair<std::string, double>> params{
      {"MC_PITCHRATE_P", 0.15}, {"MC_PITCHRATE_I", 0.2},  {"MC_PITCHRATE_D", 0.003},
      {"MC_PITCHRATE_K", 1.5},  {"MC_PR_INT_LIM", 0.3},   {"IMU_DGYRO_CUTOFF", 30},
      {"MC_PITCH_P", 6.5},      {"IMU_GYRO_RATEMAX", 400}};
  const Px4RateGains g = Px4RateGainsFromParameters(params, 1, "a.ulg");
  EXPECT_DOUBLE_EQ(g.P, 0.15);
  EXPECT_DOUBLE_EQ(g.K, 1.5);
  EXPECT_DOUBLE_EQ(g.int_lim, 0.3);
  EXPECT_DOUBLE_EQ(g.dgyro_cutoff_hz, 30);
  EXPECT_DOUBLE_EQ(g.angle_P, 6.5);
  EXPECT_DOUBLE_EQ(g.loop_hz, 400);
  EXPECT_EQ(g.absent, std::vector<std::string>{"MC_PITCHRATE_FF"});
  EXPECT_NE(
      g.Describe().find("PX4 rate controller pitch: P 0.15 I 0.2 D 0.003 FF 0 K 1.5 (ideal), INT_LIM 0.3, "
                        "D lowpass 30 Hz; MC_PITCH_P 6.5"),
      std::string::npos)
      << g.Describe();
  // The firmware of 2016: no K (the parallel form), the D term's lowpass MC_DTERM_CUTOFF or none.
  const Px4RateGains old = Px4RateGainsFromParameters(
      {{"MC_ROLLRATE_P", 0.05}, {"MC_ROLLRATE_I", 0.05}, {"MC_ROLLRATE_D", 0.002}, {"MC_DTERM_CUTOFF", 50}},
      0, "old.csv");
  EXPECT_DOUBLE_EQ(old.K, 1);
  EXPECT_DOUBLE_EQ(old.dgyro_cutoff_hz, 50);
  EXPECT_NE(old.Describe().find("(parallel)"), std::string::npos);
  try {
    Px4RateGainsFromParameters(params, 0, "a.ulg");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.ulg: the log holds no MC_ROLLRATE_P"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Px4RateGainsFromParameters(
                   {{"MC_ROLLRATE_P", NAN}, {"MC_ROLLRATE_I", 0}, {"MC_ROLLRATE_D", 0}}, 0, "n"),
               Error);
  EXPECT_TRUE(IsPx4ControllerParameter("MC_YR_INT_LIM"));
  EXPECT_FALSE(IsPx4ControllerParameter("MPC_XY_P"));
}

TEST(Px4Rate, OneLoopByHand) {
  Px4RateGains g;
  g.P = 0.15;
  g.I = 0.2;
  g.D = 0.003;
  g.FF = 0.01;
  g.K = 2;
  g.int_lim = 0.3;
  g.dgyro_cutoff_hz = 30;
  const double dt = 0.0025;
  Px4RateState s;
  // The first loop: no derivative, the output before the integrator's update.
  Px4RateTerms t = StepPx4Rate(g, dt, 1.0, 0.2, false, &s);
  EXPECT_DOUBLE_EQ(t.P, 2 * 0.15 * 0.8);
  EXPECT_DOUBLE_EQ(t.I, 0);
  EXPECT_DOUBLE_EQ(t.D, 0);
  EXPECT_DOUBLE_EQ(t.FF, 0.01);
  const double ratio = 0.8 / (400 * std::numbers::pi / 180), i_factor = 1 - ratio * ratio;
  EXPECT_NEAR(s.integrator, i_factor * 2 * 0.2 * 0.8 * dt, 1e-15);
  // The second: the derivative through the Butterworth lowpass's first tap, b0 = W^2 / c.
  const double W = std::tan(std::numbers::pi * 30 * dt), c = 1 + std::sqrt(2.0) * W + W * W;
  t = StepPx4Rate(g, dt, 1.0, 0.3, false, &s);
  EXPECT_NEAR(t.accel, W * W / c * (0.1 / dt), 1e-12);
  EXPECT_NEAR(t.D, -2 * 0.003 * t.accel, 1e-15);
  // The lowpass has unit gain at DC: a steady ramp's derivative comes out as its slope.
  for (int k = 0; k < 2000; ++k) t = StepPx4Rate(g, dt, 1.0, 0.3 + 0.5 * dt * (k + 1), true, &s);
  EXPECT_NEAR(t.accel, 0.5, 1e-9);
  // The integrator's limit (not in the linear form).
  s.integrator = 0.29;
  StepPx4Rate(g, 1.0, 1.0, 0.0, false, &s);
  EXPECT_DOUBLE_EQ(s.integrator, 0.3);
  s.integrator = 0.29;
  StepPx4Rate(g, 1.0, 1.0, 0.0, true, &s);
  EXPECT_NEAR(s.integrator, 0.29 + 2 * 0.2 * 1.0, 1e-9);
}

TEST(Px4Rate, TheLinearFormIsTheController) {
  for (const bool attitude : {false, true}) {
    Px4RateGains g;
    g.P = 0.15;
    g.I = 0.2;
    g.D = 0.003;
    g.FF = 0.02;
    g.K = 1.3;
    g.dgyro_cutoff_hz = 30;
    g.angle_P = 6.5;
    const double h = 0.0025;
    const LinearLoopController c = Px4RateLoop(g, h, attitude);
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0, 0.2);
    const double i0 = 0.01, att0 = 0.03, r0 = 0.1, y0 = -0.05;
    Eigen::VectorXd v(2 + c.free_states());
    if (attitude)
      v << r0, y0, i0, att0;
    else
      v << r0, y0, i0;
    Eigen::VectorXd x = c.X0 * v;
    Px4RateState s;
    s.integrator = i0;
    double att = att0, last = y0, worst = 0;
    for (int k = 0; k < 400; ++k) {
      const double r = k == 0 ? r0 : n(rng), y = k == 0 ? y0 : n(rng);
      const Eigen::Vector2d in(r, y);
      const double u = (c.C * x + c.D * in)(0);
      x = c.A * x + c.B * in;
      double sp = r;
      if (attitude) {
        att += h * 0.5 * (y + last);
        last = y;
        sp = g.angle_P * (r - att);
      }
      worst = std::max(worst, std::abs(u - StepPx4Rate(g, h, sp, y, true, &s).out));
    }
    EXPECT_LT(worst, 1e-9) << attitude;
  }
  Px4RateGains none;
  EXPECT_THROW(Px4RateLoop(none, 0.0025, true), Error);  // no MC_ROLL_P
}

TEST(Px4Rate, TheClosedLoopFitRecoversThePlantThroughIt) {
  const Truth tr;
  Px4RateGains g;
  g.P = 0.25;
  g.I = 0.25;
  g.D = 0.006;
  g.K = 1;
  g.int_lim = 5;
  g.dgyro_cutoff_hz = 40;
  const ClosedLoopExperiment e = Flight(tr, HighGain(), 13, Gusty(), false, 30, false, &g);
  const ClosedLoopResult r = FitClosedLoop({e}, Px4RateLoop(g, e.data.h, false), P2D(), FitOptions{});
  const auto& m = r.fit.Model<ProcessP2<>>();
  const auto& sd = r.fit.ModelStd<ProcessP2<>>();
  EXPECT_TRUE(r.fit.IsUsable()) << r.fit.BriefReport();
  EXPECT_NEAR(m.K, tr.K, 2.5 * sd.K) << r.fit.BriefReport();
  EXPECT_NEAR(m.Tp1, tr.Tp1, 2.5 * sd.Tp1);
  EXPECT_NEAR(m.Tp2, tr.Tp2, 2.5 * sd.Tp2);
  EXPECT_NEAR(m.Td, tr.Td, 2.5 * sd.Td);
  ASSERT_TRUE(r.direct_fitted);
  const auto& d = r.direct.Model<ProcessP2<>>();
  // The direct method's bias: a third of K off, more than 3 of its own standard deviations.
  EXPECT_GT(std::abs(d.K - tr.K), 0.2 * tr.K);
  EXPECT_GT(std::abs(d.K - tr.K), 3 * r.direct.ModelStd<ProcessP2<>>().K);
  EXPECT_GT(r.command_fit_percent, 50);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The joint input-output method (ClosedLoopOptions::joint_input_output): the command's residual beside
// the output's. Over seeded flights its estimates cover the truth as the indirect ones do, more precise,
// with the indirect fit kept beside.
TEST(ClosedLoopFit, TheJointInputOutputMethod) {
  const Truth tr;
  const ArduPilotRateGains g = HighGain();
  const LinearLoopController c = ArduPilotRateLoop(g, 0.0025, false);
  const int runs = getenv("CROSSID_MC_RUNS") ? atoi(getenv("CROSSID_MC_RUNS")) : 12;
  int inside[4] = {0, 0, 0, 0};
  double ratio[4] = {0, 0, 0, 0};
  ClosedLoopOptions joint;
  joint.joint_input_output = true;
  for (int i = 0; i < runs; ++i) {
    const ClosedLoopResult r =
        FitClosedLoop({Flight(tr, g, 100 + i, Gusty(), false, 15)}, c, P2D(), FitOptions{}, joint);
    ASSERT_TRUE(r.joint);
    const auto& m = r.fit.Model<ProcessP2<>>();
    const auto& sd = r.fit.ModelStd<ProcessP2<>>();
    const auto& si = r.indirect.ModelStd<ProcessP2<>>();
    inside[0] += std::abs(m.K - tr.K) < 2 * sd.K;
    inside[1] += std::abs(m.Tp1 - tr.Tp1) < 2 * sd.Tp1;
    inside[2] += std::abs(m.Tp2 - tr.Tp2) < 2 * sd.Tp2;
    inside[3] += std::abs(m.Td - tr.Td) < 2 * sd.Td;
    ratio[0] += sd.K / si.K / runs;
    ratio[1] += sd.Tp1 / si.Tp1 / runs;
    ratio[2] += sd.Tp2 / si.Tp2 / runs;
    ratio[3] += sd.Td / si.Td / runs;
  }
  // Over 100 seeds 92, 91, 94 and 96 % within 2 standard deviations (the indirect method's, on the same
  // flights: 92, 91, 97, 97 % over 200), the standard deviations 0.97, 0.97, 0.85, 0.81 of the indirect
  // method's and its errors' rms 0.93, 0.93, 0.88, 0.83 of the indirect's; here 12, 12, 11, 11 of 12.
  for (int j = 0; j < 4; ++j) EXPECT_GE(inside[j], runs * 5 / 6) << "parameter " << j << ": " << inside[j];
  EXPECT_LT(ratio[2], 0.95);  // the command's information: the fast pole and the delay most
  EXPECT_LT(ratio[3], 0.95);
}

}  // namespace
}  // namespace crossid
