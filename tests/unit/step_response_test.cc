// The step response estimated from a flight (frequency/step_response.h): seeded synthetic loops
// of known step responses (first order with a delay, an underdamped second order), their figures
// against the closed forms, the band covering the truth, and the refusals.
#include "frequency/step_response.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "common/error.h"

namespace crossid {
namespace {

// A pilot-like input (filtered noise with held steps), the loop's output integrated finely (RK4 at
// 10 kHz of dx/dt = A x + B u(t - delay), the input held between its samples), sampled, with noise.
struct Loop {
  std::vector<double> u, y;
};
Loop Fly(double fs, double seconds, double delay, double wn, double zeta, double tau, double noise,
         std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const auto n = static_cast<std::size_t>(seconds * fs);
  Loop l;
  l.u.resize(n);
  double a = 0, held = 0;
  for (std::size_t k = 0; k < n; ++k) {
    a = 0.98 * a + 0.2 * g(rng);
    if (k % static_cast<std::size_t>(0.8 * fs) == 0) held = 3 * g(rng);
    l.u[k] = a + held;
  }
  const auto u_at = [&](double t) {
    const double s = (t - delay) * fs;
    if (s < 0) return l.u[0];
    return l.u[std::min(n - 1, static_cast<std::size_t>(std::floor(s)))];
  };
  // State: first order (tau > 0) or second order (wn, zeta).
  double x1 = 0, x2 = 0;
  const double dt = 1e-4;
  const auto f = [&](double t, double a1, double a2, double* d1, double* d2) {
    if (tau > 0) {
      *d1 = (u_at(t) - a1) / tau;
      *d2 = 0;
    } else {
      *d1 = a2;
      *d2 = wn * wn * (u_at(t) - a1) - 2 * zeta * wn * a2;
    }
  };
  double t = 0;
  l.y.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double tk = static_cast<double>(k) / fs;
    while (t < tk - 1e-12) {
      double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
      f(t, x1, x2, &k1a, &k1b);
      f(t + dt / 2, x1 + dt / 2 * k1a, x2 + dt / 2 * k1b, &k2a, &k2b);
      f(t + dt / 2, x1 + dt / 2 * k2a, x2 + dt / 2 * k2b, &k3a, &k3b);
      f(t + dt, x1 + dt * k3a, x2 + dt * k3b, &k4a, &k4b);
      x1 += dt / 6 * (k1a + 2 * k2a + 2 * k3a + k4a);
      x2 += dt / 6 * (k1b + 2 * k2b + 2 * k3b + k4b);
      t += dt;
    }
    l.y[k] = x1 + noise * g(rng);
  }
  return l;
}

TEST(StepResponse, FirstOrderWithADelayAsTheClosedFormGives) {
  const double fs = 500, tau = 0.02, delay = 0.006;
  const Loop l = Fly(fs, 60, delay, 0, 0, tau, 0.05, 1);
  const StepResponse s = EstimateStepResponse(l.u, l.y, fs, {});
  // y = 1 - exp(-(t - delay) / tau): 10-90 % in tau ln 9, 50 % at delay + tau ln 2; the input is
  // held over each sample, so the sampled response lags the continuous one by half a sample.
  const double half = 0.5 / fs;
  EXPECT_NEAR(s.final_value, 1, 0.01);
  EXPECT_NEAR(s.rise_time_s, tau * std::log(9.0), 0.05 * tau * std::log(9.0));
  EXPECT_NEAR(s.delay_s, delay + tau * std::log(2.0) + half, 1.0 / fs);
  EXPECT_LT(s.overshoot_percent, 2);
  EXPECT_NEAR(s.settling_time_s, delay + tau * std::log(50.0) + half, 2.5 / fs);  // within 2 %
  EXPECT_GT(s.windows_used, 40u);
  // The band covers the truth at most instants.
  int inside = 0, total = 0;
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    const double te = s.t[i] - delay - half;
    const double truth = te > 0 ? 1 - std::exp(-te / tau) : 0;
    inside += s.lo[i] - 0.01 <= truth && truth <= s.hi[i] + 0.01;
    ++total;
  }
  EXPECT_GT(inside, 0.9 * total);
  EXPECT_TRUE(s.note.empty()) << s.note;
}

