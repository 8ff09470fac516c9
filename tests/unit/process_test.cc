// The generic process models (MATLAB procest's structures): names, frequency responses against
// their transfer functions written out by hand, the estimator's derivatives, and every structure
// recovered from a seeded synthetic flight of its own.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "fit/estimator.h"
#include "model/models.h"
#include "synthetic.h"

namespace crossid {
namespace {

using C = std::complex<double>;
using test::SweepInput;
using test::Synthesize;

TEST(Process, StructureNamesParseAsProcestWritesThem) {
  bool d = false;
  EXPECT_EQ(ParseProcessStructure("P1", &d), ProcessStructure::kP1);
  EXPECT_FALSE(d);
  EXPECT_EQ(ParseProcessStructure("P2D", &d), ProcessStructure::kP2);
  EXPECT_TRUE(d);
  EXPECT_EQ(ParseProcessStructure("P2DI", &d), ProcessStructure::kP2I);
  EXPECT_TRUE(d);
  EXPECT_EQ(ParseProcessStructure("P1ID", &d), ProcessStructure::kP1I);  // letters in any order
  EXPECT_TRUE(d);
  EXPECT_EQ(ParseProcessStructure("p2zd", &d), ProcessStructure::kP2Z);
  EXPECT_EQ(ParseProcessStructure("P2DU", &d), ProcessStructure::kP2U);
  EXPECT_EQ(ParseProcessStructure("P3D", &d), ProcessStructure::kP3);
  EXPECT_EQ(ParseProcessStructure("P0D", &d), ProcessStructure::kP0);  // a gain with a delay
  EXPECT_TRUE(d);
  EXPECT_EQ(ParseProcessStructure("P0DI", &d), ProcessStructure::kP0I);  // an integrator with a delay
  EXPECT_TRUE(d);
  EXPECT_STREQ(Name(ProcessStructure::kP0I), "P0I");
  for (const char* bad : {"", "P", "P0Z", "P0U", "P4", "P3I", "P3Z", "P1Z", "P1U", "P2IZ", "P2UI", "P2DD",
                          "P2X", "Q2D", "P2 D", "P22"}) {
    EXPECT_FALSE(ParseProcessStructure(bad, &d)) << bad;
  }
  EXPECT_STREQ(Name(ProcessStructure::kP2U), "P2U");
}

TEST(Process, FrequencyResponsesAreTheirTransferFunctions) {
  const double K = 3.0, T1 = 0.4, T2 = 0.05, T3 = 0.01, Tz = 0.2, Tw = 0.08, zeta = 0.3, Td = 0.012;
  for (double w : {0.1, 1.0, 7.0, 40.0, 300.0}) {
    const C s(0, w), delay = std::exp(-s * Td);
    const auto near = [&](const ProcessModel& m, C want, const char* what) {
      const C got = FrequencyResponse(m, w);
      EXPECT_LT(std::abs(got - want), 1e-10 * std::abs(want))
          << what << " at " << w << ": " << got << " vs " << want;
    };
    ProcessP1<> p1;
    p1.K = K, p1.Tp1 = T1, p1.Td = Td;
    near(p1, K / (1.0 + T1 * s) * delay, "P1D");
    ProcessP2<> p2;
    p2.K = K, p2.Tp1 = T1, p2.Tp2 = T2, p2.Td = Td;
    near(p2, K / ((1.0 + T1 * s) * (1.0 + T2 * s)) * delay, "P2D");
    ProcessP3<> p3;
    p3.K = K, p3.Tp1 = T1, p3.Tp2 = T2, p3.Tp3 = T3, p3.Td = Td;
    near(p3, K / ((1.0 + T1 * s) * (1.0 + T2 * s) * (1.0 + T3 * s)) * delay, "P3D");
    ProcessP1I<> p1i;
    p1i.K = K, p1i.Tp1 = T1, p1i.Td = Td;
    near(p1i, K / (s * (1.0 + T1 * s)) * delay, "P1DI");
    ProcessP0I<> p0i;
    p0i.K = K, p0i.Td = Td;
    near(p0i, K / s * delay, "P0DI");
    ProcessP2I<> p2i;
    p2i.K = K, p2i.Tp1 = T1, p2i.Tp2 = T2, p2i.Td = Td;
    near(p2i, K / (s * (1.0 + T1 * s) * (1.0 + T2 * s)) * delay, "P2DI");
    ProcessP2Z<> p2z;
    p2z.K = K, p2z.Tp1 = T1, p2z.Tp2 = T2, p2z.Tz = Tz, p2z.Td = Td;
    near(p2z, K * (1.0 + Tz * s) / ((1.0 + T1 * s) * (1.0 + T2 * s)) * delay, "P2DZ");
    p2z.Tz = -Tz;  // a non-minimum-phase zero
    near(p2z, K * (1.0 - Tz * s) / ((1.0 + T1 * s) * (1.0 + T2 * s)) * delay, "P2DZ, Tz < 0");
    ProcessP2U<> p2u;
    p2u.K = K, p2u.Tw = Tw, p2u.Zeta = zeta, p2u.Td = Td;
    near(p2u, K / (1.0 + 2.0 * zeta * Tw * s + Tw * Tw * s * s) * delay, "P2DU");
  }
  // Names and values in the estimator's order, the delay last.
  ProcessP2Z<> m;
  m.K = 1, m.Tp1 = 2, m.Tp2 = 3, m.Tz = 4, m.Td = 5;
  EXPECT_EQ(ParameterNames(m), (std::vector<std::string>{"K", "Tp1", "Tp2", "Tz", "Td"}));
  EXPECT_EQ(ParameterValues(m), (std::vector<double>{1, 2, 3, 4, 5}));
  EXPECT_EQ(TimeScale(m), 3);
  ProcessP1I<> integ;
  integ.K = 1, integ.Tp1 = 0.05;
  EXPECT_EQ(TimeScale(integ), 1.0);  // an integrator's error builds up over seconds
}

// A flight of `m` (its own state-space matrices) on a sweep, sampled at `rate` with noise.
template <typename M>
Experiment FlightOf(const M& m, double rate, double noise, std::uint64_t seed, double offset) {
  constexpr int N = M::kStates;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, 1> B1;
  m.StateSpace(&A, &B1);
  const Eigen::Matrix<double, N, Eigen::Dynamic> B = B1;
  SweepInput in;
  in.f0 = 0.1;
  in.f1 = 15.0;
  in.duration = 60;
  in.amplitude = 0.1;
  return Synthesize<N>(A, B, in, nullptr, m.Td, rate, in.Total(), noise, seed,
                       Eigen::Matrix<double, N, 1>::Zero(), offset);
}

template <typename M>
void ExpectRecovered(const M& truth, ModelKind kind, double noise, double tolerance) {
  SCOPED_TRACE(Name(M::kStructure));
  const bool integrates = M::kIntegrates;
  const Experiment e = FlightOf(truth, 200, noise, 7, integrates ? 0.0 : 0.3);
  ModelStructure s;
  s.kind = kind;
  s.estimate_delay = true;
  FitOptions o;
  o.max_delay_s = 0.1;
  const FitResult r = FitProcessModel({e}, s, o);
  EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
  const std::vector<std::string> names = ParameterNames(truth);
  const std::vector<double> want = ParameterValues(truth);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const double v = r.Value(names[i]), sd = r.Std(names[i]);
    EXPECT_NEAR(v, want[i], tolerance * std::abs(want[i]) + 2e-4) << names[i];
    EXPECT_LE(std::abs(v - want[i]), 4 * sd + 0.01 * std::abs(want[i]) + 2e-4)
        << names[i] << " = " << v << " +- " << sd << ", truth " << want[i];
  }
}

// Within a few percent, and within 4 standard deviations; with three lags (P3, P2I) the fastest
// pole and the delay trade against each other (their sum is what the band determines), so those
// two are held to 25 % and to their uncertainties.
// The discrete response of a first-order model held over each sample, against its closed form
// K (1 - a) z^-1 / (1 - a z^-1), a = e^(-h / tau), with a delay of 2.4 samples as the time-domain
// fit applies it (z^-2 (0.6 + 0.4 z^-1)); interpolated (foh) it is the continuous response at low
// frequency.
TEST(Process, DiscreteResponsesAreTheirDifferenceEquations) {
  const double K = -2.3, tau = 0.03, h = 0.01;
  const FirstOrderRate<> m{K, tau, 2.4 * h};
  const double a = std::exp(-h / tau);
  for (const double f : {0.5, 5.0, 20.0, 49.0}) {
    const double w = 2 * std::numbers::pi * f;
    const std::complex<double> z = std::exp(std::complex<double>(0, w * h));
    const std::complex<double> want = K * (1 - a) / z / (1.0 - a / z) / (z * z) * (0.6 + 0.4 / z);
    EXPECT_LT(std::abs(DiscreteFrequencyResponse(ProcessModel(m), w, h, true) - want), 1e-12 * std::abs(want))
        << f;
  }
  const double w = 2 * std::numbers::pi * 0.5;
  const std::complex<double> c = FrequencyResponse(ProcessModel(m), w);
  EXPECT_LT(std::abs(DiscreteFrequencyResponse(ProcessModel(m), w, h, false) / c - 1.0), 2e-3);
  // A second-order model: the held response is the continuous one lagged by about half a sample
  // at low frequency.
  const GyroHover<> g{0.86, 0.08, 0.05, 0.0};
  const std::complex<double> held = DiscreteFrequencyResponse(ProcessModel(g), w, h, true);
  const std::complex<double> cont = FrequencyResponse(ProcessModel(g), w);
  EXPECT_NEAR(std::abs(held) / std::abs(cont), 1, 1e-3);
  EXPECT_NEAR(std::arg(cont / held) / w, h / 2, 0.02 * h);
}

TEST(Process, EveryStructureIsRecoveredFromItsOwnFlight) {
  ProcessP1<> p1;
  p1.K = 2.5, p1.Tp1 = 0.15, p1.Td = 0.02;
  ExpectRecovered(p1, ProcessKind(ProcessStructure::kP1), 0.01, 0.03);
  ProcessP2<> p2;  // the ArduPilot mixer-roll plant: b = 45, d = 1.6, tau_m = 0.024
  p2.K = 45 / 1.6, p2.Tp1 = 1 / 1.6, p2.Tp2 = 0.024, p2.Td = 0.0075;
  ExpectRecovered(p2, ProcessKind(ProcessStructure::kP2), 0.05, 0.03);
  ProcessP3<> p3;
  p3.K = 1.2, p3.Tp1 = 0.5, p3.Tp2 = 0.12, p3.Tp3 = 0.03, p3.Td = 0.01;
  ExpectRecovered(p3, ProcessKind(ProcessStructure::kP3), 0.002, 0.25);
  ProcessP1I<> p1i;  // an angle from a rate command
  p1i.K = 1.8, p1i.Tp1 = 0.06, p1i.Td = 0.015;
  ExpectRecovered(p1i, ProcessKind(ProcessStructure::kP1I), 0.002, 0.03);
  ProcessP2I<> p2i;
  p2i.K = 1.8, p2i.Tp1 = 0.2, p2i.Tp2 = 0.03, p2i.Td = 0.01;
  ExpectRecovered(p2i, ProcessKind(ProcessStructure::kP2I), 0.002, 0.25);
  ProcessP2Z<> p2z;
  p2z.K = 1.5, p2z.Tp1 = 0.3, p2z.Tp2 = 0.05, p2z.Tz = 0.1, p2z.Td = 0.01;
  ExpectRecovered(p2z, ProcessKind(ProcessStructure::kP2Z), 0.003, 0.05);
  ProcessP2U<> p2u;  // an underdamped rate loop
  p2u.K = 1.05, p2u.Tw = 0.03, p2u.Zeta = 0.45, p2u.Td = 0.005;
  ExpectRecovered(p2u, ProcessKind(ProcessStructure::kP2U), 0.01, 0.03);
  ProcessP0I<> p0i;  // a bare airframe's torque to rate, its lag below the band
  p0i.K = 4.0, p0i.Td = 0.012;
  ExpectRecovered(p0i, ProcessKind(ProcessStructure::kP0I), 0.002, 0.03);
}

// P0D, y = K u(t - Td): the delayed input passes straight to the output (Feedthrough), its one
// state the constant offset. A flight of it written out by hand (the sweep at t - Td, between
// samples), and the fit of the pure gain's structure gives K and Td back; its response is
// K e^(-j w Td) at every frequency, w = 0 included; its derivatives (through the feedthrough) match
// finite differences and the streaming pass.
Experiment GainFlight(double K, double Td, double offset, double rate, double noise, std::uint64_t seed) {
  SweepInput in;
  in.f0 = 0.1;
  in.f1 = 15.0;
  in.duration = 60;
  in.amplitude = 0.1;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, noise);
  Experiment e;
  e.source = "synthetic.log";
  e.h = 1.0 / rate;
  const auto n = static_cast<std::size_t>(std::floor(in.Total() * rate)) + 1;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * e.h;
    e.u.Mutable().push_back(in(t));
    e.y.Mutable().push_back(K * in(t - Td) + offset + g(rng));
  }
  e.t1 = static_cast<double>(n - 1) * e.h;
  return e;
}

