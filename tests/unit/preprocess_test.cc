#include "preprocess/preprocess.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "excitation/chirp.h"
#include "preprocess/segment.h"
#include "preprocess/signal.h"
#include "preprocess/trim.h"

namespace crossid {
namespace {

Dataset Flight(std::size_t n = 1000, double rate = 50) {
  Dataset d("f.log");
  d.metadata().Set("rate_hz", std::to_string(rate));
  std::vector<double> a(n), b(n), mode(n, 1.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate;
    d.mutable_t().push_back(t);
    a[i] = std::sin(2 * std::numbers::pi * 0.5 * t) + 0.5 * std::sin(2 * std::numbers::pi * 20 * t);
    b[i] = 1.0 + 0.5 * t;
  }
  d.AddChannel("ua", a);
  d.AddChannel("phi", b);
  d.AddChannel("mode", mode);
  return d;
}

TEST(Preprocess, RangeFilterDetrendInOrder) {
  PreprocessOptions o;
  o.range = std::make_pair(2.0, 18.0);
  o.lowpass_hz = 5;
  o.detrend = DetrendKind::kLinear;
  const PreprocessResult r = Preprocess(Flight(), o);
  EXPECT_EQ(r.data.size(), 801u);
  EXPECT_DOUBLE_EQ(r.data.t().front(), 2.0);
  ASSERT_TRUE(r.filter.has_value());
  // A line stays a line through the zero-phase filter (away from the ends) and detrends to zero.
  for (std::size_t i = 100; i < 700; ++i) EXPECT_NEAR(r.data.Get("phi")[i], 0.0, 1e-4);
  EXPECT_EQ(r.data.Get("mode"), std::vector<double>(801, 1.0));  // codes untouched
  ASSERT_EQ(r.steps.size(), 3u);
  EXPECT_NE(r.data.metadata().Find("preprocess")->find("lowpass 5 Hz"), std::string::npos);
  // The 20 Hz component is gone, the 0.5 Hz one kept (and detrended like everything else).
  std::vector<double> slow(r.data.size());
  for (std::size_t i = 0; i < slow.size(); ++i)
    slow[i] = std::sin(2 * std::numbers::pi * 0.5 * r.data.t()[i]);
  slow = DetrendLinear(r.data.t(), slow);
  double m = 0;
  for (std::size_t i = 100; i < 700; ++i) m = std::max(m, std::abs(r.data.Get("ua")[i] - slow[i]));
  EXPECT_LT(m, 0.01);
}

TEST(Preprocess, TrimDetrendAndMissingTrim) {
  PreprocessOptions o;
  o.detrend = DetrendKind::kTrim;
  EXPECT_THROW(Preprocess(Flight(), o), Error);
  o.trims = {{"phi", 1.0}, {"ua", 0.5}, {"uth", 0.18}};
  const PreprocessResult r = Preprocess(Flight(), o);
  EXPECT_DOUBLE_EQ(r.data.Get("phi")[0], 0.0);
  EXPECT_DOUBLE_EQ(r.data.Get("ua")[0], -0.5);
}

TEST(Preprocess, FilterRefusesGapsUnlessResampled) {
  Dataset d = Flight();
  Dataset g = d.SliceIndex(0, 400);
  Dataset tail = d.SliceIndex(450, 1000);
  for (std::size_t i = 0; i < tail.size(); ++i) {
    g.mutable_t().push_back(tail.t()[i]);
    for (std::size_t c = 0; c < g.channels().size(); ++c)
      g.mutable_channels()[c].values.Mutable().push_back(tail.channels()[c].values[i]);
  }
  PreprocessOptions o;
  o.lowpass_hz = 5;
  try {
    Preprocess(g, o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("f.log: the time base has 1 gaps"), std::string::npos) << e.what();
  }
  o.resample_hz = 50;
  const PreprocessResult r = Preprocess(g, o);
  EXPECT_EQ(r.data.size(), 1000u);
  EXPECT_EQ(*r.data.metadata().Find("rate_hz"), "50");
}

TEST(Preprocess, FilterRefusesNanNamingTheChannel) {
  Dataset d = Flight();
  d.GetMutable("phi")[10] = std::nan("");
  PreprocessOptions o;
  o.lowpass_hz = 5;
  try {
    Preprocess(d, o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("channel phi"), std::string::npos);
  }
}

Dataset SweepFlight(std::uint64_t seed, double rate) {
  // Hover, then three sweeps of the profile, with stick noise: like the thesis's flights.
  ChirpOptions c;
  c.f0_hz = 0.2;
  c.f1_hz = 2.0;
  c.duration_s = 25;
  c.amplitude = 0.12;
  c.rate_hz = rate;
  c.repeat = 3;
  c.gap_s = 8;
  c.wander = 0.15;
  c.seed = seed;
  Dataset p = MakeChirp(c);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 0.004);
  std::vector<double> ua(p.size());
  for (std::size_t i = 0; i < ua.size(); ++i) ua[i] = 0.066 + p.Get("u")[i] + g(rng);
  Dataset d("sweeps.log");
  d.metadata().Set("rate_hz", std::to_string(rate));
  d.set_t(p.t());
  d.AddChannel("ua", ua);
  return d;
}

TEST(Segment, FindsEverySweep) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    for (double rate : {50.0, 100.0}) {
      const SegmentResult r = FindSegments(SweepFlight(seed, rate), "ua");
      ASSERT_EQ(r.segments.size(), 3u) << seed << " " << rate;
      EXPECT_NEAR(r.hover_level, 0.066, 0.003);
      for (int k = 0; k < 3; ++k) {
        const double start = 8 + k * 33.0, end = start + 25;
        EXPECT_NEAR(r.segments[static_cast<std::size_t>(k)].t0, start, 1.5) << k;
        EXPECT_NEAR(r.segments[static_cast<std::size_t>(k)].t1, end, 1.5) << k;
        EXPECT_LT(r.segments[static_cast<std::size_t>(k)].band_lo_hz, 0.35);
        EXPECT_GT(r.segments[static_cast<std::size_t>(k)].band_hi_hz, 1.3);
      }
    }
  }
}

