// Models fitted in the frequency domain with CIFER's cost (frequency/fit.h): seeded synthetic
// open-loop sweeps of known models, the parameters recovered within their Cramer-Rao bounds, the
// cost against hand-computed values, and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "frequency/fit.h"
#include "synthetic.h"

namespace crossid {
namespace {

template <typename M>
Experiment Sweep(const M& m, double rate, double f1, double duration, double noise, std::uint64_t seed,
                 double f0 = 0.1) {
  test::SweepInput in;
  in.f0 = f0;
  in.f1 = f1;
  in.duration = duration;
  in.amplitude = 0.1;
  return test::ModelSweep(m, in, rate, noise, seed);
}

// A stationary broadband input: a multisine of `n` log-spaced tones from f0 to f1 Hz with seeded
// random phases (a frequency response's ideal excitation: no sweep edges, every band excited all
// the time).
template <typename M>
Experiment Multisine(const M& m, double rate, double f0, double f1, double duration, double noise,
                     std::uint64_t seed) {
  constexpr int N = M::kStates;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, 1> B1;
  m.StateSpace(&A, &B1);
  const Eigen::Matrix<double, N, Eigen::Dynamic> B = B1;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> phase(0, 2 * std::numbers::pi);
  std::vector<double> f, ph;
  const int n = 60;
  for (int k = 0; k < n; ++k) {
    f.push_back(f0 * std::pow(f1 / f0, k / (n - 1.0)));
    ph.push_back(phase(rng));
  }
  const auto u = [f, ph](double t) {
    double v = 0;
    for (std::size_t k = 0; k < f.size(); ++k) v += std::sin(2 * std::numbers::pi * f[k] * t + ph[k]);
    return 0.1 * v / std::sqrt(static_cast<double>(f.size()) / 2);
  };
  return test::Synthesize<N>(A, B, u, nullptr, DelayOf(m), rate, duration, noise, seed,
                             Eigen::Matrix<double, N, 1>::Zero(), 0.0);
}

void ExpectWithin(const FrequencyFitResult& r, const std::string& name, double truth, double relative) {
  for (const FrequencyParameter& p : r.parameters) {
    if (p.name != name) continue;
    EXPECT_NEAR(p.value, truth, relative * std::abs(truth)) << name;
    EXPECT_LE(std::abs(p.value - truth), 4 * p.cramer_rao)
        << name << " = " << p.value << " CR " << p.cramer_rao << ", truth " << truth;
    EXPECT_LE(p.insensitivity, p.cramer_rao * 1.0001) << name;  // holding the others can only help
    return;
  }
  ADD_FAILURE() << "no parameter " << name;
}

TEST(FrequencyFit, FirstOrderRateFromAnOpenLoopSweep) {
  const FirstOrderRate<> truth{-2.3167, 0.033855, 0.0};  // Table 3.7, cruise roll
  const Experiment e = Sweep(truth, 100, 8, 120, 0.02, 11);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  const FrequencyFitResult r = FitFrequencyDomain({e}, s, FirstOrderRate<>{-3.0, 0.06, 0.0}, {});
  EXPECT_TRUE(r.converged) << r.report;
  ExpectWithin(r, "K", truth.K, 0.02);
  ExpectWithin(r, "tau", truth.tau, 0.03);
  EXPECT_LT(r.cost, 5);  // a right model: CIFER's "excellent" is 50
  EXPECT_GT(r.points, 100u);
  EXPECT_LT(r.band_lo_hz, 0.3);
  EXPECT_GT(r.band_hi_hz, 6);
  EXPECT_EQ(r.parameters.size(), 2u);  // no delay asked for
}

TEST(FrequencyFit, TheSystemIdPlantWithItsDelay) {
  ProcessP2<> truth;  // b = 45, d = 1.6, tau_m = 24 ms, Td = 7.5 ms
  truth.K = 45 / 1.6, truth.Tp1 = 1 / 1.6, truth.Tp2 = 0.024, truth.Td = 0.0075;
  // A multisine over 0.05-15 Hz: a linear sweep to 15 Hz passes the pole at 0.25 Hz in one cycle,
  // and a sweep's band edges bias a response estimated with long windows (docs/frequency-domain.md).
  const Experiment e = Multisine(truth, 400, 0.05, 15, 200, 0.05, 12);
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP2);
  s.estimate_delay = true;
  ProcessP2<> start = truth;
  start.K *= 1.3, start.Tp1 *= 0.7, start.Tp2 *= 1.5, start.Td = 0.002;
  FrequencyFitOptions o;
  o.f_max_hz = 15;
  o.composite.f_max_hz = 15;
  const FrequencyFitResult r = FitFrequencyDomain({e}, s, start, o);
  EXPECT_TRUE(r.converged) << r.report;
  ExpectWithin(r, "K", truth.K, 0.05);
  ExpectWithin(r, "Tp1", truth.Tp1, 0.05);
  ExpectWithin(r, "Tp2", truth.Tp2, 0.05);
  ExpectWithin(r, "Td", truth.Td, 0.1);
  EXPECT_LT(r.cost, 10);
  const auto& m = std::get<ProcessP2<>>(r.model);
  EXPECT_NEAR(m.K / m.Tp1, 45, 0.05 * 45);  // b
}

// A start in another phase wrap: from a delay of 120 ms (the truth's 7.5 ms plus a period and a
// half at 12 Hz), and poles swapped and misplaced, the fit from that start alone stops in a local
// minimum far above CIFER's bar; the grid's starts find the truth's basin, and the result is that fit.
TEST(FrequencyFit, TheGridsStartsFindTheGlobalMinimum) {
  ProcessP2<> truth;
  truth.K = 45 / 1.6, truth.Tp1 = 1 / 1.6, truth.Tp2 = 0.024, truth.Td = 0.0075;
  const Experiment e = Multisine(truth, 400, 0.05, 15, 200, 0.05, 12);
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP2);
  s.estimate_delay = true;
  ProcessP2<> start;
  start.K = -5, start.Tp1 = 0.004, start.Tp2 = 0.002, start.Td = 0.12;
  FrequencyFitOptions o;
  o.f_max_hz = 15;
  o.composite.f_max_hz = 15;
  o.grid_starts = 0;
  const FrequencyFitResult alone = FitFrequencyDomain({e}, s, start, o);
  ASSERT_EQ(alone.starts.size(), 1u);
  EXPECT_GT(alone.cost, 1000) << "the single start did not fail: the test shows nothing";
  EXPECT_FALSE(alone.IsUsable());
  o.grid_starts = 3;
  const FrequencyFitResult r = FitFrequencyDomain({e}, s, start, o);
  // The given start, three grid points (the best, no two neighbours, no pole order twice), and the
  // kept grid fit refitted on the response whose windows follow it.
  ASSERT_EQ(r.starts.size(), 5u);
  EXPECT_EQ(r.starts[0].origin, "given");
  EXPECT_NEAR(r.starts[0].cost, alone.cost, 1e-6 * alone.cost);  // the same fit from the same start
  EXPECT_EQ(r.kept_start, r.starts.size() - 1);
  EXPECT_EQ(r.starts.back().origin, "refit");
  EXPECT_NEAR(r.starts.back().cost, r.cost, 1e-12 * r.cost);
  double grid_best = INFINITY;
  for (std::size_t i = 1; i + 1 < r.starts.size(); ++i) {
    EXPECT_EQ(r.starts[i].origin, "grid");
    EXPECT_LT(r.starts[i].start_cost, alone.starts[0].start_cost);
    grid_best = std::min(grid_best, r.starts[i].cost);
  }
  EXPECT_LT(grid_best, 10);
  EXPECT_LT(r.cost, 10);
  EXPECT_TRUE(r.IsUsable());
  ExpectWithin(r, "K", truth.K, 0.05);
  ExpectWithin(r, "Tp1", truth.Tp1, 0.05);
  ExpectWithin(r, "Tp2", truth.Tp2, 0.05);
  ExpectWithin(r, "Td", truth.Td, 0.1);
  // A first-order model from a start of the wrong sign and a tenfold time constant: the grid's
  // gain takes the response's sign.
  const FirstOrderRate<> lag{-2.3167, 0.033855, 0.0};
  const Experiment e1 = Sweep(lag, 100, 8, 120, 0.02, 11);
  ModelStructure s1;
  s1.kind = ModelKind::kFirstOrder;
  const FrequencyFitResult r1 = FitFrequencyDomain({e1}, s1, FirstOrderRate<>{3.0, 0.5, 0.0}, {});
  ExpectWithin(r1, "K", lag.K, 0.02);
  ExpectWithin(r1, "tau", lag.tau, 0.03);
}

