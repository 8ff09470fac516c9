#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/error.h"
#include "frequency/margins.h"
#include "frequency/response.h"
#include "test_util.h"

namespace crossid {
namespace {

using cd = std::complex<double>;

// tests/fixtures/scipy_frf.txt, written by scripts/make-frf-fixtures.py with SciPy.
const std::map<std::string, std::vector<double>>& Reference() {
  static const auto ref =
      test::LoadFixture(std::string(CROSSID_SOURCE_DIR) + "/tests/fixtures/scipy_frf.txt");
  return ref;
}

// The fixture's records (see scripts/make-frf-fixtures.py): a swept sine and LCG noise through
// y = (0.05 + 0.03 z^-1) / (1 - 1.2 z^-1 + 0.44 z^-2) u, plus output noise.
struct Pair {
  std::vector<double> u, y;
};
Pair FixtureRecord(std::uint64_t seed, std::size_t n) {
  std::uint64_t s = seed;
  const auto noise = [&] {
    s = (1103515245 * s + 12345) % (std::uint64_t{1} << 31);
    return static_cast<double>(s) / static_cast<double>(std::uint64_t{1} << 31) - 0.5;
  };
  Pair p;
  std::vector<double> nu(n), ny(n);
  for (std::size_t k = 0; k < n; ++k) {
    nu[k] = noise();
    ny[k] = noise();
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double kk = static_cast<double>(k);
    p.u.push_back(0.5 * std::sin(0.031 * kk + 0.001 * kk * kk) + 0.2 * nu[k]);
  }
  double y1 = 0, y2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double v = 0.05 * p.u[k] + (k ? 0.03 * p.u[k - 1] : 0.0) + 1.2 * y1 - 0.44 * y2;
    y2 = y1;
    y1 = v;
    p.y.push_back(v + 0.05 * ny[k]);
  }
  return p;
}

TEST(FrequencyResponse, WelchH1AndCoherenceEqualScipy) {
  const auto& ref = Reference();
  ASSERT_FALSE(ref.empty()) << "tests/fixtures/scipy_frf.txt is missing";
  const Pair a = FixtureRecord(7, 3000), b = FixtureRecord(11, 2200);
  for (const auto& [tag, window, overlap, taper] :
       {std::tuple{std::string("hann256"), 256, 0.5, Taper::kHann},
        std::tuple{std::string("rect200"), 200, 0.75, Taper::kRectangular}}) {
    SCOPED_TRACE(tag);
    WelchOptions o;
    o.window = static_cast<std::size_t>(window);
    o.overlap = overlap;
    o.taper = taper;
    const FrequencyResponseEstimate f = WelchFrequencyResponse({{a.u, a.y}, {b.u, b.y}}, 50.0, o);
    const auto& fr = ref.at("f_" + tag);
    ASSERT_EQ(f.freq_hz.size(), fr.size());
    double worst_h = 0, worst_c = 0, worst_g = 0;
    for (std::size_t k = 1; k < fr.size(); ++k) {
      EXPECT_DOUBLE_EQ(f.freq_hz[k], fr[k]);
      const cd h(ref.at("hre_" + tag)[k], ref.at("him_" + tag)[k]);
      worst_h = std::max(worst_h, std::abs(f.h[k] - h) / std::abs(h));
      worst_c = std::max(worst_c, std::abs(f.coherence[k] - ref.at("coh_" + tag)[k]));
      worst_g = std::max(worst_g, std::abs(f.gxx[k] - ref.at("gxx_" + tag)[k]) / ref.at("gxx_" + tag)[k]);
      worst_g = std::max(worst_g, std::abs(f.gyy[k] - ref.at("gyy_" + tag)[k]) / ref.at("gyy_" + tag)[k]);
    }
    EXPECT_LT(worst_h, 1e-9);
    EXPECT_LT(worst_c, 1e-9);
    EXPECT_LT(worst_g, 1e-9);
    // One record alone against scipy.signal.coherence itself.
    const FrequencyResponseEstimate one = WelchFrequencyResponse({{a.u, a.y}}, 50.0, o);
    for (std::size_t k = 1; k < fr.size(); ++k) EXPECT_NEAR(one.coherence[k], ref.at("coh1_" + tag)[k], 1e-9);
  }
}

// The spectra by a direct DFT of every segment (means removed, tapered), against both
// estimators for even, odd and prime windows and a window over several chunks of work: the
// packing of two signals into one complex transform and the real transform of a third
// (the two-input estimate's output) are checked bin by bin.
TEST(FrequencyResponse, SpectraEqualADirectDftForEveryWindowLength) {
  std::mt19937_64 rng(20261215);
  std::normal_distribution<double> g;
  for (const std::size_t n : {8, 9, 13, 16, 60, 97}) {
    SCOPED_TRACE(n);
    // n = 16 over 600 000 samples: 75 000 segments, the work of two chunks on two threads.
    const std::size_t len = n == 16 ? 600000 : 11 * n + 3, step = n - n / 3;
    std::vector<double> x1(len), x2(len), y(len);
    for (std::size_t i = 0; i < len; ++i) {
      x1[i] = 3.0 + g(rng);
      x2[i] = 0.6 * x1[i] + g(rng);
      y[i] = 0.5 * x1[i] - 0.2 * x2[i] + (i ? 0.3 * x1[i - 1] : 0.0) + 0.1 * g(rng) - 7.0;
    }
    const std::vector<double> w = TaperWindow(n, Taper::kHann);
    const std::size_t bins = n / 2 + 1;
    // G[a][b][k] = sum over segments of conj(A_k) B_k, signals x1, x2, y.
    std::vector<std::vector<std::vector<cd>>> G(3, std::vector<std::vector<cd>>(3, std::vector<cd>(bins)));
    const std::vector<const std::vector<double>*> sig = {&x1, &x2, &y};
    for (std::size_t start = 0; start + n <= len; start += step) {
      std::vector<std::vector<cd>> F(3, std::vector<cd>(bins));
      for (std::size_t a = 0; a < 3; ++a) {
        double mean = 0;
        for (std::size_t i = 0; i < n; ++i) mean += (*sig[a])[start + i] / static_cast<double>(n);
        for (std::size_t k = 0; k < bins; ++k)
          for (std::size_t i = 0; i < n; ++i)
            F[a][k] +=
                ((*sig[a])[start + i] - mean) * w[i] *
                std::polar(1.0, -2 * std::numbers::pi * static_cast<double>(k * i) / static_cast<double>(n));
      }
      for (std::size_t a = 0; a < 3; ++a)
        for (std::size_t b = 0; b < 3; ++b)
          for (std::size_t k = 0; k < bins; ++k) G[a][b][k] += std::conj(F[a][k]) * F[b][k];
    }
    WelchOptions o;
    o.window = n;
    o.overlap = static_cast<double>(n / 3) / static_cast<double>(n) + 1e-12;
    const FrequencyResponseEstimate one = WelchFrequencyResponse({{x1, y}}, 1.0, o);
    const TwoInputResponse two = WelchTwoInputResponse({{x1, x2, y}}, 1.0, o);
    ASSERT_EQ(one.h.size(), bins);
    for (std::size_t k = 1; k < bins; ++k) {
      const cd h = G[0][2][k] / G[0][0][k];
      EXPECT_LT(std::abs(one.h[k] - h), 1e-10 * std::abs(h)) << k;
      EXPECT_NEAR(one.coherence[k], std::norm(G[0][2][k]) / (G[0][0][k].real() * G[2][2][k].real()), 1e-10);
      const cd det = G[0][0][k] * G[1][1][k] - G[0][1][k] * G[1][0][k];
      const cd h1 = (G[1][1][k] * G[0][2][k] - G[0][1][k] * G[1][2][k]) / det;
      const cd h2 = (G[0][0][k] * G[1][2][k] - G[1][0][k] * G[0][2][k]) / det;
      EXPECT_LT(std::abs(two.h[0][k] - h1), 1e-9 * std::abs(h1)) << k;
      EXPECT_LT(std::abs(two.h[1][k] - h2), 1e-9 * std::abs(h2)) << k;
    }
  }
}

// A Hann window 50 % overlapped: neighbouring segments correlate by rho = 1/36 (the squared
// normalised overlap of sin^2 and cos^2), so K segments count as K / (1 + 2 (1 - 1/K) / 36).
TEST(FrequencyResponse, EquivalentAveragesByHand) {
  EXPECT_NEAR(EquivalentAverages(10, 256, 128, Taper::kHann), 10.0 / (1.0 + 2.0 * 0.9 / 36.0), 1e-12);
  EXPECT_DOUBLE_EQ(EquivalentAverages(10, 256, 256, Taper::kHann), 10.0);
  EXPECT_DOUBLE_EQ(EquivalentAverages(7, 100, 100, Taper::kRectangular), 7.0);
  // Rectangular, half overlap: rho = (1/2)^2.
  EXPECT_NEAR(EquivalentAverages(4, 100, 50, Taper::kRectangular), 4.0 / (1.0 + 2.0 * 0.75 * 0.25), 1e-12);
  EXPECT_EQ(EquivalentAverages(0, 100, 50, Taper::kHann), 0.0);
}

// A known discrete filter driven by white noise: H1 is the filter's H(e^jw) where the input has
// power, to within the estimate's random error; the coherence falls with output noise as
// gamma^2 = |H|^2 Gxx / (|H|^2 Gxx + Gnn).
TEST(FrequencyResponse, RecoversAKnownFilterAndTheCoherenceTheoryGives) {
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = 200000;
  std::vector<double> u(n), clean(n);
  double y1 = 0, y2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    u[k] = g(rng);
    const double v = 0.05 * u[k] + (k ? 0.03 * u[k - 1] : 0.0) + 1.2 * y1 - 0.44 * y2;
    y2 = y1;
    y1 = v;
    clean[k] = v;
  }
  const double fs = 100;
  const auto truth = [&](double f) {
    const cd z1 = std::exp(cd(0.0, -2.0 * std::numbers::pi * f / fs));
    return (0.05 + 0.03 * z1) / (1.0 - 1.2 * z1 + 0.44 * z1 * z1);
  };
  WelchOptions o;
  o.window = 512;
  for (const double sigma : {0.0, 0.05, 0.2}) {
    SCOPED_TRACE(sigma);
    std::vector<double> y = clean;
    for (double& v : y) v += sigma * g(rng);
    const FrequencyResponseEstimate f = WelchFrequencyResponse({{u, y}}, fs, o);
    int outside = 0, checked = 0;
    std::string outside_at;
    double worst_coh = 0;
    for (std::size_t k = 2; k + 1 < f.freq_hz.size(); ++k) {
      const cd h = truth(f.freq_hz[k]);
      // Theory: white input (Gxx = 2/fs), white output noise (Gnn = 2 sigma^2 / fs).
      const double s = std::norm(h) * 2.0 / fs, nn = 2.0 * sigma * sigma / fs;
      worst_coh = std::max(worst_coh, std::abs(f.coherence[k] - s / (s + nn)));
      // The random error holds where the coherence does (CIFER's gamma^2 >= 0.6); below, the
      // output is mostly noise and |H| far from Gaussian.
      if (f.coherence[k] < 0.6) continue;
      ++checked;
      // 3 random errors, plus a bias floor of 0.2 % (leakage of a 512-sample window).
      if (std::abs(f.h[k] - h) / std::abs(h) > 3 * f.random_error[k] + 2e-3) {
        ++outside;
        // Appended piece by piece: GCC 12 warns -Wrestrict (falsely) inside operator+ here.
        outside_at.append(" ").append(std::to_string(f.freq_hz[k])).append(" Hz");
      }
    }
    EXPECT_LE(outside, checked / 100) << outside << " of " << checked << " bins, at" << outside_at;
    EXPECT_GT(checked, 40);  // the band of coherence >= 0.6 (46 bins of 255 at the most noise)
    EXPECT_LT(worst_coh, sigma == 0 ? 1e-3 : 0.06);
  }
}