TEST(Segment, QuietHoverHasNone) {
  Dataset d = SweepFlight(1, 50).SliceIndex(0, 350);  // the first 7 s: hover only
  EXPECT_TRUE(FindSegments(d, "ua").segments.empty());
}

TEST(Trim, AveragesASteadyHoverAndRefusesAManoeuvre) {
  Dataset d("hover.log");
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  const std::size_t n = 500;
  for (std::size_t i = 0; i < n; ++i) d.mutable_t().push_back(0.02 * static_cast<double>(i));
  auto noisy = [&](double m, double s) {
    std::vector<double> v(n);
    for (auto& x : v) x = m + s * g(rng);
    return v;
  };
  d.AddChannel("ua", noisy(0.066, 0.002));
  d.AddChannel("ue", noisy(0.066, 0.002));
  d.AddChannel("uth", noisy(0.18, 0.002));
  d.AddChannel("ur", noisy(-0.013, 0.002));
  d.AddChannel("phi", noisy(-0.0381, 0.003));
  d.AddChannel("p", noisy(0.00092, 0.01));
  const TrimResult r = EstimateHoverTrim(d);
  EXPECT_NEAR(r.mean.at("uth"), 0.18, 3e-4);
  EXPECT_NEAR(r.mean.at("phi"), -0.0381, 5e-4);
  EXPECT_NEAR(r.std.at("ua"), 0.002, 3e-4);
  d.GetMutable("ua") = noisy(0.066, 0.08);  // a sweep, not a hover
  try {
    EstimateHoverTrim(d);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a steady hover in 0.00-9.98 s: input ua spreads"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(EstimateHoverTrim(d.SliceIndex(0, 50)), Error);  // 1 s is too short
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// Issue 34: the unwrapping takes whole turns at once (a sample of 1e12 rad is 1.6e11 turns; one at a
// time never returned), and unwraps as before: a heading crossing south, a ramp over several turns, NaN
// kept; the turn's jump back after the wild sample is taken too.
TEST(Unwrap, WholeTurnsAtOnceAsBefore) {
  const double pi = std::numbers::pi;
  std::vector<double> x{3.0, -3.0, -2.9, 3.1, NAN, 3.0, 1e12, 0.1, 0.2};
  UnwrapInPlace(x, 2 * pi);
  EXPECT_DOUBLE_EQ(x[0], 3.0);
  EXPECT_NEAR(x[1], -3.0 + 2 * pi, 1e-12);
  EXPECT_NEAR(x[2], -2.9 + 2 * pi, 1e-12);
  EXPECT_NEAR(x[3], 3.1, 1e-12);
  EXPECT_TRUE(std::isnan(x[4]));
  EXPECT_NEAR(x[5], 3.0, 1e-12);
  EXPECT_LE(std::abs(x[6] - x[5]), pi + 1e-3);  // the wild sample within half a turn of its neighbour
  EXPECT_LE(std::abs(x[7] - x[6]), pi + 1e-3);
  EXPECT_NEAR(x[8] - x[7], 0.1, 1e-6);
  // A ramp of 0.3 rad a sample over ten turns, wrapped, comes back.
  std::vector<double> ramp, wrapped;
  for (int k = 0; k < 200; ++k) {
    ramp.push_back(0.3 * k);
    wrapped.push_back(std::remainder(0.3 * k, 2 * pi));
  }
  UnwrapInPlace(wrapped, 2 * pi);
  for (int k = 0; k < 200; ++k)
    EXPECT_NEAR(wrapped[static_cast<std::size_t>(k)], ramp[static_cast<std::size_t>(k)], 1e-9);
}

}  // namespace
}  // namespace crossid
