#include "preprocess/filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "common/error.h"
#include "preprocess/signal.h"
#include "test_util.h"

namespace crossid {
namespace {

// tests/fixtures/scipy_reference.txt, written by scripts/make-filter-fixtures.py with SciPy.
const std::map<std::string, std::vector<double>>& Reference() {
  static const auto ref =
      test::LoadFixture(std::string(CROSSID_SOURCE_DIR) + "/tests/fixtures/scipy_reference.txt");
  return ref;
}

std::vector<double> TestSignal() {
  std::vector<double> x(600);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double k = static_cast<double>(i);
    x[i] = std::sin(0.05 * k) + 0.3 * std::sin(1.7 * k) + 0.1 * std::cos(3.1 * k) + 0.002 * k;
  }
  return x;
}

void ExpectClose(const std::vector<double>& got, const std::vector<double>& want, double tol,
                 const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_NEAR(got[i], want[i], tol * std::max(1.0, std::abs(want[i]))) << what << " [" << i << "]";
  }
}

struct Design {
  int order;
  double fc, fs;
  std::string tag;
};
const Design kDesigns[] = {{1, 5, 50, "1_5_50"},  {2, 5, 50, "2_5_50"},     {4, 5, 50, "4_5_50"},
                           {4, 2, 50, "4_2_50"},  {6, 10, 100, "6_10_100"}, {8, 3, 50, "8_3_50"},
                           {3, 20, 50, "3_20_50"}};

TEST(Butterworth, CoefficientsMatchScipy) {
  const auto& ref = Reference();
  ASSERT_FALSE(ref.empty()) << "fixture missing";
  for (const auto& d : kDesigns) {
    const FilterCoefficients f = ButterworthLowPass(d.order, d.fc, d.fs);
    ExpectClose(f.b, ref.at("b_" + d.tag), 1e-12, "b " + d.tag);
    ExpectClose(f.a, ref.at("a_" + d.tag), 1e-12, "a " + d.tag);
    ExpectClose(LFilterZi(f), ref.at("zi_" + d.tag), 1e-10, "zi " + d.tag);
  }
}

TEST(Butterworth, FirstOrderByHand) {
  // Bilinear first order: b = [g, g], a = [1, (w - 1)/(w + 1)] with g = w / (1 + w), w = tan(pi fc / fs).
  const double w = std::tan(std::numbers::pi * 5.0 / 50.0);
  const FilterCoefficients f = ButterworthLowPass(1, 5.0, 50.0);
  EXPECT_NEAR(f.b[0], w / (1 + w), 1e-15);
  EXPECT_NEAR(f.b[1], w / (1 + w), 1e-15);
  EXPECT_NEAR(f.a[1], (w - 1) / (w + 1), 1e-15);
}

TEST(Butterworth, DcGainOneAndMinus3dbAtCutoff) {
  for (const auto& d : kDesigns) {
    const FilterCoefficients f = ButterworthLowPass(d.order, d.fc, d.fs);
    EXPECT_NEAR(FilterGain(f, 0.0, d.fs), 1.0, 1e-9) << d.tag;
    EXPECT_NEAR(FilterGain(f, d.fc, d.fs), std::sqrt(0.5), 1e-9) << d.tag;
    EXPECT_LT(FilterGain(f, d.fs / 2 * 0.999, d.fs), 1e-2) << d.tag;
  }
}

TEST(Butterworth, RefusesNonsense) {
  EXPECT_THROW(ButterworthLowPass(0, 5, 50), Error);
  EXPECT_THROW(ButterworthLowPass(21, 5, 50), Error);
  EXPECT_THROW(ButterworthLowPass(4, 25, 50), Error);
  EXPECT_THROW(ButterworthLowPass(4, 0, 50), Error);
  EXPECT_THROW(ButterworthLowPass(4, 5, -1), Error);
}

TEST(FiltFilt, MatchesScipyToFloatingPoint) {
  const auto& ref = Reference();
  const std::vector<double> x = TestSignal();
  ExpectClose(x, ref.at("x"), 1e-14, "test signal");
  for (const auto& d : kDesigns) {
    const FilterCoefficients f = ButterworthLowPass(d.order, d.fc, d.fs);
    const std::vector<double> y = FiltFilt(f, x);
    // Everywhere, including the ends: same padding, same initial conditions.
    ExpectClose(y, ref.at("filtfilt_" + d.tag), d.order >= 8 ? 1e-8 : 1e-10, "filtfilt " + d.tag);
  }
}