// The random-error formula against a Monte Carlo: over seeded realisations of a white input
// through a first-order lag and its output noise, the spread of |H| at each bin matches eps |H|
// (within a quarter), the overlapped Hann segments counted as their equivalent averages.
TEST(FrequencyResponse, RandomErrorMatchesAMonteCarlo) {
  const std::size_t n = 8192;
  const double fs = 100;
  std::mt19937_64 rng(99);
  std::normal_distribution<double> g(0.0, 1.0);
  WelchOptions o;
  o.window = 256;
  const int runs = 300;
  const std::vector<std::size_t> bins = {3, 5, 20, 40, 80, 120};
  std::vector<double> sum(bins.size()), sq(bins.size()), eps(bins.size());
  std::vector<double> u(n), y(n);
  for (int r = 0; r < runs; ++r) {
    // Input and noise both random, as the formula assumes (with one input held, the segments'
    // start-up transients repeat and are no longer noise).
    double x = 0;
    for (std::size_t k = 0; k < n; ++k) {
      u[k] = g(rng);
      x = 0.9 * x + 0.1 * u[k];
      y[k] = x + 0.05 * g(rng);
    }
    const FrequencyResponseEstimate f = WelchFrequencyResponse({{u, y}}, fs, o);
    for (std::size_t i = 0; i < bins.size(); ++i) {
      const double m = std::abs(f.h[bins[i]]);
      sum[i] += m;
      sq[i] += m * m;
      eps[i] += f.random_error[bins[i]] / runs;
    }
  }
  for (std::size_t i = 0; i < bins.size(); ++i) {
    const double mean = sum[i] / runs, sd = std::sqrt(sq[i] / runs - mean * mean);
    const double predicted = eps[i] * mean;
    EXPECT_NEAR(sd / predicted, 1.0, 0.25)
        << "bin " << bins[i] << ": spread " << sd << ", predicted " << predicted;
  }
}