TEST(Process, AGainWithADelayIsP0D) {
  ProcessP0<> m;
  m.K = -1.7, m.Td = 0.0132;
  const double w = 2 * std::numbers::pi * 7;
  EXPECT_LT(std::abs(FrequencyResponse(ProcessModel(m), w) - m.K * std::exp(C(0, -w * m.Td))), 1e-12);
  EXPECT_NEAR(FrequencyResponse(ProcessModel(m), 0.0).real(), m.K, 1e-12);  // no singular A at w = 0
  const double h = 0.005, f = m.Td / h - 2;  // 2.64 samples: z^-2 (1 - f + f z^-1)
  const C z = std::exp(C(0, w * h));
  EXPECT_LT(
      std::abs(DiscreteFrequencyResponse(ProcessModel(m), w, h, false) - m.K / (z * z) * (1 - f + f / z)),
      1e-12);
  EXPECT_EQ(TimeScale(m), 0.0);  // the residual tests take two samples

  // At 1 kHz: the fit takes the input as linear between samples, which at 200 Hz flattens the
  // sweep's 15 Hz end by up to (w h)^2 / 8 = 2.8 % between samples (K came out 0.8 % low there).
  const Experiment e = GainFlight(m.K, m.Td, 0.3, 1000, 0.01, 11);
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP0);
  s.estimate_delay = true;
  FitOptions o;
  o.max_delay_s = 0.05;
  const FitResult r = FitProcessModel({e}, s, o);
  EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
  EXPECT_NEAR(r.Value("K"), m.K, 4 * r.Std("K") + 1e-4);
  EXPECT_NEAR(r.Value("Td"), m.Td, 4 * r.Std("Td") + 1e-5);
  EXPECT_LT(r.Std("Td"), 2e-4);
  EXPECT_NEAR(r.initial[0].state[0], 0.3, 2e-3);  // the offset, carried by the one state

  const InitialCondition nu{0.0, {0.02}};
  for (const bool zoh : {false, true}) {
    ModelStructure c = s;
    c.zero_order_hold = zoh;
    c.estimate_offsets = false;
    double err = 0;
    EXPECT_TRUE(CheckResidualJacobians(e, c, m, m.Td, nu, &err)) << err;
    EXPECT_TRUE(CheckStreamingNormalEquations(e, c, m, m.Td, nu, &err)) << err;
  }
}

