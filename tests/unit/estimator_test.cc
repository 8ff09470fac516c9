#include "fit/estimator.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "common/error.h"
#include "model/lti.h"
#include "model/models.h"
#include "synthetic.h"

namespace crossid {
namespace {

using test::SweepInput;
using test::Synthesize;

Experiment FirstOrderFlight(double K, double tau, double delay, double rate, double noise, std::uint64_t seed,
                            double offset = 0.05, double f1 = 3.0, double amplitude = 0.12) {
  Eigen::Matrix<double, 1, 1> A, B1;
  FirstOrderMatrices(K, tau, &A, &B1);
  Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
  SweepInput in;
  in.f1 = f1;
  in.amplitude = amplitude;
  in.offset = offset;  // the stick trim: the model must not care
  Eigen::Matrix<double, 1, 1> x0;
  x0 << K * offset;  // steady at the trim
  return Synthesize<1>(A, B, in, nullptr, delay, rate, in.Total(), noise, seed, x0, 0.02);
}

Experiment SecondOrderFlight(double K, double t1, double t2, double delay, double rate, double noise,
                             std::uint64_t seed) {
  Eigen::Matrix<double, 2, 2> A;
  Eigen::Matrix<double, 2, 1> B1;
  SecondOrderMatrices(K, t1, t2, &A, &B1);
  Eigen::Matrix<double, 2, Eigen::Dynamic> B = B1;
  SweepInput in;
  in.offset = 0.066;
  in.amplitude = 0.1;
  Eigen::Matrix<double, 2, 1> x0;
  x0 << K * 0.066, 0;
  return Synthesize<2>(A, B, in, nullptr, delay, rate, in.Total(), noise, seed, x0, -0.0381);
}

void ExpectWithin3Sigma(const FitResult& r, const std::string& name, double truth) {
  const double v = r.Value(name), s = r.Std(name);
  ASSERT_TRUE(std::isfinite(s)) << name;
  EXPECT_LE(std::abs(v - truth), 3 * s + 1e-12) << name << " = " << v << " +- " << s << ", truth " << truth;
}

// Thesis Table 3.7, cruise roll rate: K = -2.3167, tau = 0.033855.
// SimulateWithEstimatedInitialState (validate's compare with an estimated initial condition) gives
// the exact least-squares offsets and initial state: they enter the output linearly, so the residual
// is orthogonal to every direction they move it in (the constant offset, and C Phi^k e_i, each
// state's free response through the model's own exact discretisation), and on a seeded flight they
// come back near the truth.
template <int N>
void ExpectExactNuisance(const Experiment& e, const ModelStructure& s, const ProcessModel& m,
                         const Eigen::Matrix<double, N, N>& A, const Eigen::Matrix<double, N, 1>& B) {
  InitialCondition ic;
  const std::vector<double> yhat = SimulateWithEstimatedInitialState(e, s, m, &ic);
  ASSERT_EQ(yhat.size(), e.y.size());
  const FohDiscrete<double, N, 1> d = DiscretiseFoh<double, N, 1>(A, B, e.h);
  std::vector<std::vector<double>> directions(1, std::vector<double>(e.y.size(), 1.0));
  for (int i = 0; i < N; ++i) {
    Eigen::Matrix<double, N, 1> x = Eigen::Matrix<double, N, 1>::Unit(i);
    std::vector<double> col;
    for (std::size_t k = 0; k < e.y.size(); ++k, x = d.phi * x) col.push_back(x(0));
    directions.push_back(std::move(col));
  }
  double rr = 0;
  for (std::size_t k = 0; k < e.y.size(); ++k) rr += (e.y[k] - yhat[k]) * (e.y[k] - yhat[k]);
  for (std::size_t c = 0; c < directions.size(); ++c) {
    double rd = 0, dd = 0;
    for (std::size_t k = 0; k < e.y.size(); ++k) {
      rd += (e.y[k] - yhat[k]) * directions[c][k];
      dd += directions[c][k] * directions[c][k];
    }
    EXPECT_LE(std::abs(rd), 1e-8 * std::sqrt(rr * dd)) << "direction " << c;
  }
}

TEST(Estimator, EstimatedInitialStateIsTheExactLeastSquares) {
  // First order, 20 s at 50 Hz: steady at the trim, the output offset 0.02 (FirstOrderFlight).
  {
    const double K = -2.3167, tau = 0.033855;
    const Experiment e = FirstOrderFlight(K, tau, 0.0, 50, 0.03, 11);
    ModelStructure s;
    s.kind = ModelKind::kFirstOrder;
    Eigen::Matrix<double, 1, 1> A, B;
    FirstOrderMatrices(K, tau, &A, &B);
    ExpectExactNuisance<1>(e, s, FirstOrderRate<>{K, tau, 0.0}, A, B);
    InitialCondition ic;
    SimulateWithEstimatedInitialState(e, s, FirstOrderRate<>{K, tau, 0.0}, &ic);
    ASSERT_EQ(ic.state.size(), 1u);
    // y0 + x0 is the first sample's level: the trim's steady output K * 0.05 plus the offset 0.02.
    EXPECT_NEAR(ic.offset + ic.state[0], K * 0.05 + 0.02, 0.03);
  }
  // Second order with a delay, its offset and both states.
  {
    const double K = -0.8628, t1 = 0.09, t2 = 0.05;
    const Experiment e = SecondOrderFlight(K, t1, t2, 0.1, 50, 0.01, 12);
    ModelStructure s;
    s.kind = ModelKind::kSecondOrder;
    Eigen::Matrix<double, 2, 2> A;
    Eigen::Matrix<double, 2, 1> B;
    SecondOrderMatrices(K, t1, t2, &A, &B);
    ExpectExactNuisance<2>(e, s, GyroHover<>{K, t1, t2, 0.1}, A, B);
  }
}

TEST(Estimator, CruiseRollRateAtSeveralNoiseLevelsAndRates) {
  const double K = -2.3167, tau = 0.033855;
  for (double noise : {0.02, 0.05, 0.1}) {
    for (double rate : {50.0, 100.0}) {
      for (std::uint64_t seed : {1u, 2u}) {
        const Experiment e = FirstOrderFlight(K, tau, 0, rate, noise, seed);
        ModelStructure s;
        s.kind = ModelKind::kFirstOrder;
        FitOptions o;
        o.min_fit_percent = 0;  // at the highest noise the fit % is low by nature, not the estimate
        const FitResult r = FitProcessModel({e}, s, o);
        EXPECT_NEAR(r.Value("K"), K, 0.03 * std::abs(K)) << noise << " " << rate;
        EXPECT_NEAR(r.Value("tau"), tau, 0.08 * tau) << noise << " " << rate;
        ExpectWithin3Sigma(r, "K", K);
        ExpectWithin3Sigma(r, "tau", tau);
        // The best fit the noise allows is 100 (1 - noise / std(y)); the model comes close to it.
        double m = 0, v = 0;
        for (double y : e.y) m += y;
        m /= static_cast<double>(e.y.size());
        for (double y : e.y) v += (y - m) * (y - m);
        const double ideal = 100 * (1 - noise / std::sqrt(v / static_cast<double>(e.y.size())));
        EXPECT_GT(r.fit_percent, ideal - 3) << noise;
        EXPECT_NEAR(r.noise_std, noise, 0.2 * noise);
      }
    }
  }
}

TEST(Estimator, FirstOrderWithAFractionalDelay) {
  const double K = -4.8121, tau = 0.37029, delay = 0.047;  // 2.35 samples at 50 Hz
  const Experiment e = FirstOrderFlight(K, tau, delay, 50, 0.02, 7, 0.0, 2.0);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  s.estimate_delay = true;
  const FitResult r = FitProcessModel({e}, s, {});
  EXPECT_NEAR(r.Value("K"), K, 0.03 * std::abs(K));
  EXPECT_NEAR(r.Value("tau"), tau, 0.08 * tau);
  EXPECT_NEAR(r.Value("delay"), delay, 0.02);  // within one sample
  ExpectWithin3Sigma(r, "delay", delay);
  EXPECT_GT(r.delay_samples_searched, 20);
}

// Thesis Table 3.7, hover roll: K = -0.8628, tau1 = tau2 = 0.076615, delay 0.1 s.
TEST(Estimator, HoverRollSecondOrderWithDelay) {
  const double K = -0.8628, tau = 0.076615;
  for (double delay : {0.1, 0.087}) {
    for (std::uint64_t seed : {3u, 4u}) {
      const Experiment e = SecondOrderFlight(K, tau, tau, delay, 50, 0.01, seed);
      ModelStructure s;
      s.kind = ModelKind::kSecondOrderTied;
      s.estimate_delay = true;
      const FitResult r = FitProcessModel({e}, s, {});
      EXPECT_NEAR(r.Value("K"), K, 0.03 * std::abs(K)) << delay;
      const GyroHover<>& m = r.Model<GyroHover<>>();
      EXPECT_NEAR(m.tau1, tau, 0.08 * tau) << delay;
      EXPECT_EQ(m.tau2, m.tau1) << delay;  // tied: one time constant
      EXPECT_NEAR(m.delay, delay, 0.02) << delay;
      ExpectWithin3Sigma(r, "K", K);
      ExpectWithin3Sigma(r, "tau1", tau);
      ExpectWithin3Sigma(r, "delay", delay);
    }
  }
}

TEST(Estimator, HoverPitchTwoDistinctPoles) {
  const double K = -0.59151, t1 = 0.12, t2 = 0.05, delay = 0.06;
  const Experiment e = SecondOrderFlight(K, t1, t2, delay, 100, 0.002, 9);
  ModelStructure s;
  s.kind = ModelKind::kSecondOrder;
  s.estimate_delay = true;
  const FitResult r = FitProcessModel({e}, s, {});
  EXPECT_NEAR(r.Value("K"), K, 0.03 * std::abs(K));
  EXPECT_NEAR(r.Value("tau1"), t1, 0.08 * t1);  // the slower pole is reported first
  EXPECT_NEAR(r.Value("tau2"), t2, 0.15 * t2);
  EXPECT_NEAR(r.Value("delay"), delay, 0.01);
  // The second pole and the delay trade off: the correlation shows it.
  ASSERT_EQ(r.correlation.rows(), 4);
  EXPECT_LT(r.correlation(2, 3), -0.5);
}

TEST(Estimator, SeveralExperimentsWithTheirOwnOffsets) {
  const double K = -2.4967, tau = 0.046672;  // cruise pitch rate
  Experiment a = FirstOrderFlight(K, tau, 0, 50, 0.02, 11, 0.05);
  Experiment b = FirstOrderFlight(K, tau, 0, 50, 0.02, 12, -0.03);
  for (auto& y : b.y.Mutable()) y += 0.4;  // a gyro bias in the second flight only
  ModelStructure s;
  const FitResult one = FitProcessModel({a}, s, {});
  const FitResult both = FitProcessModel({a, b}, s, {});
  ASSERT_EQ(both.initial.size(), 2u);
  EXPECT_NEAR(both.initial[1].offset - both.initial[0].offset, 0.4, 0.01);
  EXPECT_LT(both.Std("tau"), one.Std("tau"));  // twice the data, a tighter estimate
  EXPECT_NEAR(both.Value("tau"), tau, 0.05 * tau);
}

TEST(Estimator, ThrustModel) {
  // sum f = K_f / (1 + tau_f s) (m1 + m2 + m3 + m4), Table 3.6; the hover thrust is the offset.
  const double Kf = 3.8738, tauf = 0.095583;
  // The motors' sum about 0.72 (4 x 0.18), +-0.4; thrust noise 0.4 N (acz noise 0.3 m/s^2).
  const Experiment e = FirstOrderFlight(Kf, tauf, 0, 50, 0.4, 21, 4 * 0.18, 2.5, 0.4);
  ModelStructure s;
  const FitResult r = FitProcessModel({e}, s, {});
  EXPECT_NEAR(r.Value("K"), Kf, 0.03 * Kf);
  EXPECT_NEAR(r.Value("tau"), tauf, 0.08 * tauf);
  ExpectWithin3Sigma(r, "K", Kf);
}

Experiment YawFlight(double d, double b, double noise, std::uint64_t seed) {
  const double Jzz = 0.05423, Kv = 9.2994, tauf = 0.095583, c = (0.03356 - 0.03122) / 0.05423;
  Eigen::Matrix<double, 2, 2> A, B2;
  YawTorque<>{d, {Jzz, Kv, tauf, c}}.StateSpace(&A, &B2);
  Eigen::Matrix<double, 2, Eigen::Dynamic> B = B2;
  SweepInput in;
  in.amplitude = 0.08;
  in.f0 = 0.3;
  in.f1 = 2.0;
  in.offset = b;
  auto pq = [](double t) { return 0.3 * std::sin(1.3 * t) * 0.2 * std::cos(0.7 * t); };
  Eigen::Matrix<double, 2, 1> x0;
  x0 << 0.0, Kv * 0.0;
  Experiment e = Synthesize<2>(A, B, in, pq, 0, 50, in.Total(), noise, seed, x0);
  return e;
}

TEST(Estimator, YawReactiveTorqueWithARotorImbalance) {
  const double d = 0.013, b = 0.006;  // the logged differential is biased by b
  ModelStructure s;
  s.kind = ModelKind::kYaw;
  s.yaw = {0.05423, 9.2994, 0.095583, (0.03356 - 0.03122) / 0.05423};
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    // The imbalance makes the yaw rate drift: the offset of the input must be estimated.
    Experiment e = YawFlight(d, b, 0.01, seed);
    for (auto& u : e.u.Mutable()) u -= b;  // the log records the differential without the imbalance
    const FitResult r = FitProcessModel({e}, s, {});
    EXPECT_NEAR(r.Value("d"), d, 0.05 * d) << seed;
    ExpectWithin3Sigma(r, "d", d);
    EXPECT_EQ(r.offset_name, "input_offset");
    EXPECT_NEAR(r.initial[0].offset, -b, 0.1 * b);
    EXPECT_GT(r.fit_percent, 90);
  }
}

TEST(Estimator, FailuresAreAnswers) {
  ModelStructure s;
  // No excitation: a hover.
  Experiment e = FirstOrderFlight(-2.3, 0.034, 0, 50, 0.01, 5);
  Experiment hover = e;
  for (auto& u : hover.u.Mutable()) u = 0.066;
  hover.input_name = "ua";
  hover.excitation = "roll";
  try {
    FitProcessModel({hover}, s, {});
    FAIL();
  } catch (const Error& err) {
    EXPECT_NE(
        std::string(err.what()).find("ua: 0.0000 RMS, below the noise: no roll excitation in 0.0-46.0 s"),
        std::string::npos)
        << err.what();
  }
  // An output that has nothing to do with the input: the fit is not usable (at the CLI's bar).
  Experiment unrelated = e;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 1);
  for (auto& y : unrelated.y.Mutable()) y = g(rng);
  FitOptions bar;
  bar.min_fit_percent = 50;
  const FitResult u = FitProcessModel({unrelated}, s, bar);
  ASSERT_FALSE(u.IsUsable());
  {
    const std::string m = u.problems.front().message;
    EXPECT_TRUE(m.find("below the minimum") != std::string::npos ||
                m.find("not determined") != std::string::npos)
        << m;
    EXPECT_NE(u.BriefReport().find("not usable: " + m), std::string::npos) << u.BriefReport();
  }
  // A time constant far below what the sample rate can see ends at its bound: an answer, the gain
  // it reduces to, fitted as such and given back with tau 0 (issue 28: no undetermined number).
  Experiment fast = FirstOrderFlight(-2.3, 0.002, 0, 50, 0.001, 6);
  FitOptions o;
  o.tau_min_s = 0.005;
  const FitResult f = FitProcessModel({fast}, s, o);
  EXPECT_TRUE(f.IsUsable()) << f.BriefReport();
  ASSERT_FALSE(f.warnings.empty());
  EXPECT_EQ(f.warnings.front().kind, FitWarning::Kind::kBelowOneSample);
  EXPECT_NE(f.warnings.front().message.find("tau = 5 ms +- "), std::string::npos)
      << f.warnings.front().message;
  EXPECT_NE(f.warnings.front().message.find(
                "is below one sample (20 ms) and not determined by the data: the output follows the input "
                "within a sample, so the model is the gain it reduces to (tau = 0), fitted as such"),
            std::string::npos)
      << f.warnings.front().message;
  EXPECT_EQ(f.Model<FirstOrderRate<>>().tau, 0.0);
  EXPECT_TRUE(IsReduced(f.model));
  EXPECT_NEAR(f.Value("K"), -2.3, 0.01);
  ASSERT_EQ(f.parameters.size(), 1u);  // K alone: no delay was asked for
  EXPECT_TRUE(std::isnan(f.ModelStd<FirstOrderRate<>>().tau));
  // A lower bound of a sample or more is a refusal: the data cannot resolve the lag.
  o.tau_min_s = 0.02;
  const FitResult f2 = FitProcessModel({fast}, s, o);
  ASSERT_FALSE(f2.IsUsable());
  EXPECT_EQ(f2.problems.front().kind, FitProblem::Kind::kAtLowerBound);
  EXPECT_NE(f2.problems.front().message.find("tau ended at its lower bound"), std::string::npos);
  // A good fit is usable and says so.
  const FitResult good = FitProcessModel({e}, s, bar);
  EXPECT_TRUE(good.IsUsable()) << good.BriefReport();
  EXPECT_NE(good.BriefReport().find("usable"), std::string::npos);
  // Different rates.
  Experiment other = FirstOrderFlight(-2.3, 0.034, 0, 100, 0.01, 7);
  EXPECT_THROW(FitProcessModel({e, other}, s, {}), Error);
}