// White noise through the first-order lag y = (1 - a) / (1 - a z^-1) u, plus white output noise,
// seeded.
void LagRecord(std::uint64_t seed, std::size_t n, double a, double noise, std::vector<double>* u,
               std::vector<double>* y) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  u->resize(n);
  y->resize(n);
  double x = 0;
  for (std::size_t k = 0; k < n; ++k) {
    (*u)[k] = g(rng);
    x = a * x + (1 - a) * (*u)[k];
    (*y)[k] = x + noise * g(rng);
  }
}

TEST(FrequencyResponse, CompositeFollowsAKnownFilterOverItsBand) {
  const std::size_t n = 60000;
  const double fs = 200;
  std::vector<double> u, y;
  LagRecord(7, n, 0.95, 0.01, &u, &y);  // a first-order lag, pole at about 1.6 Hz
  CompositeOptions o;
  o.f_max_hz = 20;
  const FrequencyResponseEstimate f = CompositeFrequencyResponse({{u, y}}, fs, o);
  ASSERT_EQ(f.freq_hz.size(), 200u);
  EXPECT_NEAR(f.freq_hz.front(), 2.0 * fs / static_cast<double>(n / 5), 1e-12);
  EXPECT_NEAR(f.freq_hz.back(), 20.0, 1e-9);
  int outside = 0;
  for (std::size_t k = 0; k < f.freq_hz.size(); ++k) {
    const cd z1 = std::exp(cd(0.0, -2.0 * std::numbers::pi * f.freq_hz[k] / fs));
    const cd h = 0.05 / (1.0 - 0.95 * z1);
    if (std::abs(f.h[k] - h) / std::abs(h) > 3 * f.random_error[k] + 5e-3) ++outside;
    EXPECT_GT(f.coherence[k], 0.9);
  }
  EXPECT_LE(outside, 4);
  // Phase unwrapped and continuous: a lag from about 0 down towards -90 degrees.
  const auto ph = f.PhaseDegUnwrapped();
  for (std::size_t k = 1; k < ph.size(); ++k) EXPECT_LT(std::abs(ph[k] - ph[k - 1]), 10.0);
  EXPECT_LT(ph.back(), -60.0);
}