// What the settings resolve (issue 31): the input as its own output is a perfect loop, whose step
// the estimate gives as the reference; a loop whose rise is within 1.5 times it is noted, a slow
// one (tau 20 ms, rising in 44 ms against the reference's few milliseconds) is not, and a lower
// regularisation resolves a faster rise.
TEST(StepResponse, APerfectLoopIsTheReferenceOfWhatTheSettingsResolve) {
  const double fs = 500;
  const Loop l = Fly(fs, 60, 0.006, 0, 0, 0.02, 0.05, 1);
  const StepResponse slow = EstimateStepResponse(l.u, l.y, fs, {});
  const StepResponse perfect = EstimateStepResponseAlone(l.u, l.u, fs, {});
  EXPECT_EQ(slow.reference_rise_s, perfect.rise_time_s);
  EXPECT_EQ(slow.reference_overshoot_percent, perfect.overshoot_percent);
  EXPECT_LT(slow.reference_rise_s, 0.3 * slow.rise_time_s);
  EXPECT_EQ(slow.note.find("faster than they resolve"), std::string::npos) << slow.note;
  const StepResponse self = EstimateStepResponse(l.u, l.u, fs, {});
  EXPECT_EQ(self.rise_time_s, self.reference_rise_s);
  EXPECT_NE(self.note.find("is within 1.5 times a perfect loop's with these settings on this input"),
            std::string::npos)
      << self.note;
  StepOptions sharp;
  sharp.regularisation = 0.001;
  const double r = EstimateStepResponse(l.u, l.y, fs, sharp).reference_rise_s;
  EXPECT_TRUE(std::isnan(r) || r < slow.reference_rise_s) << r;  // NaN: within two samples
}

// A 2 kHz log: the 0.5 s response (1 000 samples) is estimated on the record decimated by 4
// (250 lags at 500 Hz) and keeps the closed form's figures.
TEST(StepResponse, AHighRateRecordIsDecimatedToTheTapLimit) {
  const double fs = 2000, tau = 0.02, delay = 0.006;
  const Loop l = Fly(fs, 60, delay, 0, 0, tau, 0.05, 4);
  const StepResponse s = EstimateStepResponse(l.u, l.y, fs, {});
  EXPECT_EQ(s.decimation, 4u);
  ASSERT_EQ(s.t.size(), 250u);
  EXPECT_DOUBLE_EQ(s.t[1], 1.0 / 500);
  EXPECT_NEAR(s.final_value, 1, 0.01);
  EXPECT_NEAR(s.rise_time_s, tau * std::log(9.0), 0.05 * tau * std::log(9.0));
  EXPECT_NEAR(s.delay_s, delay + tau * std::log(2.0), 1.0 / 500);
  EXPECT_LT(s.overshoot_percent, 2);
  StepOptions o;
  o.max_taps = 1000;  // no decimation: the same figures from the full rate
  const StepResponse full = EstimateStepResponse(l.u, l.y, fs, o);
  EXPECT_EQ(full.decimation, 1u);
  EXPECT_NEAR(full.final_value, s.final_value, 0.01);
  EXPECT_NEAR(full.rise_time_s, s.rise_time_s, 0.05 * s.rise_time_s);
}

TEST(StepResponse, UnderdampedSecondOrderOvershoot) {
  const double fs = 1000, wn = 2 * std::numbers::pi * 8, zeta = 0.4;
  const Loop l = Fly(fs, 40, 0.003, wn, zeta, 0, 0.05, 2);
  const StepResponse s = EstimateStepResponse(l.u, l.y, fs, {});
  const double overshoot = 100 * std::exp(-std::numbers::pi * zeta / std::sqrt(1 - zeta * zeta));  // 25.4 %
  EXPECT_NEAR(s.final_value, 1, 0.02);
  EXPECT_NEAR(s.overshoot_percent, overshoot, 2.5);
  // The 2 % settling time of an underdamped pair: the envelope's, about 4 / (zeta wn) (within 25 %).
  EXPECT_NEAR(s.settling_time_s, 4 / (zeta * wn), 0.25 * 4 / (zeta * wn));
}

TEST(StepResponse, RefusalsAndOptionBounds) {
  const Loop l = Fly(250, 20, 0.01, 0, 0, 0.03, 0.01, 3);
  StepOptions o;
  std::string why;
  o.length_s = 1.5;  // more than half the window
  EXPECT_FALSE(o.IsValid(250, &why));
  o = {};
  o.window_s = 0.01;  // 2.5 samples
  EXPECT_FALSE(o.IsValid(250, &why));
  o = {};
  o.max_taps = 8;
  EXPECT_FALSE(o.IsValid(250, &why));
  o.max_taps = 5000;
  EXPECT_FALSE(o.IsValid(250, &why));
  o = {};
  o.window_s = 1e9;  // a window that would size a huge matrix
  EXPECT_FALSE(o.IsValid(250, &why));
  EXPECT_THROW(EstimateStepResponse(std::vector<double>(100, 0.0), std::vector<double>(100, 0.0), 250, {}),
               Error);
  std::vector<double> flat(l.u.size(), 1.0);
  EXPECT_THROW(EstimateStepResponse(flat, l.y, 250, {}), Error);  // no input activity
  std::vector<double> bad = l.y;
  bad[10] = NAN;
  EXPECT_THROW(EstimateStepResponse(l.u, bad, 250, {}), Error);
}

