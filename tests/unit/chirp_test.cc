#include "excitation/chirp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "fit/chirp_fit.h"

namespace crossid {
namespace {

TEST(Chirp, LinearSweepIsEq321SampleBySample) {
  ChirpOptions o;
  o.f0_hz = 0.3;
  o.f1_hz = 2.5;
  o.duration_s = 20;
  o.amplitude = 0.2;
  o.rate_hz = 50;
  const Dataset d = MakeChirp(o);
  ASSERT_EQ(d.size(), 1001u);
  const double k = (2.5 - 0.3) / 20;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double t = d.t()[i];
    EXPECT_NEAR(d.Get("u")[i], 0.2 * std::sin(2 * std::numbers::pi * (0.3 + k / 2 * t) * t), 1e-12) << t;
    double ph, f;
    ChirpPhase(o, t, &ph, &f);
    EXPECT_NEAR(f, 0.3 + k * t, 1e-12);
  }
  EXPECT_EQ(*d.metadata().Find("chirp_f1"), "2.5");
  EXPECT_EQ(d.ColumnNames(), (std::vector<std::string>{"t", "u"}));
}

TEST(Chirp, DwellLogFadeRepeatAndWander) {
  ChirpOptions o;
  o.f0_hz = 0.25;
  o.f1_hz = 2;
  o.duration_s = 28;
  o.amplitude = 0.1;
  o.dwell_cycles = 2;  // 8 s at 0.25 Hz
  double ph, f;
  ChirpPhase(o, 4.0, &ph, &f);
  EXPECT_DOUBLE_EQ(f, 0.25);
  EXPECT_NEAR(ph, 2 * std::numbers::pi * 1.0, 1e-12);
  ChirpPhase(o, 8.0 + 10.0, &ph, &f);
  EXPECT_NEAR(f, 0.25 + (2 - 0.25) / 20 * 10, 1e-12);
  o.logarithmic = true;
  o.dwell_cycles = 0;
  ChirpPhase(o, 14.0, &ph, &f);
  EXPECT_NEAR(f, 0.25 * std::sqrt(8.0), 1e-12);  // halfway: geometric mean
  // Phase is the integral of frequency: check by finite differences.
  double p1, p2, f1;
  ChirpPhase(o, 10.0, &p1, &f1);
  ChirpPhase(o, 10.0 + 1e-6, &p2, &f1);
  EXPECT_NEAR((p2 - p1) / 1e-6 / (2 * std::numbers::pi), f1, 1e-5);
  o.logarithmic = false;
  o.fade_s = 2;
  o.repeat = 2;
  o.gap_s = 5;
  o.wander = 0.15;
  const Dataset d = MakeChirp(o);
  EXPECT_NEAR(d.Duration(), 5 + 2 * 33.0, 1e-9);
  double peak = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double t = d.t()[i];
    if (t < 5 || (t > 33 && t < 38) || t > 66) {
      EXPECT_EQ(d.Get("u")[i], 0.0) << t;  // hover gaps
    }
    peak = std::max(peak, std::abs(d.Get("u")[i]));
  }
  EXPECT_LE(peak, 0.1 * 1.15 + 1e-12);
  EXPECT_GT(peak, 0.09);
  EXPECT_EQ(MakeChirp(o).Get("u"), d.Get("u"));  // seeded: the same profile again
}

TEST(Chirp, RefusesNonsense) {
  ChirpOptions o;
  std::string why;
  o.f1_hz = o.f0_hz;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("must be above f0"), std::string::npos);
  o = ChirpOptions{};
  o.dwell_cycles = 10;  // 50 s at 0.2 Hz > 30 s
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("not longer than the dwell"), std::string::npos);
  o = ChirpOptions{};
  o.f1_hz = 30;
  std::string field;
  EXPECT_FALSE(o.IsValid(&why, &field));
  EXPECT_NE(why.find("below twice f1"), std::string::npos);
  EXPECT_EQ(field, "rate_hz");  // the member that is wrong, for the caller to name its option
  o = ChirpOptions{};
  o.amplitude = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THROW(MakeChirp(o), Error);
}

TEST(ChirpFit, RecoversEq321FromANoisyFlownSweep) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 0.005);
  Dataset d("flown.log");
  std::vector<double> u;
  const double A = 0.15, f0 = 0.3, k = 0.08, phi = 0.7;
  for (int i = 0; i <= 1500; ++i) {
    const double t = i * 0.02;
    d.mutable_t().push_back(10 + t);
    u.push_back(0.066 + A * std::sin(2 * std::numbers::pi * (f0 + k / 2 * t) * t + phi) + g(rng));
  }
  d.AddChannel("ua", u);
  const ChirpFitResult r = FitChirp(d, "ua");
  EXPECT_NEAR(r.linear.amplitude, A, 0.002);
  EXPECT_NEAR(r.linear.f0_hz, f0, 0.002);
  EXPECT_NEAR(r.linear.k_hz_per_s, k, 0.0005);
  EXPECT_NEAR(r.linear.offset, 0.066, 0.001);
  EXPECT_GT(r.linear.fit_percent, 95);
  EXPECT_NEAR(r.band_lo_hz, f0, 0.01);
  EXPECT_NEAR(r.band_hi_hz, f0 + k * 30, 0.02);
  EXPECT_LT(r.max_nonlinearity_hz, 0.02);
}

TEST(ChirpFit, SeesANonLinearRiseAndTheDepartureFromTheProfile) {
  // The pilot's frequency rises slowly first, then fast: f = 0.2 + 1.8 (t/T)^2.
  Dataset d("flown.log");
  std::vector<double> u;
  const double T = 30;
  for (int i = 0; i <= 1500; ++i) {
    const double t = i * 0.02;
    d.mutable_t().push_back(t);
    // phase = 2 pi (0.2 t + 0.6 T (t/T)^3)
    u.push_back(0.1 * std::sin(2 * std::numbers::pi * (0.2 * t + 0.6 * T * std::pow(t / T, 3))));
  }
  d.AddChannel("ua", u);
  ChirpOptions profile;
  profile.f0_hz = 0.2;
  profile.f1_hz = 2.0;
  profile.duration_s = T;
  profile.amplitude = 0.1;
  const ChirpFitResult r = FitChirp(d, "ua", {}, profile);
  EXPECT_GT(r.polynomial.fit_percent, r.linear.fit_percent);
  EXPECT_GT(r.polynomial.fit_percent, 99);
  EXPECT_GT(r.max_nonlinearity_hz, 0.2);
  const double f_mid = 0.2 + 1.8 * 0.25;
  EXPECT_NEAR(r.FrequencyAt(15), f_mid, 0.05);
  EXPECT_NEAR(r.band_hi_hz, 2.0, 0.1);
  EXPECT_TRUE(r.has_profile);
  EXPECT_GT(r.profile_freq_max_hz, 0.4);  // the flight lagged the profile mid-sweep
  EXPECT_LT(r.FrequencyAt(15), 1.1 - 0.4);
  EXPECT_NEAR(r.amplitude_ratio, 1.0, 0.02);
}

TEST(ChirpFit, RefusesAWindowThatIsNoSweep) {
  Dataset d("hover.log");
  std::vector<double> u;
  for (int i = 0; i < 500; ++i) {
    d.mutable_t().push_back(i * 0.02);
    u.push_back(0.066 + 0.0001 * std::sin(0.01 * i));
  }
  d.AddChannel("ua", u);
  EXPECT_THROW(FitChirp(d, "ua"), Error);
}

}  // namespace
}  // namespace crossid