// CompositeOptions::time_scale: a window shorter than window_time_scales times it is left out at
// that frequency; with a time scale that rules out every window but the longest, the composite is
// the longest window's estimate alone, and with one of 0 it is every window wherever it reaches.
TEST(FrequencyResponse, CompositeLeavesOutWindowsTooShortForTheTimeScale) {
  const double fs = 100;
  std::vector<double> u, y;
  LagRecord(11, 20000, 0.9, 0.05, &u, &y);
  CompositeOptions all, longest_only, one;
  // Every window wherever it reaches: a time scale of 0 restricts none (without any, the composite
  // takes its own first estimate's).
  all.time_scale = [](double) { return 0.0; };
  one.windows = 1;
  longest_only.time_scale = [](double) { return 1e3; };  // no window is 100 000 s long
  const FrequencyResponseEstimate a = CompositeFrequencyResponse({{u, y}}, fs, all);
  const FrequencyResponseEstimate b = CompositeFrequencyResponse({{u, y}}, fs, longest_only);
  const FrequencyResponseEstimate c = CompositeFrequencyResponse({{u, y}}, fs, one);
  ASSERT_EQ(b.freq_hz, c.freq_hz);
  double differ = 0;
  for (std::size_t k = 0; k < b.freq_hz.size(); ++k) {
    EXPECT_NEAR(std::abs(b.h[k] - c.h[k]), 0.0, 1e-12 * std::abs(c.h[k])) << b.freq_hz[k];
    // (The composite's error adds the longest window's bias as the next window shows it: one window
    // alone has no such estimate.)
    EXPECT_GE(b.random_error[k], c.random_error[k] - 1e-12);
    differ = std::max(differ, std::abs(a.h[k] - c.h[k]));
  }
  EXPECT_GT(differ, 1e-4);  // the default composite does use the shorter windows
  // A time scale of 0.4 s: at 100 of it (40 s) only the 40 s window counts, so below ...
  CompositeOptions some;
  some.time_scale = [](double f) { return f < 5 ? 0.4 : 0.0; };
  const FrequencyResponseEstimate d = CompositeFrequencyResponse({{u, y}}, fs, some);
  for (std::size_t k = 0; k < d.freq_hz.size(); ++k) {
    if (d.freq_hz[k] < 5)
      EXPECT_NEAR(std::abs(d.h[k] - c.h[k]), 0.0, 1e-12 * std::abs(c.h[k])) << d.freq_hz[k];
    else
      EXPECT_NEAR(std::abs(d.h[k] - a.h[k]), 0.0, 1e-12 * std::abs(a.h[k])) << d.freq_hz[k];
  }
  some.window_time_scales = 0;
  std::string why;
  EXPECT_FALSE(some.IsValid(&why));
  EXPECT_NE(why.find("time scales per window"), std::string::npos) << why;
}