// J by hand: a model 50 % too strong everywhere misses every magnitude by 20 log10 1.5 = 3.52 dB
// and no phase, so J = 20/n sum W (3.52)^2 = 20 W (3.52)^2 with W the mean coherence weight.
TEST(FrequencyFit, CiferCostAsDefined) {
  const FirstOrderRate<> truth{-2.3167, 0.033855, 0.0};
  const Experiment e = Sweep(truth, 100, 8, 120, 0.02, 13);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  const FrequencyFitResult r = FitFrequencyDomain({e}, s, truth, {});
  double w = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.in_band.size(); ++i) {
    if (!r.in_band[i]) continue;
    const double g = 1.58 * (1 - std::exp(-r.response.coherence[i]));
    w += g * g;
    ++n;
  }
  w /= static_cast<double>(n);
  // The fitted model scaled by 1.5: its own (small) misfit plus the 3.52 dB everywhere.
  FirstOrderRate<> strong = std::get<FirstOrderRate<>>(r.model);
  const double own = CiferCost(r.response, r.in_band, r.model, r.hold);
  EXPECT_NEAR(own, r.cost, 1e-9 * std::max(1.0, r.cost));
  strong.K *= 1.5;
  const double db = 20 * std::log10(1.5);
  // (|H| - 1.5 |T|) = (|H| - |T|) - 3.52 dB: J = own + 20 W 3.52^2 - 2 * 3.52 * (20/n) sum W (dH - dT)
  const double j = CiferCost(r.response, r.in_band, strong);
  EXPECT_NEAR(j, own + 20 * w * db * db, 0.1 * 20 * w * db * db);
  EXPECT_GT(j, 100);  // beyond CIFER's "acceptable"
}