// What the data do not support is said: an input at the noise's level (an idle stick) leaves the
// final value within its band, and the response is not usable; three windows at least; a loop that
// answers within a sample has no rise time to resolve. A well-excited loop is usable (above).
TEST(StepResponse, TheDataMustDetermineTheResponse) {
  const double fs = 250;
  const Loop strong = Fly(fs, 60, 0.008, 0, 0, 0.03, 0.05, 5);
  const StepResponse ok = EstimateStepResponse(strong.u, strong.y, fs, {});
  EXPECT_TRUE(ok.IsUsable());
  // The same loop, its input a thousandth as large: the output is the sensor's noise.
  Loop idle = strong;
  for (double& v : idle.u) v *= 0.001;
  std::mt19937_64 rng(6);
  std::normal_distribution<double> g(0, 0.05);
  for (std::size_t k = 0; k < idle.y.size(); ++k) idle.y[k] = 0.001 * strong.y[k] + g(rng);
  const StepResponse no = EstimateStepResponse(idle.u, idle.y, fs, {});
  ASSERT_FALSE(no.IsUsable());
  EXPECT_NE(no.reasons.front().find("is not determined: its 95 % band"), std::string::npos)
      << no.reasons.front();
  // Two windows: no band to judge by.
  const std::vector<double> u(strong.u.begin(), strong.u.begin() + 750),
      y(strong.y.begin(), strong.y.begin() + 750);
  const StepResponse few = EstimateStepResponse(u, y, fs, {});
  EXPECT_LT(few.windows_used, 3u);
  ASSERT_FALSE(few.IsUsable());
  EXPECT_NE(few.reasons.front().find("too few for a confidence band"), std::string::npos);
  // A pure gain answers within the sample: the estimated 10-90 % rise (about two samples, the
  // regularisation's) is not resolved.
  std::vector<double> gain = strong.u;
  for (std::size_t k = 0; k < gain.size(); ++k) gain[k] = 2 * strong.u[k] + g(rng);
  const StepResponse fast = EstimateStepResponse(strong.u, gain, fs, {});
  EXPECT_TRUE(fast.IsUsable());
  EXPECT_NEAR(fast.final_value, 2, 0.1);
  EXPECT_TRUE(std::isnan(fast.rise_time_s));
  EXPECT_NE(fast.note.find("under two samples"), std::string::npos) << fast.note;
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The regularisation from the data (issue 31) follows the noise: a clean loop is left nearly
// unregularised, a noisy one smoothed, and at its choice the final value is the loop's.
TEST(StepResponse, TheDataChooseTheRegularisationByTheirNoise) {
  StepOptions o;
  const Loop clean = Fly(250, 120, 0.008, 0, 0, 0.02, 0.0, 11),
             noisy = Fly(250, 120, 0.008, 0, 0, 0.02, 3.0, 11);
  const double quiet = RegularisationFromData(clean.u, clean.y, 250, o),
               loud = RegularisationFromData(noisy.u, noisy.y, 250, o);
  EXPECT_LE(quiet, 1e-3);
  EXPECT_GT(loud, quiet);
  o.regularisation_from_data = true;
  const StepResponse s = EstimateStepResponse(noisy.u, noisy.y, 250, o);
  EXPECT_TRUE(s.regularisation_from_data);
  EXPECT_EQ(s.regularisation, loud);
  EXPECT_NEAR(s.final_value, 1.0, 0.05);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// By throttle band (issue 31, PIDtoolbox): a band takes only the windows whose mean band signal lies in
// it; two bands that split the record share its windows between them.
TEST(StepResponse, ABandTakesOnlyItsWindows) {
  const Loop l = Fly(250, 60, 0.008, 0, 0, 0.02, 0.05, 5);
  std::vector<double> throttle(l.u.size());
  for (std::size_t k = 0; k < throttle.size(); ++k) throttle[k] = k < throttle.size() / 2 ? 0.2 : 0.7;
  StepOptions o;
  const StepResponse all = EstimateStepResponse(l.u, l.y, 250, o);
  o.band_signal = throttle;
  o.band_lo = 0, o.band_hi = 0.5;
  const StepResponse low = EstimateStepResponse(l.u, l.y, 250, o);
  o.band_lo = 0.5, o.band_hi = 1;
  const StepResponse high = EstimateStepResponse(l.u, l.y, 250, o);
  EXPECT_GT(low.windows_used, 10u);
  EXPECT_GT(high.windows_used, 10u);
  // Every window's mean lies in one band or the other.
  EXPECT_EQ(low.windows_used + high.windows_used, all.windows_used);
  EXPECT_NEAR(low.final_value, 1.0, 0.05);
  EXPECT_NEAR(high.final_value, 1.0, 0.05);
  o.band_lo = 0.8, o.band_hi = 0.9;
  EXPECT_THROW(EstimateStepResponse(l.u, l.y, 250, o), Error);  // no window in the band
  o.band_lo = 0.9, o.band_hi = 0.8;
  EXPECT_THROW(EstimateStepResponse(l.u, l.y, 250, o), Error);  // an empty band
}

}  // namespace
}  // namespace crossid