TEST(FrequencyResponse, BadInputsAreClearErrors) {
  const std::vector<double> a(100, 1.0), b(99, 1.0);
  WelchOptions o;
  o.window = 64;
  const auto message = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message([&] {
              WelchFrequencyResponse({{a, b}}, 50, o);
            }).find("differ in length (100 and 99"),
            std::string::npos);
  EXPECT_NE(message([&] { WelchFrequencyResponse({}, 50, o); }).find("no records"), std::string::npos);
  o.window = 128;
  EXPECT_NE(message([&] {
              WelchFrequencyResponse({{a, a}}, 50, o);
            }).find("longer than every record"),
            std::string::npos);
  std::vector<double> nan = a;
  nan[10] = std::nan("");
  o.window = 64;
  EXPECT_NE(message([&] {
              WelchFrequencyResponse({{nan, a}}, 50, o);
            }).find("sample 11 is missing"),
            std::string::npos);
  std::string why, field;
  o.overlap = 1.0;
  EXPECT_FALSE(o.IsValid(&why, &field));
  EXPECT_EQ(field, "overlap");
  o.overlap = 0.5;
  o.window = 4;
  EXPECT_FALSE(o.IsValid(&why, &field));
  EXPECT_EQ(field, "window");
  CompositeOptions c;
  EXPECT_NE(message([&] {
              CompositeFrequencyResponse({{a, a}}, 50, c);
            }).find("at least 160"),
            std::string::npos);
  c.points = 1;
  EXPECT_FALSE(c.IsValid(&why, &field));
  EXPECT_EQ(field, "points");
  EXPECT_THROW(ParseTaper("kaiser"), Error);
  EXPECT_EQ(ParseTaper("rect"), Taper::kRectangular);
}

// ADS-33's bandwidth and phase delay against the closed forms of a known attitude response,
// phi / stick = K e^(-Td s) / (s (T s + 1)): phase(w) = -90 - atan(w T) - w Td (deg, Td in deg/rad),
// |phi / stick| = K / (w sqrt(1 + (w T)^2)); each crossing solved by bisection here.
FrequencyResponseEstimate Analytic(double K, double T, double Td, bool rate,
                                   double coherence_above_hz = 1e9) {
  FrequencyResponseEstimate r;
  for (int k = 0; k < 2000; ++k) {
    const double f = 0.05 * std::pow(10.0, k / 1999.0 * 3);  // 0.05-50 Hz
    const std::complex<double> s(0, 2 * std::numbers::pi * f);
    std::complex<double> h = K * std::exp(-s * Td) / (s * (T * s + 1.0));
    if (rate) h *= s;  // the rate response: the attitude one times s
    r.freq_hz.push_back(f);
    r.h.push_back(h);
    r.coherence.push_back(f <= coherence_above_hz ? 1.0 : 0.2);
    r.random_error.push_back(0);
  }
  return r;
}

