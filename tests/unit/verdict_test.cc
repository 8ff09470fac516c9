// Verdicts that know the noise: on seeded flights with white and coloured sensor noise at several
// levels, the true model is usable and its residuals pass, models with a wrong gain, pole or
// delay fall short; the colour-corrected standard deviations cover the truth as often as they
// say; the residual tests reject a true model as often as their confidence allows.
#include "fit/verdict.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "common/error.h"
#include "fit/estimator.h"
#include "fit/residuals.h"
#include "model/models.h"
#include "synthetic.h"
#include "vehicle/vehicle_file.h"

namespace crossid {
namespace {

enum class Colour { kWhite, kLowPass, kVibration };
const char* Name(Colour c) {
  return c == Colour::kWhite ? "white" : c == Colour::kLowPass ? "low-pass (AR(1) 0.9)" : "vibration";
}

// Sensor noise of the given rms: white; white through a first-order low-pass (a filtered gyro);
// or a lightly damped resonance at 0.35 of the sample rate (a vibrating accelerometer, aliased).
std::vector<double> Noise(std::size_t n, double rms, Colour c, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> x(n);
  double x1 = 0, x2 = 0;
  const double r = 0.97, w0 = 2 * M_PI * 0.35;
  for (std::size_t k = 0; k < n + 200; ++k) {  // 200 samples to forget the start
    double v = g(rng);
    if (c == Colour::kLowPass) v += 0.9 * x1;
    if (c == Colour::kVibration) v += 2 * r * std::cos(w0) * x1 - r * r * x2;
    x2 = x1;
    x1 = v;
    if (k >= 200) x[k - 200] = v;
  }
  double sq = 0;
  for (double v : x) sq += v * v;
  const double scale = rms / std::sqrt(sq / static_cast<double>(n));
  for (double& v : x) v *= scale;
  return x;
}

double Std(std::span<const double> y) {
  double m = 0, s = 0;
  for (double v : y) m += v;
  m /= static_cast<double>(y.size());
  for (double v : y) s += (v - m) * (v - m);
  return std::sqrt(s / static_cast<double>(y.size()));
}

struct Flight {
  const char* name;
  ModelStructure structure;
  ProcessModel truth;
  Experiment clean;
};

// The thesis's cruise roll rate (eq. 3.27), its hover roll angle with tied poles and a delay
// (eqs. 3.24, 3.25, Table 3.7), and the rotor thrust (eqs. 3.19, 3.22), each a 60 s sweep at 50 Hz.
std::vector<Flight> Flights() {
  std::vector<Flight> f;
  test::SweepInput in;
  in.lead = 5;
  in.duration = 50;
  in.offset = 0.066;
  {
    const FirstOrderRate<> m{-2.3167, 0.033855, 0.0};
    Eigen::Matrix<double, 1, 1> A, B1;
    m.StateSpace(&A, &B1);
    const Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
    ModelStructure s;
    f.push_back(
        {"cruise roll", s, m,
         test::Synthesize<1>(A, B, in, nullptr, 0, 50, 60, 0, 1, Eigen::Matrix<double, 1, 1>(m.K * 0.066))});
  }
  {
    const GyroHover<> m{-0.8628, 0.076615, 0.076615, 0.1};  // Table 3.7: tied poles
    Eigen::Matrix<double, 2, 2> A;
    Eigen::Matrix<double, 2, 1> B1;
    m.StateSpace(&A, &B1);
    const Eigen::Matrix<double, 2, Eigen::Dynamic> B = B1;
    ModelStructure s;
    s.kind = ModelKind::kSecondOrderTied;
    s.estimate_delay = true;
    test::SweepInput hin = in;
    hin.amplitude = 0.1;
    f.push_back({"hover roll", s, m,
                 test::Synthesize<2>(A, B, hin, nullptr, 0.1, 50, 60, 0, 2,
                                     Eigen::Matrix<double, 2, 1>(m.K * 0.066, 0), -0.0381)});
  }
  {
    const RotorThrust<> m{3.87, 0.095, 0.0};
    Eigen::Matrix<double, 1, 1> A, B1;
    m.StateSpace(&A, &B1);
    const Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
    ModelStructure s;
    s.kind = ModelKind::kThrust;
    test::SweepInput tin = in;
    tin.offset = 2.5;
    tin.amplitude = 0.4;
    f.push_back({"thrust", s, m,
                 test::Synthesize<1>(A, B, tin, nullptr, 0, 50, 60, 0, 3,
                                     Eigen::Matrix<double, 1, 1>(m.K_f * 2.5), 0.5)});
  }
  return f;
}

Experiment WithNoise(const Experiment& clean, double fraction, Colour c, std::uint64_t seed) {
  Experiment e = clean;
  const std::vector<double> n = Noise(e.y.size(), fraction * Std(clean.y), c, seed);
  for (std::size_t k = 0; k < e.y.size(); ++k) e.y.Mutable()[k] += n[k];
  return e;
}

// As validate judges a vehicle file's model: simulated from an estimated initial state (a hover
// model with both its time constants, tied or not), its residuals tested.
ResidualAnalysis Judge(const Experiment& e, ModelStructure s, const ProcessModel& m) {
  if (s.kind == ModelKind::kSecondOrderTied) s.kind = ModelKind::kSecondOrder;
  const std::vector<double> yhat = SimulateWithEstimatedInitialState(e, s, m);
  ResidualTestOptions o;
  o.h = e.h;
  o.time_scale_s = TimeScale(m);
  o.delay_s = DelayOf(m);
  return AnalyseResiduals({{e.y, yhat, e.u}}, o);
}

// Noise from 5 % of the output's spread to 80 % (an attainable fit of about 20 %).
constexpr double kLevels[] = {0.05, 0.3, 0.8};
constexpr Colour kColours[] = {Colour::kWhite, Colour::kLowPass, Colour::kVibration};

TEST(Verdict, TheTrueModelIsWrittenAndPassesAtEveryNoiseLevelAndColour) {
  std::uint64_t seed = 100;
  for (const Flight& f : Flights()) {
    for (Colour c : kColours) {
      for (double level : kLevels) {
        const Experiment e = WithNoise(f.clean, level, c, ++seed);
        const std::string what = fmt::format("{}, {} noise at {}", f.name, Name(c), level);
        const FitResult r = FitProcessModel({e}, f.structure, {});
        EXPECT_TRUE(r.IsUsable()) << what << ": " << r.BriefReport();
        ASSERT_TRUE(r.analysed);
        // The estimate within 4 of its (corrected) standard deviations of the truth, and 1 % for
        // the first-order hold's own error on a 3 Hz sweep sampled at 50 Hz (what remains without
        // noise).
        const std::vector<std::string> names = ParameterNames(f.truth);
        const std::vector<double> truth = ParameterValues(f.truth);
        for (const ParameterEstimate& p : r.parameters) {
          const auto at = std::find(names.begin(), names.end(), p.name);
          ASSERT_NE(at, names.end()) << p.name;
          const double t = truth[static_cast<std::size_t>(at - names.begin())];
          EXPECT_LE(std::abs(p.value - t), 4 * p.std + 0.01 * std::abs(t))
              << what << ": " << p.name << " " << p.value << " +- " << p.std << ", truth " << t;
        }
        // The attainable fit is what the noise allows: 100 (1 - noise / spread of the output).
        EXPECT_NEAR(r.residuals.attainable_fit, 100 * (1 - level / std::sqrt(1 + level * level)), 2) << what;
        EXPECT_NEAR(r.residuals.noise_std / (level * Std(f.clean.y)), 1.0, 0.05) << what;
        EXPECT_LE(r.residuals.attainable_fit - r.fit_percent, 1.5) << what;
        // The true model, validated on the same kind of flight with other noise, passes.
        const Experiment v = WithNoise(f.clean, level, c, seed + 5000);
        const ResidualAnalysis a = Judge(v, f.structure, f.truth);
        EXPECT_TRUE(a.independent) << what << ": " << a.reading;
        if (c != Colour::kWhite && level >= 0.3) {
          EXPECT_FALSE(a.white) << what;  // the colour is seen
        }
      }
    }
  }
}

TEST(Verdict, AWrongGainPoleOrDelayFallsShortWithItsReason) {
  std::uint64_t seed = 700;
  for (Colour c : kColours) {
    for (double level : kLevels) {
      for (const Flight& f : Flights()) {
        const std::string what = fmt::format("{}, {} noise at {}", f.name, Name(c), level);
        const Experiment v = WithNoise(f.clean, level, c, ++seed);
        std::vector<std::pair<std::string, ProcessModel>> wrong;
        std::vector<double> p = ParameterValues(f.truth);
        std::vector<double> g = p;
        g[0] *= 0.7;  // the gain 30 % off
        wrong.push_back({"gain 30 % low", WithParameterValues(f.truth, g)});
        if (std::holds_alternative<GyroHover<>>(f.truth)) {
          std::vector<double> t = p;
          t[2] *= 2;  // the second time constant twice too long (the poles no longer tied)
          wrong.push_back({"tau2 twice too long", WithParameterValues(f.truth, t)});
        }
        std::vector<double> d = p;
        ProcessModel late = f.truth;
        if (std::holds_alternative<GyroHover<>>(f.truth)) {
          d.back() += 2 * v.h;  // two samples later
          late = WithParameterValues(f.truth, d);
        } else if (auto* m = std::get_if<FirstOrderRate<>>(&late)) {
          m->delay = 2 * v.h;
        } else if (auto* t = std::get_if<RotorThrust<>>(&late)) {
          t->delay_f = 2 * v.h;
        }
        wrong.push_back({"delay 2 samples off", late});
        for (const auto& [name, m] : wrong) {
          const ResidualAnalysis a = Judge(v, f.structure, m);
          EXPECT_FALSE(a.independent) << what << ", " << name << ": model error " << a.model_error_percent
                                      << " %, p " << a.dependence_p;
          EXPECT_NE(a.reading.find("the residuals depend on the input"), std::string::npos) << a.reading;
        }
      }
    }
  }
}

// Seeded Monte Carlo: the truth inside the reported +- 2 sigma about 95 % of the time, with white
// noise and with coloured noise, where the classical (white) bound is optimistic.
TEST(Verdict, CorrectedStandardDeviationsCoverTheTruth) {
  const Flight f = Flights()[0];
  const std::vector<double> truth = ParameterValues(f.truth);
  Experiment shorter = f.clean;
  shorter.y.Mutable().resize(1501);
  shorter.u.Mutable().resize(1501);
  for (Colour c : {Colour::kWhite, Colour::kLowPass}) {
    int covered = 0, covered_white = 0, total = 0;
    double ratio = 0;
    const int runs = 150;
    for (int i = 0; i < runs; ++i) {
      const Experiment e = WithNoise(shorter, 0.3, c, 9000 + static_cast<std::uint64_t>(i));
      FitOptions o;
      o.max_model_error = 100;  // coverage is asked of every fit, whatever its verdict
      const FitResult r = FitProcessModel({e}, f.structure, o);
      for (std::size_t k = 0; k < 2; ++k) {
        const ParameterEstimate& p = r.parameters[k];
        covered += std::abs(p.value - truth[k]) <= 2 * p.std;
        covered_white += std::abs(p.value - truth[k]) <= 2 * p.std_white;
        ratio += p.std / p.std_white;
        ++total;
      }
    }
    const double cov = static_cast<double>(covered) / total,
                 cov_white = static_cast<double>(covered_white) / total;
    EXPECT_GE(cov, 0.91) << Name(c);
    EXPECT_LE(cov, 0.99) << Name(c);
    if (c == Colour::kWhite) {
      EXPECT_NEAR(ratio / total, 1.0, 0.05);  // white residuals: no correction to make
      EXPECT_GE(cov_white, 0.91);
    } else {
      EXPECT_GT(ratio / total, 1.5);  // the colour widens the bound
      EXPECT_LT(cov_white, 0.85);     // and the classical one misses the truth too often
    }
    RecordProperty(std::string("coverage_") + (c == Colour::kWhite ? "white" : "coloured"),
                   fmt::format("{:.3f} (classical {:.3f})", cov, cov_white));
  }
}

// A true model's residuals (noise independent of the input) fail each test about as often as
// 1 - confidence says, whatever the colour of the noise and of the input.
TEST(Verdict, TheTestsHonourTheirConfidence) {
  for (Colour c : {Colour::kWhite, Colour::kLowPass}) {
    for (double confidence : {0.9, 0.99}) {
      int dependent = 0, coloured = 0;
      const int runs = 400;
      for (int i = 0; i < runs; ++i) {
        const std::size_t n = 2000;
        const std::vector<double> e = Noise(n, 1.0, c, 20000 + static_cast<std::uint64_t>(i));
        const std::vector<double> u = Noise(n, 1.0, Colour::kLowPass, 40000 + static_cast<std::uint64_t>(i));
        const ResidualAnalysis a = AnalyseResiduals(e, u, 25, confidence);
        dependent += a.dependence_significant;
        coloured += !a.white;
      }
      const double alpha = 1 - confidence, rate = static_cast<double>(dependent) / runs;
      EXPECT_NEAR(rate, alpha, 3 * std::sqrt(alpha * (1 - alpha) / runs) + 0.01)
          << Name(c) << " " << confidence;
      if (c == Colour::kWhite) {
        EXPECT_NEAR(static_cast<double>(coloured) / runs, alpha,
                    3 * std::sqrt(alpha * (1 - alpha) / runs) + 0.01)
            << confidence;
      } else {
        EXPECT_EQ(coloured, runs);  // an AR(1) of 0.9 is never white
      }
    }
  }
}

TEST(Residuals, NoiseModelRecoversAnAutoregression) {
  // e[k] = 1.5 e[k-1] - 0.7 e[k-2] + w[k]: A(q) = 1 - 1.5 q^-1 + 0.7 q^-2.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 0.5);
  std::vector<double> e(20000);
  for (std::size_t k = 2; k < e.size(); ++k) e[k] = 1.5 * e[k - 1] - 0.7 * e[k - 2] + g(rng);
  const NoiseModel m = FitNoiseModel({&e}, 10);
  ASSERT_EQ(m.order(), 2);
  EXPECT_NEAR(m.a[0], -1.5, 0.02);
  EXPECT_NEAR(m.a[1], 0.7, 0.02);
  EXPECT_NEAR(m.innovation_variance, 0.25, 0.01);
  // White noise: order 0, and its variance.
  std::vector<double> w(20000);
  for (double& x : w) x = g(rng);
  const NoiseModel mw = FitNoiseModel({&w}, 10);
  EXPECT_EQ(mw.order(), 0);
  EXPECT_NEAR(mw.variance, 0.25, 0.01);
  EXPECT_DOUBLE_EQ(mw.LowFrequencyGain(), 1.0);
}

// The streamed, blocked regression (blocks of 4096 samples with halos, Laguerre stages filled
// column by column in blocks of 256) against the regression written out sample by sample.
TEST(Residuals, TheBlockedRegressionEqualsADirectOne) {
  const std::size_t n = 10007;  // across several blocks, and a short last one
  std::vector<double> y = Noise(n, 1.0, Colour::kLowPass, 61), u = Noise(n, 1.0, Colour::kLowPass, 62);
  std::vector<double> yhat(n, 0.0);
  for (std::size_t k = 5; k < n; ++k) y[k] += 0.3 * u[k - 5];  // a model error the basis must see
  ResidualTestOptions o;
  o.h = 0.02;
  o.time_scale_s = 0.08;
  o.delay_s = 0.1;  // the basis from the input 3 samples back
  const ResidualAnalysis r = AnalyseResiduals({{y, yhat, u}}, o);
  ASSERT_GT(r.noise.order(), 0);
  // Written out: means off, prewhitened from the sample where A's memory is full, the basis.
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x;
    return m / static_cast<double>(v.size());
  };
  const double me = mean(y), mu = mean(u);
  const std::vector<double>& a = r.noise.a;
  const std::size_t na = a.size(), s0 = 3;
  const int nb = r.basis;
  const double pole = r.basis_pole, g = std::sqrt(1 - pole * pole);
  auto regression = [&](bool whiten) {
    std::vector<double> t(n), v(n);
    for (std::size_t k = 0; k < n; ++k) {
      t[k] = y[k] - me;
      v[k] = u[k] - mu;
    }
    if (whiten) {
      std::vector<double> tw(n, 0.0), vw(n, 0.0);
      for (std::size_t k = na; k < n; ++k) {
        tw[k] = t[k];
        vw[k] = v[k];
        for (std::size_t i = 0; i < na; ++i) {
          tw[k] += a[i] * t[k - 1 - i];
          vw[k] += a[i] * v[k - 1 - i];
        }
      }
      t = tw;
      v = vw;
    }
    Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(nb + 1, nb + 1);
    std::vector<double> x(static_cast<std::size_t>(nb - 1), 0.0);
    double prev = 0;
    for (std::size_t k = 0; k < n; ++k) {
      Eigen::VectorXd row(nb + 1);
      row(0) = k >= s0 ? v[k - s0] : 0.0;
      double in_old = prev, in_new = 0;
      for (int i = 0; i < nb - 1; ++i) {
        const double old = x[static_cast<std::size_t>(i)];
        const double now = i == 0 ? pole * old + g * in_old : pole * old + in_old - pole * in_new;
        in_old = old;
        in_new = now;
        x[static_cast<std::size_t>(i)] = now;
        row(1 + i) = now;
      }
      prev = row(0);
      row(nb) = t[k];
      gram += row * row.transpose();
    }
    return gram;
  };
  for (bool whiten : {true, false}) {
    const Eigen::MatrixXd G = regression(whiten);
    const Eigen::VectorXd gv = G.col(nb).head(nb);
    const Eigen::VectorXd b = G.topLeftCorner(nb, nb).ldlt().solve(gv);
    const double explained = gv.dot(b), tt = G(nb, nb);
    if (whiten) {
      const double dof = static_cast<double>(n - na) - nb;
      EXPECT_NEAR(r.dependence_f, (explained / nb) / ((tt - explained) / dof), 1e-8 * r.dependence_f);
    } else {
      const double noise_var = (tt - explained) / (static_cast<double>(n) - nb);
      EXPECT_NEAR(r.noise_std, std::sqrt(noise_var), 1e-10);
      EXPECT_NEAR(r.model_error_std, std::sqrt((explained - nb * noise_var) / static_cast<double>(n)), 1e-10);
    }
  }
  EXPECT_FALSE(r.independent);
  EXPECT_NEAR(r.model_error_std, 0.3, 0.03);  // the 0.3 u[k - 5] added
}

TEST(Residuals, BadOptionsAreRefused) {
  std::vector<double> e(500, 0.0), u(500, 1.0);
  EXPECT_THROW(AnalyseResiduals(e, u, 25, 1.0), Error);
  EXPECT_THROW(AnalyseResiduals(e, u, 25, 0.3), Error);
  EXPECT_THROW(AnalyseResiduals(e, u, 0, 0.99), Error);
  EXPECT_THROW(AnalyseResiduals(e, u, 200, 0.99), Error);  // too few samples for the lags
  EXPECT_NEAR(NormalQuantile(0.99), 2.5758293035489, 1e-9);
  EXPECT_NEAR(NormalQuantile(0.95), 1.9599639845401, 1e-9);
}

// Every model's declared parameters (models.h) walk through the vehicle file's writer, YAML text and
// back, and the one "determined" rule: the names, values and stds come back bit for bit, and exactly
// the parameter given a 50 % std is undetermined (a delay too, its std being over a 1 ms sample).
template <std::size_t I = 0>
void WalkEveryModel(int* walked) {
  if constexpr (I < std::variant_size_v<ProcessModel>) {
    const ProcessModel like{std::in_place_index<I>};
    const std::vector<ParameterInfo> declared = DeclaredParameters(like);
    ASSERT_EQ(declared.size(), ParameterNames(like).size());
    std::vector<double> values, stds;
    for (std::size_t k = 0; k < declared.size(); ++k) {
      values.push_back(declared[k].HasBounds() ? 0.5 * (declared[k].lower + std::min(declared[k].upper, 1.0))
                                               : 0.0123 * static_cast<double>(k + 1));
      stds.push_back(k == 1 ? 0.5 * values.back() : 0.01 * values.back());
    }
    const ProcessModel m = WithParameterValues(like, values), sd = WithParameterValues(like, stds);
    const YAML::Node sec = ProcessSection(m, sd, true, "S", "u", "y", FitRecord{90, {{"a.log", 0, 1}}});
    const YAML::Node back = YAML::Load(YAML::Dump(sec));
    for (std::size_t k = 0; k < declared.size(); ++k) {
      const std::string name(declared[k].name);
      ASSERT_TRUE(back[name].IsScalar()) << I << " " << name;
      EXPECT_EQ(back[name].as<double>(), values[k]) << I << " " << name;
      EXPECT_EQ(back["std"][name].as<double>(), stds[k]) << I << " " << name;
      EXPECT_EQ(Undetermined(declared[k], values[k], stds[k], 0.2, 0.001), k == 1) << I << " " << name;
    }
    ++*walked;
    WalkEveryModel<I + 1>(walked);
  }
}

// A delay may be 0: it is determined when known to within a sample or to the bar's share of it, and
// not when its std exceeds both (the 250 Hz pitch fit that wrote a delay of 3 ms +- 1813 %).
TEST(Verdict, ADelayIsDeterminedToWithinASample) {
  const ParameterInfo delay{"delay", "s", ParameterRole::kDelay};
  const double h = 0.004;
  EXPECT_FALSE(Undetermined(delay, 0.0, 0.001, 0.2, h));   // 0 +- a quarter of a sample
  EXPECT_FALSE(Undetermined(delay, 0.1, 0.015, 0.2, h));   // 15 %, over a sample
  EXPECT_TRUE(Undetermined(delay, 0.003, 0.054, 0.2, h));  // 1813 %, 13 samples
  EXPECT_TRUE(Undetermined(delay, 0.1, 0.03, 0.2, h));     // 30 %, over the bar and a sample
  EXPECT_FALSE(Undetermined(delay, 0.003, NAN, 0.2, h));   // no covariance: not judged here
  const ParameterInfo gain{"K", "1"};
  EXPECT_TRUE(Undetermined(gain, 0.0, 0.001, 0.2, h));  // a zero gain: infinitely relative
  EXPECT_EQ(UndeterminedReason(delay, 0.003, 0.054, 0.2, h),
            "delay is not determined by this data: 3 ms +- 54 ms, more than 20 % of it and more than a "
            "sample (4 ms)");
}

TEST(Verdict, EveryDeclaredParameterWritesReadsAndIsJudged) {
  int walked = 0;
  WalkEveryModel(&walked);
  EXPECT_EQ(walked, static_cast<int>(std::variant_size_v<ProcessModel>));
}

}  // namespace
}  // namespace crossid