// The streaming solver (normal equations accumulated sample by sample) and the dense Ceres
// reference reach the same optimum with the same standard deviations, for every model kind, with
// and without a delay, one or two experiments, offsets estimated or fixed.
TEST(Estimator, StreamingAndDenseSolversAgree) {
  struct Case {
    const char* name;
    std::vector<Experiment> ex;
    ModelStructure s;
  };
  std::vector<Case> cases;
  {
    ModelStructure s;
    cases.push_back({"first order", {FirstOrderFlight(-2.3, 0.034, 0, 50, 0.01, 31)}, s});
    s.estimate_delay = true;
    cases.push_back({"first order + delay, two experiments",
                     {FirstOrderFlight(-2.3, 0.034, 0.04, 50, 0.01, 32),
                      FirstOrderFlight(-2.3, 0.034, 0.04, 50, 0.02, 33)},
                     s});
    s.kind = ModelKind::kThrust;
    s.estimate_delay = false;
    s.zero_order_hold = true;
    cases.push_back({"thrust, zoh", {FirstOrderFlight(3.87, 0.095, 0, 50, 0.2, 34, 0.72, 2.5, 0.4)}, s});
    ModelStructure h;
    h.kind = ModelKind::kSecondOrder;
    h.estimate_delay = true;
    cases.push_back({"second order + delay", {SecondOrderFlight(-0.86, 0.09, 0.05, 0.1, 50, 0.01, 35)}, h});
    h.kind = ModelKind::kSecondOrderTied;
    h.estimate_offsets = false;
    cases.push_back(
        {"tied, offsets fixed", {SecondOrderFlight(-0.86, 0.077, 0.077, 0.087, 50, 0.01, 36)}, h});
    ModelStructure y;
    y.kind = ModelKind::kYaw;
    y.yaw = {0.05423, 9.2994, 0.095583, (0.03356 - 0.03122) / 0.05423};
    Experiment ye = YawFlight(0.013, 0.006, 0.01, 37);
    for (auto& u : ye.u.Mutable()) u -= 0.006;
    cases.push_back({"yaw", {ye}, y});
  }
  for (const Case& c : cases) {
    FitOptions streaming, dense;
    dense.solver = FitSolver::kDense;
    // The solvers are compared, not the verdict: the fixed offsets of one case leave a model error.
    streaming.max_model_error = dense.max_model_error = 100;
    const FitResult a = FitProcessModel(c.ex, c.s, streaming), b = FitProcessModel(c.ex, c.s, dense);
    ASSERT_TRUE(a.IsUsable()) << c.name << ": " << a.BriefReport();
    ASSERT_TRUE(b.IsUsable()) << c.name << ": " << b.BriefReport();
    ASSERT_EQ(a.parameters.size(), b.parameters.size()) << c.name;
    for (std::size_t i = 0; i < a.parameters.size(); ++i) {
      const ParameterEstimate &pa = a.parameters[i], &pb = b.parameters[i];
      EXPECT_EQ(pa.name, pb.name);
      // The same optimum to 6 digits, the same uncertainty to 4 (one Jacobian, two factorisations).
      EXPECT_NEAR(pa.value, pb.value, 1e-6 * std::max(std::abs(pb.value), pb.std))
          << c.name << " " << pa.name;
      EXPECT_NEAR(pa.std, pb.std, 1e-4 * pb.std) << c.name << " " << pa.name;
    }
    EXPECT_NEAR(a.fit_percent, b.fit_percent, 1e-6) << c.name;
    for (std::size_t j = 0; j < a.initial.size(); ++j) {
      const std::vector<double> na = a.initial[j].Packed(), nb = b.initial[j].Packed();
      for (std::size_t l = 0; l < na.size(); ++l)
        EXPECT_NEAR(na[l], nb[l], 1e-5 * (1 + std::abs(nb[l]))) << c.name;
    }
  }
}