double Bisect(const std::function<double(double)>& g, double lo, double hi) {
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (g(lo) > 0) == (g(mid) > 0) ? lo = mid : hi = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(HandlingQualities, BandwidthAndPhaseDelayOfAKnownAttitudeResponse) {
  const double K = 3, T = 0.08, Td = 0.03;
  const auto phase = [&](double w) {
    return -90 - std::atan(w * T) * 180 / std::numbers::pi - w * Td * 180 / std::numbers::pi;
  };
  const auto mag = [&](double w) { return 20 * std::log10(K / (w * std::sqrt(1 + w * w * T * T))); };
  const double w135 = Bisect([&](double w) { return phase(w) + 135; }, 0.1, 300);
  const double w180 = Bisect([&](double w) { return phase(w) + 180; }, 0.1, 300);
  const double wg = Bisect([&](double w) { return mag(w) - (mag(w180) + 6); }, 0.1, w180);
  const double tau_p = -(phase(2 * w180) + 180) * std::numbers::pi / 180 / (2 * w180);
  for (const bool rate : {false, true}) {
    SCOPED_TRACE(rate ? "rate response" : "attitude response");
    const HandlingQualities q = AttitudeBandwidth(Analytic(K, T, Td, rate), rate);
    const double to_hz = 1 / (2 * std::numbers::pi);
    EXPECT_NEAR(q.bandwidth_phase_hz, w135 * to_hz, 1e-3 * w135 * to_hz);
    EXPECT_NEAR(q.f180_hz, w180 * to_hz, 1e-3 * w180 * to_hz);
    EXPECT_NEAR(q.bandwidth_gain_hz, wg * to_hz, 2e-3 * wg * to_hz);
    EXPECT_NEAR(q.bandwidth_hz, std::min(w135, wg) * to_hz, 2e-3 * w135 * to_hz);
    EXPECT_EQ(q.gain_limited, wg < w135);
    EXPECT_NEAR(q.phase_delay_s, tau_p, 2e-3 * tau_p);
    EXPECT_TRUE(q.note.empty()) << q.note;
  }
  // The other sense (K < 0) is the same vehicle: the same figures, and said.
  const HandlingQualities neg = AttitudeBandwidth(Analytic(-K, T, Td, false), false);
  EXPECT_NEAR(neg.bandwidth_phase_hz, w135 / (2 * std::numbers::pi), 1e-2);
  EXPECT_NE(neg.note.find("negative sense"), std::string::npos);
  // Twice the -180 deg frequency beyond the coherent band: no phase delay, and the reason.
  const HandlingQualities cut =
      AttitudeBandwidth(Analytic(K, T, Td, false, 1.5 * w180 / (2 * std::numbers::pi)), false);
  EXPECT_NEAR(cut.f180_hz, w180 / (2 * std::numbers::pi), 1e-2);
  EXPECT_TRUE(std::isnan(cut.phase_delay_s));
  EXPECT_NE(cut.note.find("no phase delay"), std::string::npos) << cut.note;
}

// A loop closed on a noisy measurement: plant y = P u (a first-order lag), controller
// u = kp (r - (y + n)) with a reference r and a large measurement noise n. The H1 estimate from
// (u, y + n) is pulled towards -1 / kp where n dominates; the reference-signal estimate
// (r -> y) / (r -> u) gives the plant.
// L = K e^(-s Td) / (s (T s + 1)): the crossover, phase margin and delay margin, the -180 deg
// frequency and the gain margin by bisection on the closed form; L from T = L / (1 + L) again.
TEST(LoopMargins, MarginsOfAKnownLoop) {
  const double K = 12, T = 0.05, Td = 0.02;
  const FrequencyResponseEstimate L = Analytic(K, T, Td, false);
  const auto phase = [&](double w) {
    return -90 - std::atan(w * T) * 180 / std::numbers::pi - w * Td * 180 / std::numbers::pi;
  };
  const auto mag = [&](double w) { return 20 * std::log10(K / (w * std::sqrt(1 + w * w * T * T))); };
  const double wc = Bisect(mag, 0.1, 300), w180 = Bisect([&](double w) { return phase(w) + 180; }, 0.1, 300);
  const double to_hz = 1 / (2 * std::numbers::pi);
  const LoopMargins m = BrokenLoopMargins(L);
  EXPECT_NEAR(m.crossover_hz, wc * to_hz, 1e-3 * wc * to_hz);
  EXPECT_NEAR(m.phase_margin_deg, 180 + phase(wc), 0.05);
  EXPECT_NEAR(m.delay_margin_s, (180 + phase(wc)) / (360 * wc * to_hz), 1e-4);
  EXPECT_NEAR(m.f180_hz, w180 * to_hz, 1e-3 * w180 * to_hz);
  EXPECT_NEAR(m.gain_margin_db, -mag(w180), 0.02);
  EXPECT_TRUE(std::isnan(m.lower_gain_margin_db));
  EXPECT_TRUE(m.note.empty()) << m.note;
  ASSERT_EQ(m.crossovers_hz.size(), 1u);
  // Six times the gain: the loop is unstable, its phase margin negative and the gain margin gone.
  const LoopMargins u = BrokenLoopMargins(Analytic(6 * K, T, Td, false));
  EXPECT_LT(u.phase_margin_deg, 0);
  EXPECT_TRUE(std::isnan(u.gain_margin_db));
  // From the closed loop's response T = L / (1 + L).
  FrequencyResponseEstimate closed = L;
  for (auto& h : closed.h) h = h / (1.0 + h);
  const FrequencyResponseEstimate back = BrokenLoopFromClosedLoop(closed);
  for (std::size_t k = 0; k < L.h.size(); k += 97)
    EXPECT_LT(std::abs(back.h[k] - L.h[k]), 1e-9 * std::abs(L.h[k]));
  // Only a coherent band up to below the crossover: no crossover, and the reason.
  const LoopMargins cut = BrokenLoopMargins(Analytic(K, T, Td, false, 0.5 * wc * to_hz));
  EXPECT_TRUE(std::isnan(cut.crossover_hz));
  EXPECT_NE(cut.note.find("0 dB"), std::string::npos) << cut.note;
}

TEST(FrequencyResponse, TheClosedLoopEstimateRemovesTheFeedbackBias) {
  const double fs = 100, tau = 0.1, K = 2, kp = 1.5;
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g(0, 1);
  const std::size_t n = 60000;
  std::vector<double> r(n), u(n), ym(n);
  double rf = 0, x = 0;
  const double a = std::exp(-1 / (tau * fs));
  for (std::size_t k = 0; k < n; ++k) {
    rf = 0.9 * rf + 0.3 * g(rng);  // a low-passed reference
    r[k] = rf;
    const double meas = x + 1.0 * g(rng);  // the measurement the controller sees (and we record)
    u[k] = kp * (r[k] - meas);
    ym[k] = meas;
    x = a * x + K * (1 - a) * u[k];  // the plant, held input
  }
  WelchOptions o;
  o.window = 512;
  const FrequencyResponseEstimate h1 = WelchFrequencyResponse({{u, ym}}, fs, o);
  const FrequencyResponseEstimate closed =
      ClosedLoopResponse(WelchFrequencyResponse({{r, u}}, fs, o), WelchFrequencyResponse({{r, ym}}, fs, o));
  double mean_h1 = 0, mean_closed = 0;
  int checked = 0, within = 0;
  for (std::size_t k = 1; k < closed.freq_hz.size(); ++k) {
    const double f = closed.freq_hz[k];
    if (f > 5) break;  // where the reference moves
    const std::complex<double> z = std::exp(std::complex<double>(0, -2 * std::numbers::pi * f / fs));
    const std::complex<double> p = K * (1 - a) * z / (1.0 - a * z);  // the discrete plant, one sample late
    const double e1 = std::abs(h1.h[k] - p) / std::abs(p), ec = std::abs(closed.h[k] - p) / std::abs(p);
    mean_h1 += e1;
    mean_closed += ec;
    within += ec <= 3 * closed.random_error[k] + 0.02;  // the combined random error holds it
    ++checked;
  }
  ASSERT_GT(checked, 20);
  mean_h1 /= checked;
  mean_closed /= checked;
  EXPECT_LT(mean_closed, 0.05);  // the plant
  EXPECT_GT(mean_h1, 0.2);       // the open-loop estimate is biased
  EXPECT_GE(within, 0.95 * checked);
  for (std::size_t k = 1; k < 20; ++k) EXPECT_LE(closed.coherence[k], 1.0);
}

// Two correlated inputs (x2 follows x1 in part, as a pilot's two sticks do): y = H1 x1 + H2 x2 + n
// with H1 a one-sample-late first-order lag and H2 = -0.5 two samples late. The single-input
// estimate of x1 -> y takes in x2's correlated part; the conditioned responses give each, the
// multiple coherence the share the inputs explain (1 - Gnn / Gyy).
TEST(FrequencyResponse, TwoCorrelatedInputsConditionedApart) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> g(0, 1);
  const std::size_t n = 200000;
  const double a = 0.8, noise = 0.3;
  std::vector<double> x1(n), x2(n), y(n);
  double lag = 0;
  for (std::size_t k = 0; k < n; ++k) {
    x1[k] = g(rng);
    x2[k] = 0.7 * x1[k] + 0.5 * g(rng);
  }
  double ysig2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double part1 = lag, part2 = k >= 2 ? -0.5 * x2[k - 2] : 0.0;
    y[k] = part1 + part2 + noise * g(rng);
    lag = a * lag + (1 - a) * x1[k];
    ysig2 += (part1 + part2) * (part1 + part2);
  }
  WelchOptions o;
  o.window = 256;
  const TwoInputResponse m = WelchTwoInputResponse({{x1, x2, y}}, 100, o);
  const FrequencyResponseEstimate single = WelchFrequencyResponse({{x1, y}}, 100, o);
  double e1 = 0, e2 = 0, es = 0;
  int bins = 0, within = 0;
  for (std::size_t k = 1; k < m.freq_hz.size(); ++k) {
    const std::complex<double> z =
        std::exp(std::complex<double>(0, -2 * std::numbers::pi * m.freq_hz[k] / 100));
    const std::complex<double> h1 = (1 - a) * z / (1.0 - a * z), h2 = -0.5 * z * z;
    const double r1 = std::abs(m.h[0][k] - h1) / std::abs(h1);
    e1 += r1;
    within += r1 <= 3 * m.random_error[0][k] + 0.02;  // its own random error holds it
    e2 += std::abs(m.h[1][k] - h2) / std::abs(h2);
    es += std::abs(single.h[k] - h1) / std::abs(h1);
    EXPECT_NEAR(m.input_coherence[k], 0.7 * 0.7 / (0.7 * 0.7 + 0.25), 0.05);
    ++bins;
  }
  EXPECT_LT(e1 / bins, 0.1);  // |H1| falls to 0.11 at Nyquist, under the noise: relative errors grow
  EXPECT_GE(within, 0.9 * bins);
  EXPECT_LT(e2 / bins, 0.05);
  EXPECT_GT(es / bins, 0.5);  // the single-input estimate is the other input's too
  // Noise power 0.09 against the signal's: the multiple coherence over the band.
  double mc = 0;
  for (std::size_t k = 1; k < m.freq_hz.size(); ++k) mc += m.multiple_coherence[k];
  mc /= static_cast<double>(m.freq_hz.size() - 1);
  const double sig = ysig2 / static_cast<double>(n);
  EXPECT_NEAR(mc, sig / (sig + noise * noise), 0.05);
  for (std::size_t k = 1; k < m.freq_hz.size(); ++k) {
    EXPECT_LE(m.partial_coherence[0][k], 1.0);
    EXPECT_GE(m.partial_coherence[1][k], 0.0);
  }
  // The composite of the same records: its windows (2 500 to 40 000 samples, 21 to 396
  // segments) average far fewer segments than the 256-sample estimate's 1 562, so each response
  // is held by its own random error (3 eps at 85 % of the log-spaced frequencies up to half the
  // Nyquist frequency: 89 % for the second input with this seed; neighbouring points share their
  // bins, so they are not independent trials), and the coherences by their theory.
  const TwoInputResponse c = CompositeTwoInputResponse({{x1, x2, y}}, 100, {});
  ASSERT_EQ(c.freq_hz.size(), 200u);
  double c1 = 0, c2 = 0, cin = 0;
  for (std::size_t k = 0; k < c.freq_hz.size(); ++k) {
    const std::complex<double> z =
        std::exp(std::complex<double>(0, -2 * std::numbers::pi * c.freq_hz[k] / 100));
    const std::complex<double> h1 = (1 - a) * z / (1.0 - a * z), h2 = -0.5 * z * z;
    c1 += std::abs(c.h[0][k] - h1) / std::abs(h1) <= 3 * c.random_error[0][k] + 0.02;
    c2 += std::abs(c.h[1][k] - h2) / std::abs(h2) <= 3 * c.random_error[1][k] + 0.02;
    // The lowest frequencies rest on the longest window alone (21 segments): a wider spread.
    EXPECT_NEAR(c.input_coherence[k], 0.7 * 0.7 / (0.7 * 0.7 + 0.25), 0.15);
    cin += c.input_coherence[k] / 200;
    // The output's share the inputs explain: S / (S + noise^2), S = |h1 + 0.7 h2|^2 + 0.25 |h2|^2.
    const double sig = std::norm(h1 + 0.7 * h2) + 0.25 * std::norm(h2);
    EXPECT_NEAR(c.multiple_coherence[k], sig / (sig + noise * noise), 0.15) << c.freq_hz[k];
  }
  EXPECT_NEAR(cin, 0.7 * 0.7 / (0.7 * 0.7 + 0.25), 0.03);
  EXPECT_GE(c1, 0.85 * 200);
  EXPECT_GE(c2, 0.85 * 200);
}

}  // namespace
}  // namespace crossid