TEST(FiltFilt, SlowSinePassesFastSineIsRemovedNoLag) {
  const double fs = 50;
  const FilterCoefficients f = ButterworthLowPass(4, 5.0, fs);
  std::vector<double> slow(2000), fast(2000), chirp(2000);
  for (std::size_t i = 0; i < slow.size(); ++i) {
    const double t = static_cast<double>(i) / fs;
    slow[i] = std::sin(2 * std::numbers::pi * 0.3 * t);
    fast[i] = std::sin(2 * std::numbers::pi * 20.0 * t);
    chirp[i] = std::sin(2 * std::numbers::pi * (0.1 + 0.5 * 0.05 * t) * t);  // 0.1 -> 2.1 Hz
  }
  const auto ys = FiltFilt(f, slow), yf = FiltFilt(f, fast), yc = FiltFilt(f, chirp);
  double es = 0, ef = 0, ec = 0;
  for (std::size_t i = 100; i < 1900; ++i) {
    es = std::max(es, std::abs(ys[i] - slow[i]));
    ef = std::max(ef, std::abs(yf[i]));
    ec = std::max(ec, std::abs(yc[i] - chirp[i]));
  }
  EXPECT_LT(es, 1e-6);  // unchanged far below the cut-off
  EXPECT_LT(ef, 1e-4);  // removed far above it
  EXPECT_LT(ec, 2e-3);  // a chirp in the pass band comes out in place: zero phase, no lag
  // The cross-correlation of chirp and filtered chirp peaks at lag 0.
  double best = -1;
  int best_lag = 99;
  for (int lag = -5; lag <= 5; ++lag) {
    double c = 0;
    for (int i = 100; i < 1900; ++i)
      c += chirp[static_cast<std::size_t>(i)] * yc[static_cast<std::size_t>(i + lag)];
    if (c > best) {
      best = c;
      best_lag = lag;
    }
  }
  EXPECT_EQ(best_lag, 0);
}

TEST(FiltFilt, ConstantStaysConstantAndRefusesShortOrNan) {
  const FilterCoefficients f = ButterworthLowPass(4, 5.0, 50);
  const std::vector<double> c(100, 3.25);
  for (double v : FiltFilt(f, c)) EXPECT_NEAR(v, 3.25, 1e-12);
  EXPECT_THROW(FiltFilt(f, std::vector<double>(15, 1.0)), Error);
  std::vector<double> n(100, 1.0);
  n[50] = std::nan("");
  EXPECT_THROW(FiltFilt(f, n), Error);
}

TEST(Detrend, LinearMatchesScipyAndRemovesExactLines) {
  const auto& ref = Reference();
  const std::vector<double> x = TestSignal();
  std::vector<double> t(x.size());
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = 0.02 * static_cast<double>(i);
  ExpectClose(DetrendLinear(t, x), ref.at("detrend_linear"), 1e-11, "detrend");
  std::vector<double> line(50);
  for (std::size_t i = 0; i < line.size(); ++i) line[i] = 2.5 - 0.75 * t[i];
  for (double v : DetrendLinear(std::vector<double>(t.begin(), t.begin() + 50), line))
    EXPECT_NEAR(v, 0.0, 1e-13);
  for (double v : DetrendMean(std::vector<double>(10, -4.0))) EXPECT_EQ(v, 0.0);
  EXPECT_EQ(ParseDetrendKind("trim"), DetrendKind::kTrim);
  EXPECT_THROW(ParseDetrendKind("quadratic"), Error);
}

TEST(Welch, MatchesScipy) {
  const auto& ref = Reference();
  const Spectrum s = WelchSpectrum(TestSignal(), 50.0);
  ExpectClose(s.freq_hz, ref.at("welch_f"), 1e-12, "welch f");
  ExpectClose(s.psd, ref.at("welch_p"), 1e-9, "welch psd");
}

TEST(Welch, BandOfASineAndParseval) {
  std::vector<double> x(5000);
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = 2.0 * std::sin(2 * std::numbers::pi * 3.0 * static_cast<double>(i) / 50.0);
  const Spectrum s = WelchSpectrum(x, 50.0, 500);
  EXPECT_NEAR(s.peak_hz, 3.0, 0.1);
  EXPECT_NEAR(s.total_power, 2.0, 0.05);  // variance of a sine of amplitude 2
  EXPECT_GT(s.band_lo_hz, 2.5);
  EXPECT_LT(s.band_hi_hz, 3.5);
}

TEST(Interpolate, LinearAndPrevious) {
  const std::vector<double> t{0, 1, 2}, x{0, 10, 30};
  const std::vector<double> q{0, 0.5, 1.5, 2};
  EXPECT_EQ(InterpolateLinear(t, x, q), (std::vector<double>{0, 5, 20, 30}));
  EXPECT_EQ(InterpolatePrevious(t, x, q), (std::vector<double>{0, 0, 10, 30}));
}

}  // namespace
}  // namespace crossid