// A model's time scale |d ln H / d omega| (the composite's window rule): a first-order lag's is
// tau / sqrt(1 + (w tau)^2), a pure delay adds its delay to the phase's part.
TEST(FrequencyFit, ResponseTimeScaleByHand) {
  const FirstOrderRate<> lag{-2.3167, 0.033855, 0.0};
  for (double f : {0.1, 1.0, 5.0, 20.0}) {
    const double w = 2 * std::numbers::pi * f, tau = 0.033855;
    EXPECT_NEAR(ResponseTimeScale(lag, f), tau / std::sqrt(1 + w * w * tau * tau), 1e-6 * tau) << f;
  }
  // With a delay T: d ln H / d w = -j T + d ln(lag) / d w, so |.|^2 = (T + phase part)^2 + (log
  // magnitude part)^2.
  const FirstOrderRate<> delayed{-2.3167, 0.033855, 0.1};
  const double w = 2 * std::numbers::pi * 2.0, tau = 0.033855, d = 1 + w * w * tau * tau;
  EXPECT_NEAR(ResponseTimeScale(delayed, 2.0), std::hypot(0.1 + tau / d, w * tau * tau / d), 1e-7);
}

// The yaw model (eq. 3.23) from its motor input conditioned on its second input p q: with a p q
// that partly follows the motors (0.3 of them, plus a sweep of its own) and a coupling large
// enough to matter, the conditioned response gives d within 3 % and 4 bounds, and over the fit's
// band it is closer to the model than the motors' plain response, which takes p q's share of r
// for theirs.
TEST(FrequencyFit, TheYawModelConditionedOnItsSecondInput) {
  YawTorque<> truth;
  truth.d = 0.013;
  truth.known = {0.05423, 9.2994, 0.095583, 2.0};
  Eigen::Matrix<double, 2, 2> A, B;
  truth.StateSpace(&A, &B);
  const Eigen::Matrix<double, 2, Eigen::Dynamic> Bd = B;
  test::SweepInput in, own;
  in.f0 = 0.2;
  in.f1 = 5;
  in.duration = 100;
  in.amplitude = 0.1;
  own.f0 = 5;  // downwards, so that the two pass each frequency at other times
  own.f1 = 0.2;
  own.duration = 100;
  own.amplitude = 0.1;
  const auto w = [in, own](double t) { return 0.3 * in(t) + own(t); };
  const Experiment e = test::Synthesize<2>(A, Bd, in, w, 0.0, 100, in.Total(), 0.02, 21);
  ModelStructure s;
  s.kind = ModelKind::kYaw;
  s.yaw = truth.known;
  YawTorque<> start = truth;
  start.d *= 1.4;
  FrequencyFitOptions o;
  o.f_min_hz = 0.2;
  o.f_max_hz = 5;
  const FrequencyFitResult r = FitFrequencyDomain({e}, s, start, o);
  EXPECT_TRUE(r.converged) << r.report;
  ExpectWithin(r, "d", 0.013, 0.03);
  const FrequencyResponseEstimate plain = CompositeFrequencyResponse({{e.u, e.y}}, 100, o.composite);
  ASSERT_EQ(plain.freq_hz, r.response.freq_hz);
  double err_plain = 0, err_conditioned = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < plain.freq_hz.size(); ++k) {
    if (!r.in_band[k]) continue;
    const std::complex<double> t =
        FrequencyResponse(ProcessModel(truth), 2 * std::numbers::pi * plain.freq_hz[k]);
    err_plain += std::abs(plain.h[k] / t - 1.0);
    err_conditioned += std::abs(r.response.h[k] / t - 1.0);
    ++n;
  }
  ASSERT_GT(n, 50u);
  EXPECT_LT(err_conditioned, 0.5 * err_plain) << err_conditioned / n << " against " << err_plain / n;
}