TEST(Lti, ExpmAgainstClosedForms) {
  Eigen::Matrix<double, 2, 2> m;
  m << 0, 1, -4, 0;  // harmonic oscillator, omega = 2
  const auto e = Expm<double, 2>(m * 0.7);
  EXPECT_NEAR(e(0, 0), std::cos(1.4), 1e-14);
  EXPECT_NEAR(e(0, 1), std::sin(1.4) / 2, 1e-14);
  EXPECT_NEAR(e(1, 0), -2 * std::sin(1.4), 1e-14);
  Eigen::Matrix<double, 1, 1> a;
  a << -30.0;  // large norm: scaling and squaring
  EXPECT_NEAR((Expm<double, 1>(a))(0, 0), std::exp(-30.0), 1e-26);
}

TEST(Lti, FohDiscretisationIsExactForRamps) {
  // y' = (-y + K u)/tau driven by a ramp u = t: exact solution y = K (t - tau (1 - e^{-t/tau})).
  const double K = 2, tau = 0.3, h = 0.05;
  Eigen::Matrix<double, 1, 1> A, B;
  FirstOrderMatrices(K, tau, &A, &B);
  const auto d = DiscretiseFoh<double, 1, 1>(A, B, h);
  double x = 0;
  for (int k = 0; k < 40; ++k) x = d.phi(0, 0) * x + d.g0(0, 0) * (k * h) + d.g1(0, 0) * h;
  const double t = 40 * h;
  EXPECT_NEAR(x, K * (t - tau * (1 - std::exp(-t / tau))), 1e-12);
}