TEST(Process, TheSlowerPoleIsReportedFirst) {
  ProcessP2<> truth;
  truth.K = 2, truth.Tp1 = 0.05, truth.Tp2 = 0.4;  // given fast first
  const Experiment e = FlightOf(truth, 100, 0.005, 3, 0.1);
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP2);
  const FitResult r = FitProcessModel({e}, s, {});
  const auto& m = r.Model<ProcessP2<>>();
  EXPECT_NEAR(m.Tp1, 0.4, 0.02);
  EXPECT_NEAR(m.Tp2, 0.05, 0.005);
  EXPECT_GT(r.Std("Tp1"), r.Std("Tp2"));  // the standard deviations moved with their poles
}

TEST(Process, DerivativesMatchFiniteDifferencesAndTheStreamingPass) {
  ProcessP2U<> u;
  u.K = 1.0, u.Tw = 0.03, u.Zeta = 0.5, u.Td = 0.0132;
  ProcessP2Z<> z;
  z.K = 1.5, z.Tp1 = 0.3, z.Tp2 = 0.05, z.Tz = 0.1, z.Td = 0.0132;
  ProcessP3<> p3;
  p3.K = 1.2, p3.Tp1 = 0.5, p3.Tp2 = 0.12, p3.Tp3 = 0.03, p3.Td = 0.0132;
  ProcessP2I<> i2;
  i2.K = 1.8, i2.Tp1 = 0.2, i2.Tp2 = 0.03, i2.Td = 0.0132;
  ProcessP1I<> i1;
  i1.K = 1.8, i1.Tp1 = 0.06, i1.Td = 0.0132;
  ProcessP0I<> i0;
  i0.K = 4.0, i0.Td = 0.0132;
  const auto check = [](const auto& m, ModelKind kind) {
    SCOPED_TRACE(Name(std::decay_t<decltype(m)>::kStructure));
    const Experiment e = FlightOf(m, 100, 0.01, 5, 0.0);
    const InitialCondition nu{0.01, std::vector<double>(std::decay_t<decltype(m)>::kStates, 0.01)};
    for (const bool zoh : {false, true}) {
      ModelStructure s;
      s.kind = kind;
      s.estimate_delay = true;
      s.zero_order_hold = zoh;
      double err = 0;
      EXPECT_TRUE(CheckResidualJacobians(e, s, m, m.Td, nu, &err)) << err;
      EXPECT_TRUE(CheckStreamingNormalEquations(e, s, m, m.Td, nu, &err)) << err;
    }
  };
  check(u, ProcessKind(ProcessStructure::kP2U));
  check(z, ProcessKind(ProcessStructure::kP2Z));
  check(p3, ProcessKind(ProcessStructure::kP3));
  check(i2, ProcessKind(ProcessStructure::kP2I));
  check(i1, ProcessKind(ProcessStructure::kP1I));
  check(i0, ProcessKind(ProcessStructure::kP0I));
}

}  // namespace
}  // namespace crossid
