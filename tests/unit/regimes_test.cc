// The regime check (preprocess/regimes.h) on hand-made signals: where each kind of stretch begins
// and ends, the thresholds at their edges, and the longest clear run.
#include "preprocess/regimes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace crossid {
namespace {

using Kind = IrregularStretch::Kind;

std::vector<double> Sweep(std::size_t n, double h, double amplitude, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 0.01 * amplitude);
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * h;
    v[k] = amplitude * std::sin(2 * std::numbers::pi * (0.2 + 0.05 * t) * t) + g(rng);
  }
  return v;
}

TEST(Regimes, AFullScaleBurstReachesBackAQuarterSecondAndOnHalfASecond) {
  const double h = 0.01;
  const std::size_t n = 6000;  // 60 s at 100 Hz
  const std::vector<double> u = Sweep(n, h, 0.1, 1);
  std::vector<double> p = Sweep(n, h, 2.0, 2), q = Sweep(n, h, 1.0, 3);
  // q at 0.9 of 2000 deg/s exactly at samples 3000-3009; p just below it elsewhere.
  for (std::size_t k = 3000; k < 3010; ++k) q[k] = 0.9 * kGyroFullScale;
  p[1000] = 0.9 * kGyroFullScale * (1 - 1e-9);
  RegimeSignals s{};
  s.h = h;
  s.input = u;
  s.rates = {p, q};
  s.rate_names = {"p", "q"};
  s.rate_full_scale = kGyroFullScale;
  const auto found = FindIrregularStretches(s);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].kind, Kind::kFullScale);
  EXPECT_EQ(found[0].channel, "q");
  EXPECT_EQ(found[0].begin, 3000u - 25);  // 0.25 s before
  EXPECT_EQ(found[0].end, 3010u + 50);    // 0.5 s after
  EXPECT_DOUBLE_EQ(found[0].peak, 0.9 * kGyroFullScale);
  // Within 1 s of the record's end: to the end (the crash's aftermath). Two bursts 0.6 s apart: one.
  for (std::size_t k = 5850; k < 5855; ++k) p[k] = -36;
  for (std::size_t k = 5910; k < 5912; ++k) p[k] = 35;
  const auto end = FindIrregularStretches(s);
  ASSERT_EQ(end.size(), 2u);
  EXPECT_EQ(end[1].begin, 5850u - 25);
  EXPECT_EQ(end[1].end, n);
  EXPECT_EQ(end[1].channel, "p");
  EXPECT_DOUBLE_EQ(end[1].peak, 36);
  // Without a full scale: nothing.
  s.rate_full_scale = 0;
  EXPECT_TRUE(FindIrregularStretches(s).empty());
}

TEST(Regimes, AMotorAtItsMaximumForThreeSamplesOrMore) {
  const double h = 0.002;
  const std::size_t n = 5000;
  const std::vector<double> u = Sweep(n, h, 0.1, 4);
  std::vector<double> m1(n, 0.1), m2(n, 0.2);
  m1[100] = m1[101] = 0.99;                                // two samples: not a limit
  for (std::size_t k = 1000; k < 1003; ++k) m2[k] = 0.98;  // three at the bar: one
  for (std::size_t k = 1030; k < 1040; ++k) m1[k] = 1.0;   // 27 samples later (< 0.1 s): joined
  for (std::size_t k = 3000; k < 3100; ++k) m1[k] = 0.995;
  RegimeSignals s{};
  s.h = h;
  s.input = u;
  s.motors = {m1, m2};
  s.motor_names = {"m1", "m2"};
  const auto found = FindIrregularStretches(s);
  ASSERT_EQ(found.size(), 2u);
  EXPECT_EQ(found[0].kind, Kind::kMotorLimit);
  EXPECT_EQ(found[0].begin, 1000u);
  EXPECT_EQ(found[0].end, 1040u);
  EXPECT_EQ(found[0].channel, "m1");  // 10 of its samples at the limit against m2's 3
  EXPECT_DOUBLE_EQ(found[0].peak, 1.0);
  EXPECT_EQ(found[1].begin, 3000u);
  EXPECT_EQ(found[1].end, 3100u);
  EXPECT_DOUBLE_EQ(found[1].peak, 0.995);
}

TEST(Regimes, AnInputStillForTwoSecondsOrMore) {
  const double h = 0.01;
  const std::size_t n = 6000;
  std::vector<double> u = Sweep(n, h, 0.1, 5);
  for (std::size_t k = 2000; k < 2500; ++k) u[k] = 0.05;  // 5 s still
  for (std::size_t k = 4000; k < 4150; ++k) u[k] = 0.05;  // 1.5 s: too short
  RegimeSignals s{};
  s.h = h;
  s.input = u;
  s.input_name = "ua";
  const auto found = FindIrregularStretches(s);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].kind, Kind::kIdle);
  EXPECT_EQ(found[0].channel, "ua");
  EXPECT_EQ(found[0].begin, 2000u);
  EXPECT_EQ(found[0].end, 2500u);
  EXPECT_NEAR(found[0].peak, 0.0, 1e-12);
  // A still input the noise moves by 0.5 % of the sweep's std: still; 2 %: not.
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g(0, 1);
  double sd = 0;
  for (double v : u) sd += v * v / static_cast<double>(n);
  sd = std::sqrt(sd);
  std::vector<double> a = u, b = u;
  for (std::size_t k = 2000; k < 2500; ++k) {
    const double z = g(rng);
    a[k] = 0.05 + 0.005 * sd * z;
    b[k] = 0.05 + 0.02 * sd * z;
  }
  s.input = a;
  EXPECT_EQ(FindIrregularStretches(s).size(), 1u);
  s.input = b;
  EXPECT_TRUE(FindIrregularStretches(s).empty());
}

TEST(Regimes, TheLongestClearRun) {
  std::vector<IrregularStretch> cut(3);
  cut[0].begin = 10, cut[0].end = 20;
  cut[1].begin = 15, cut[1].end = 60;  // overlaps the first
  cut[2].begin = 90, cut[2].end = 95;
  EXPECT_EQ(LongestClearRun(100, cut), (std::pair<std::size_t, std::size_t>{60, 90}));
  EXPECT_EQ(LongestClearRun(200, cut), (std::pair<std::size_t, std::size_t>{95, 200}));
  EXPECT_EQ(LongestClearRun(50, {}), (std::pair<std::size_t, std::size_t>{0, 50}));
  cut[0].begin = 0, cut[2].end = 100;
  EXPECT_EQ(LongestClearRun(100, cut), (std::pair<std::size_t, std::size_t>{60, 90}));
}

}  // namespace
}  // namespace crossid