// Jacobians of every residual against finite differences (ceres::GradientChecker).
TEST(Estimator, ResidualJacobiansMatchFiniteDifferences) {
  const Experiment first = FirstOrderFlight(-2.3, 0.034, 0.03, 50, 0.01, 1);
  const Experiment second = SecondOrderFlight(-0.86, 0.09, 0.06, 0.1, 50, 0.003, 2);
  const Experiment yaw = YawFlight(0.013, 0.004, 0.01, 3);
  ModelStructure s1;
  s1.kind = ModelKind::kFirstOrder;
  s1.estimate_delay = true;
  ModelStructure s2 = s1;
  s2.kind = ModelKind::kSecondOrder;
  ModelStructure s3 = s1;
  s3.kind = ModelKind::kSecondOrderTied;
  ModelStructure sy;
  sy.kind = ModelKind::kYaw;
  sy.estimate_delay = true;
  sy.yaw = {0.05423, 9.2994, 0.095583, 0.043};
  double err = 0;
  // Delays off the sample grid, so the interpolation derivative is smooth where checked.
  EXPECT_TRUE(
      CheckResidualJacobians(first, s1, FirstOrderRate<>{-2.2, 0.04, 0.033}, 0.033, {0.01, {-0.1}}, &err))
      << err;
  EXPECT_TRUE(CheckResidualJacobians(second, s2, GyroHover<>{-0.8, 0.1, 0.05, 0.091}, 0.091,
                                     {0.0, {-0.05, 0.01}}, &err))
      << err;
  EXPECT_TRUE(CheckResidualJacobians(second, s3, GyroHover<>{-0.8, 0.08, 0.08, 0.091}, 0.091,
                                     {0.0, {-0.05, 0.01}}, &err))
      << err;
  EXPECT_TRUE(CheckResidualJacobians(yaw, sy, YawTorque<>{0.012, sy.yaw}, 0.011, {0.003, {0.01, 0.02}}, &err))
      << err;
}