TEST(FrequencyFit, RefusalsNameTheLog) {
  const FirstOrderRate<> truth{-2.3167, 0.033855, 0.0};
  Experiment e = Sweep(truth, 100, 8, 60, 0.02, 14);
  e.source = "flight.log";
  // The yaw model without its second input, or with a reference.
  ModelStructure yaw;
  yaw.kind = ModelKind::kYaw;
  EXPECT_THROW(FitFrequencyDomain({e}, yaw, YawTorque<>{}, {}), Error);
  FrequencyFitOptions with_reference;
  with_reference.references = {e.u};
  Experiment both = e;
  both.w = e.u;
  EXPECT_THROW(FitFrequencyDomain({both}, yaw, YawTorque<>{}, with_reference), Error);
  // No input: no coherence anywhere.
  Experiment quiet = e;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  for (double& u : quiet.u.Mutable()) u = g(rng) * 1e-9;
  for (double& y : quiet.y.Mutable()) y = g(rng);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  try {
    FitFrequencyDomain({quiet}, s, truth, {});
    ADD_FAILURE() << "no error";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("flight.log: "), std::string::npos) << err.what();
    EXPECT_NE(std::string(err.what()).find("too few for a fit in the frequency domain"), std::string::npos);
  }
  FrequencyFitOptions bad;
  bad.min_coherence = 1.5;
  EXPECT_THROW(FitFrequencyDomain({e}, s, truth, bad), Error);
}

}  // namespace
}  // namespace crossid
namespace crossid {
namespace {

// The standard deviations a frequency-domain fit gives (the response's random error through the fit)
// cover the truth as a standard deviation should, on seeded open-loop flights: the thesis's cruise roll
// lag from a sweep and the SystemID plant with its delay from a multisine. Over 40 seeds each: 100 and
// 98 % within 2 of them for the lag, 100, 100, 95, 93 % for the second order; CIFER's Cramer-Rao bounds
// (the cost's residual variance, 20 points a decade) cover 68 and 85 %, and 90, 45, 85, 78 %.
TEST(FrequencyFit, TheStandardDeviationsCoverTheTruth) {
  const int runs = 8;
  int lag[2] = {0, 0}, lag_cr[2] = {0, 0}, p2[4] = {0, 0, 0, 0};
  const auto cr = [](const FrequencyFitResult& r, const char* name) -> double {
    for (const FrequencyParameter& p : r.parameters)
      if (p.name == name) return p.cramer_rao;
    return NAN;
  };
  for (int i = 0; i < runs; ++i) {
    const FirstOrderRate<> truth{-2.3167, 0.033855, 0.0};
    const Experiment e = Sweep(truth, 100, 8, 60, 0.05, 100 + static_cast<std::uint64_t>(i));
    ModelStructure s;
    s.kind = ModelKind::kFirstOrder;
    const FrequencyFitResult r = FitFrequencyDomain({e}, s, FirstOrderRate<>{-3.0, 0.06, 0.0}, {});
    const auto& m = std::get<FirstOrderRate<>>(r.model);
    const auto& sd = std::get<FirstOrderRate<>>(r.model_std);
    lag[0] += std::abs(m.K - truth.K) < 2 * sd.K;
    lag[1] += std::abs(m.tau - truth.tau) < 2 * sd.tau;
    lag_cr[0] += std::abs(m.K - truth.K) < 2 * cr(r, "K");
    lag_cr[1] += std::abs(m.tau - truth.tau) < 2 * cr(r, "tau");
  }
  for (int i = 0; i < runs; ++i) {
    ProcessP2<> truth;
    truth.K = 45 / 1.6, truth.Tp1 = 1 / 1.6, truth.Tp2 = 0.024, truth.Td = 0.0075;
    const Experiment e = Multisine(truth, 400, 0.05, 15, 100, 0.1, 200 + static_cast<std::uint64_t>(i));
    ModelStructure s;
    s.kind = ProcessKind(ProcessStructure::kP2);
    s.estimate_delay = true;
    ProcessP2<> start = truth;
    start.K *= 1.3, start.Tp1 *= 0.7, start.Tp2 *= 1.5, start.Td = 0.002;
    FrequencyFitOptions o;
    o.f_max_hz = 15;
    o.composite.f_max_hz = 15;
    const FrequencyFitResult r = FitFrequencyDomain({e}, s, start, o);
    const auto& m = std::get<ProcessP2<>>(r.model);
    const auto& sd = std::get<ProcessP2<>>(r.model_std);
    p2[0] += std::abs(m.K - truth.K) < 2 * sd.K;
    p2[1] += std::abs(m.Tp1 - truth.Tp1) < 2 * sd.Tp1;
    p2[2] += std::abs(m.Tp2 - truth.Tp2) < 2 * sd.Tp2;
    p2[3] += std::abs(m.Td - truth.Td) < 2 * sd.Td;
  }
  for (int j = 0; j < 2; ++j) EXPECT_GE(lag[j], runs - 1) << j;
  for (int j = 0; j < 4; ++j) EXPECT_GE(p2[j], runs - 1) << j;
  EXPECT_LT(lag_cr[0] + lag_cr[1], lag[0] + lag[1]);  // CIFER's bounds are the optimistic ones
  printf("lag %d %d (CR %d %d), P2D %d %d %d %d of %d\n", lag[0], lag[1], lag_cr[0], lag_cr[1], p2[0], p2[1],
         p2[2], p2[3], runs);
}

}  // namespace
}  // namespace crossid
