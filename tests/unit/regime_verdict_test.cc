// Seeded flights of a known model (eq. 3.27, the thesis's cruise roll) with a crash, saturated
// motors and an idle stretch added (issue 28): the fit over the whole flight is refused when the
// stretch holds much of its residual, the message names it and the range free of it, and over that
// range the true model is written; a stretch that holds little of the residual is named and left in.
#include "fit/regime_verdict.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "fit/experiments.h"
#include "log/log_reader.h"
#include "synthetic.h"

namespace crossid {
namespace {

const FirstOrderRate<> kTruth{-2.3167, 0.033855, 0.0};

// The flight as a log: t, ua (what the controller commanded), p (the rate), q and r (small), and the
// motors about hover. `plant_input` is what reached the vehicle (the commanded input, clipped where
// the motors saturate); `motor_top` marks the samples where a motor is at its maximum.
Dataset FlightLog(const std::function<double(double)>& commanded,
                  const std::function<double(double)>& plant_input,
                  const std::function<bool(double)>& motor_top, double duration, std::uint64_t seed) {
  Eigen::Matrix<double, 1, 1> A, B1;
  kTruth.StateSpace(&A, &B1);
  const Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
  const Experiment e = test::Synthesize<1>(A, B, plant_input, nullptr, 0.0, 100, duration, 0.01, seed,
                                           Eigen::Matrix<double, 1, 1>(0.0), 0.0);
  Dataset d;
  d.set_source("seeded.log");
  std::vector<double> t, ua, q, r, m;
  std::mt19937_64 rng(seed + 1);
  std::normal_distribution<double> g(0, 0.02);
  for (std::size_t k = 0; k < e.y.size(); ++k) {
    const double tk = static_cast<double>(k) * e.h;
    t.push_back(tk);
    ua.push_back(commanded(tk));
    q.push_back(g(rng));
    r.push_back(g(rng));
    m.push_back(motor_top(tk) ? 1.0 : -0.2 + 0.5 * ua.back() + g(rng));
  }
  d.mutable_t() = t;
  d.AddChannel("ua", ua);
  d.AddChannel("p", e.y);
  d.AddChannel("q", q);
  d.AddChannel("r", r);
  d.AddChannel("m1", m);
  for (const char* c : {"m2", "m3", "m4"}) d.AddChannel(c, std::vector<double>(t.size(), -0.2));
  return d;
}

test::SweepInput Sweep(double duration) {
  test::SweepInput in;
  in.lead = 1;  // shorter than an idle stretch
  in.duration = duration - 2;
  in.offset = 0.0;
  in.f1 = 3.0;
  return in;
}

FitResult Fit(const Dataset& d, std::optional<std::pair<double, double>> range = std::nullopt) {
  ExperimentOptions eo;
  eo.range = range;
  const ModelSpec spec = SpecOf(IdentifiedModel::kGyroCruiseRoll);
  ModelStructure s;
  s.kind = spec.kind;
  return FitProcessModel({MakeExperiment(d, spec, eo)}, s, {});
}

void ExpectTruth(const FitResult& r) {
  EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
  EXPECT_NEAR(r.Value("K"), kTruth.K, 4 * r.Std("K") + 0.005 * std::abs(kTruth.K));
  EXPECT_NEAR(r.Value("tau"), kTruth.tau, 4 * r.Std("tau") + 0.005 * kTruth.tau);
}

TEST(RegimeVerdict, ACrashIsRefusedAndTheFlightBeforeItIsTheTruth) {
  const double duration = 60;
  const test::SweepInput in = Sweep(duration);
  Dataset d = FlightLog(
      in, in, [](double) { return false; }, duration, 31);
  // The crash: from 57 s the rate tumbles to 36 rad/s (past 0.9 of 2000 deg/s) and the log ends.
  std::vector<double>& p = d.GetMutable("p");
  for (std::size_t k = 5700; k < p.size(); ++k) {
    const double t = static_cast<double>(k - 5700) * 0.01;
    p[k] = 36 * std::sin(9 * t) * std::min(1.0, t / 0.2);
  }
  const FitResult whole = Fit(d);
  ASSERT_FALSE(whole.IsUsable());
  EXPECT_EQ(whole.problems.front().kind, FitProblem::Kind::kNotOneRegime);
  EXPECT_STREQ(whole.problems.front().Test(), "regime");
  const std::string& m = whole.problems.front().message;
  EXPECT_NE(m.find("p reaches 36.0 rad/s at 56.93-60.00 s"), std::string::npos) << m;
  EXPECT_NE(m.find("crash"), std::string::npos) << m;
  // The stretch reaches back 0.25 s before the first sample at 0.9 of full scale (31.4 rad/s:
  // 36 sin(9 t) t / 0.2 reaches it at t = 0.175 s, 57.175 s) and on to the end.
  EXPECT_NE(m.find("the longest stretch free of them is 0.00-56.92 s (--range -0.004:56.924)"),
            std::string::npos)
      << m;
  ExpectTruth(Fit(d, std::pair{0.0, 56.8}));
}

TEST(RegimeVerdict, SaturatedMotorsAreRefusedWhenTheyHoldTheResidual) {
  const double duration = 60;
  const test::SweepInput in = Sweep(duration);
  // From 30 to 40 s the motors saturate: the vehicle gets at most 0.02 of the commanded roll input.
  const auto top = [](double t) { return t >= 30 && t < 40; };
  const auto plant = [in, top](double t) { return top(t) ? std::clamp(in(t), -0.02, 0.02) : in(t); };
  const Dataset d = FlightLog(in, plant, top, duration, 32);
  const FitResult whole = Fit(d);
  ASSERT_FALSE(whole.IsUsable());
  EXPECT_EQ(whole.problems.front().kind, FitProblem::Kind::kNotOneRegime);
  EXPECT_NE(whole.problems.front().message.find("m1 at 1.000 of its range at 30.00-39.99 s"),
            std::string::npos)
      << whole.problems.front().message;
  EXPECT_NE(whole.problems.front().message.find("the longest stretch free of them is 0.00-29.99 s"),
            std::string::npos)
      << whole.problems.front().message;
  ExpectTruth(Fit(d, std::pair{0.0, 29.99}));
  ExpectTruth(Fit(d, std::pair{40.0, 60.0}));
}

TEST(RegimeVerdict, AShortPunchOutAndAnIdleStretchAreNamedAndLeftIn) {
  const double duration = 60;
  const test::SweepInput sweep = Sweep(duration);
  // Motors at their top for 0.2 s while the vehicle still gets the input (a punch-out with margin),
  // and the input held still from 20 to 26 s (the pilot let go of the stick).
  const auto top = [](double t) { return t >= 10 && t < 10.2; };
  const auto in = [sweep](double t) { return t >= 20 && t < 26 ? 0.0 : sweep(t); };
  const Dataset d = FlightLog(in, in, top, duration, 33);
  const FitResult r = Fit(d);
  ExpectTruth(r);
  std::size_t named = 0;
  for (const FitWarning& w : r.warnings) {
    if (w.kind != FitWarning::Kind::kIrregular) continue;
    ++named;
    EXPECT_NE(w.message.find("seeded.log: "), std::string::npos) << w.message;
    EXPECT_NE(w.message.find("left in"), std::string::npos) << w.message;
  }
  EXPECT_EQ(named, 2u);
}

// The rule by hand: a stretch of m of 100 samples whose residual is r where the rest's is 1 holds a
// share s = m r^2 / (m r^2 + 100 - m); it is refused when s > 10 % and its residual per sample is
// more than 3 times the rest's.
TEST(RegimeVerdict, TheShareAndDensityBarsByHand) {
  struct Case {
    std::size_t m;
    double share;
    bool refused;
  };
  for (const Case c :
       {Case{10, 0.30, true}, Case{10, 0.20, false}, Case{1, 0.09, false}, Case{2, 0.12, true}}) {
    Experiment e;
    e.source = "hand.log";
    e.h = 0.01;
    e.u.Mutable().assign(100, 0.0);
    e.y.Mutable().assign(100, 1.0);
    const double r =
        std::sqrt(c.share * static_cast<double>(100 - c.m) / (1 - c.share) / static_cast<double>(c.m));
    for (std::size_t k = 0; k < c.m; ++k) e.y.Mutable()[k] = r;
    IrregularStretch st;
    st.kind = IrregularStretch::Kind::kMotorLimit;
    st.begin = 0, st.end = c.m;
    st.channel = "m3";
    st.peak = 1;
    e.irregular = {st};
    std::vector<FitProblem> problems;
    std::vector<FitWarning> warnings;
    JudgeRegimes({e}, {std::vector<double>(100, 0.0)}, &problems, &warnings);
    EXPECT_EQ(problems.size(), c.refused ? 1u : 0u) << c.m << " " << c.share;
    EXPECT_EQ(warnings.size(), c.refused ? 0u : 1u) << c.m << " " << c.share;
    const std::string text = fmt::format("({:.0f} % of the residual in {:.1f} % of the time)", 100 * c.share,
                                         static_cast<double>(c.m));
    const std::string& m = c.refused ? problems[0].message : warnings[0].message;
    EXPECT_NE(m.find(text), std::string::npos) << m;
    if (c.m == 10 && c.refused) {
      EXPECT_NE(m.find("the longest stretch free of them is 0.10-0.99 s (--range 0.096:0.994)"),
                std::string::npos)
          << m;
    }
  }
}

// Identifying from a dataset in memory reads its samples where they are: the log read of a registered
// dataset (the Python module's) shares its channels, the experiment's input and output are those
// channels (a cut: a range of them), and only what is computed (a filtered channel) is new memory.
TEST(Experiments, ADatasetInMemoryIsReadWithoutACopy) {
  const test::SweepInput in = Sweep(20);
  const Dataset d = FlightLog(
      in, in, [](double) { return false; }, 20, 81);
  const MemoryLogs registered({{"in-memory.log", &d}});
  LogReadOptions ro;
  ro.columns = {"ua", "p"};
  LogReadResult r = ReadLog("in-memory.log", ro);
  EXPECT_EQ(r.data.Get("ua").data(), d.Get("ua").data());
  EXPECT_EQ(r.data.t().data(), d.t().data());
  EXPECT_FALSE(r.data.Has("q"));  // only the asked-for columns, as from a file
  const ModelSpec spec = SpecOf(IdentifiedModel::kGyroCruiseRoll);
  const Experiment whole = MakeExperiment(std::move(r.data), spec, {});
  EXPECT_EQ(whole.u.data(), d.Get("ua").data());
  EXPECT_EQ(whole.y.data(), d.Get("p").data());
  ExperimentOptions cut;
  cut.range = std::make_pair(5.0, 15.0);
  const Experiment part = MakeExperiment(d, spec, cut);
  EXPECT_EQ(part.u.data(), d.Get("ua").data() + 500);  // t = 5 s at 100 Hz
  EXPECT_EQ(part.y.size(), 1001u);
  ExperimentOptions filtered = cut;
  filtered.lowpass_hz = 20;
  const Experiment f = MakeExperiment(d, spec, filtered);
  EXPECT_NE(f.y.data(), d.Get("p").data() + 500);
  EXPECT_FALSE(f.y.IsShared());
  // The same fit either way: the samples are the same.
  ModelStructure s;
  s.kind = spec.kind;
  const FitResult a = FitProcessModel({whole}, s, {}), b = Fit(d);
  EXPECT_EQ(ParameterValues(a.model), ParameterValues(b.model));
}

}  // namespace
}  // namespace crossid