// The streaming solver's J^T J and J^T r (hand-written sensitivities for all but yaw, Jets for
// yaw) against those of the autodiff Jacobian, with the delay free and fixed, first-order and
// zero-order hold, off and on the sample grid.
TEST(Estimator, StreamingNormalEquationsMatchAutodiff) {
  const Experiment first = FirstOrderFlight(-2.3, 0.034, 0.03, 50, 0.01, 1);
  const Experiment second = SecondOrderFlight(-0.86, 0.09, 0.06, 0.1, 50, 0.003, 2);
  const Experiment yaw = YawFlight(0.013, 0.004, 0.01, 3);
  for (const bool delay : {false, true}) {
    for (const bool zoh : {false, true}) {
      SCOPED_TRACE(testing::Message() << "delay " << delay << ", zoh " << zoh);
      ModelStructure s;
      s.estimate_delay = delay;
      s.zero_order_hold = zoh;
      double err = 0;
      s.kind = ModelKind::kFirstOrder;
      EXPECT_TRUE(CheckStreamingNormalEquations(first, s, FirstOrderRate<>{-2.2, 0.04, 0.033}, 0.033,
                                                {0.01, {-0.1}}, &err))
          << err;
      EXPECT_TRUE(CheckStreamingNormalEquations(first, s, FirstOrderRate<>{-2.2, 0.04, 0.04}, 0.04,
                                                {0.01, {-0.1}}, &err))
          << err;  // on the grid: two whole samples
      s.kind = ModelKind::kThrust;
      EXPECT_TRUE(
          CheckStreamingNormalEquations(first, s, RotorThrust<>{1.9, 0.05, 0.013}, 0.013, {0.2, {0.1}}, &err))
          << err;
      s.kind = ModelKind::kSecondOrder;
      EXPECT_TRUE(CheckStreamingNormalEquations(second, s, GyroHover<>{-0.8, 0.1, 0.05, 0.091}, 0.091,
                                                {0.02, {-0.05, 0.01}}, &err))
          << err;
      s.kind = ModelKind::kSecondOrderTied;
      EXPECT_TRUE(CheckStreamingNormalEquations(second, s, GyroHover<>{-0.8, 0.08, 0.08, 0.091}, 0.091,
                                                {0.02, {-0.05, 0.01}}, &err))
          << err;
      s.kind = ModelKind::kYaw;
      s.yaw = {0.05423, 9.2994, 0.095583, 0.043};
      EXPECT_TRUE(CheckStreamingNormalEquations(yaw, s, YawTorque<>{0.012, s.yaw}, 0.011,
                                                {0.003, {0.01, 0.02}}, &err))
          << err;
    }
  }
}

// Issue 28's reduced model: a rate loop faster than the log's sample (tau 2 ms at 250 Hz, a delay of
// 4.37 ms between samples) is written as the gain with a delay, both within 3 of their own standard
// deviations of the truth, the first order's undetermined tau as 0; simulating the reduced model
// gives the fit's own output, and a two-pole model with such a lag is refused, naming the model with
// a pole fewer, instead of written with a number the data do not give.
TEST(Estimator, ALagBelowOneSampleIsWrittenAsTheGainWithADelay) {
  const double K = -2.3167, tau = 0.002, delay = 0.00437;
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  s.estimate_delay = true;
  int reduced = 0;
  for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    const Experiment e = FirstOrderFlight(K, tau, delay, 250, 0.03, seed);
    const FitResult r = FitProcessModel({e}, s, {});
    if (!IsReduced(r.model)) {
      // At 250 Hz a 2 ms lag may still be told from zero by a flight; then it is determined.
      EXPECT_LE(r.Std("tau"), 0.2 * r.Value("tau")) << seed << ": " << r.BriefReport();
      continue;
    }
    ++reduced;
    ASSERT_TRUE(r.IsUsable()) << seed << ": " << r.BriefReport();
    ASSERT_EQ(r.parameters.size(), 2u);
    EXPECT_EQ(r.parameters[1].name, "delay");
    ExpectWithin3Sigma(r, "K", K);
    // The gain with a delay matches the lag with the delay it stands for: tau + delay to first order.
    EXPECT_NEAR(r.Value("delay"), delay + tau, std::max(3 * r.Std("delay"), 0.05 * (delay + tau))) << seed;
    EXPECT_LT(r.Std("delay"), 0.2 * r.Value("delay"));
    const std::vector<double> again = SimulateWithEstimatedInitialState(e, s, r.model);
    ASSERT_EQ(again.size(), r.simulated[0].size());
    for (std::size_t k = 0; k < again.size(); k += 97) EXPECT_NEAR(again[k], r.simulated[0][k], 1e-9) << k;
    const std::complex<double> h1 = FrequencyResponse(r.model, 2 * std::numbers::pi * 3.0);
    EXPECT_NEAR(std::abs(h1), std::abs(r.Value("K")), 1e-12);  // a gain: flat
  }
  EXPECT_GE(reduced, 2);
  // A second-order model with one such lag: refused (the hover angle's two poles, the fast one below
  // a sample at 50 Hz).
  ModelStructure two;
  two.kind = ModelKind::kSecondOrder;
  two.estimate_delay = true;
  const Experiment e2 = FirstOrderFlight(K, 0.08, 0.02, 50, 0.01, 7);
  const FitResult r2 = FitProcessModel({e2}, two, {});
  ASSERT_FALSE(r2.IsUsable()) << r2.BriefReport();
  bool named = false;
  for (const FitProblem& p : r2.problems)
    named |= p.kind == FitProblem::Kind::kUndetermined &&
             p.message.find("below one sample (20 ms)") != std::string::npos &&
             p.message.find("a pole fewer") != std::string::npos;
  EXPECT_TRUE(named) << r2.BriefReport();
}

}  // namespace
}  // namespace crossid
