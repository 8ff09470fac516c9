// The interactive report's pieces: the min/max envelope against brute force, the levels a page
// ships, the low-coherence spans and the figures' phase, and the page itself (its JSON parsed
// back, the data decoded to the numbers given, tables with units, nothing that ends its script).
#include <gtest/gtest.h>

#include <boost/archive/iterators/binary_from_base64.hpp>
#include <boost/archive/iterators/transform_width.hpp>
#include <cmath>
#include <complex>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <stdexcept>

#include "common/run_info.h"
#include "report/envelope.h"
#include "report/page.h"
#include "report/report.h"

namespace crossid {
namespace {

std::vector<unsigned char> FromBase64(std::string s) {
  using namespace boost::archive::iterators;
  using It = transform_width<binary_from_base64<std::string::const_iterator>, 8, 6>;
  std::size_t pad = 0;
  while (!s.empty() && s.back() == '=') {
    s.back() = 'A';
    ++pad;
  }
  std::vector<unsigned char> out(It(s.cbegin()), It(s.cend()));
  out.resize(out.size() - pad);
  return out;
}

template <typename T>
std::vector<double> Decode(const std::string& b64) {
  const std::vector<unsigned char> bytes = FromBase64(b64);
  std::vector<double> v(bytes.size() / sizeof(T));
  for (std::size_t k = 0; k < v.size(); ++k) {
    T x;
    std::memcpy(&x, bytes.data() + k * sizeof(T), sizeof(T));
    v[k] = x;
  }
  return v;
}

TEST(Envelope, KeepsEveryColumnsExtremesInTheirOrder) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 1);
  const std::size_t samples = 100003, columns = 1000;
  std::vector<double> x(samples), y(samples), z(samples);
  for (std::size_t k = 0; k < samples; ++k) {
    x[k] = 0.0005 * static_cast<double>(k);
    y[k] = n(rng);
    z[k] = std::sin(0.001 * static_cast<double>(k));
  }
  y[54321] = 40;  // a spike
  const EnvelopeTable e = MinMaxEnvelope(x, {y, z}, columns);
  ASSERT_TRUE(e.decimated);
  ASSERT_EQ(e.x.size(), 2 * columns);
  ASSERT_EQ(e.y.size(), 2u);
  for (std::size_t c = 0; c < columns; ++c) {
    const std::size_t a = c * samples / columns, b = (c + 1) * samples / columns;
    EXPECT_EQ(e.x[2 * c], x[a]);
    EXPECT_EQ(e.x[2 * c + 1], x[b - 1]);
    for (int s = 0; s < 2; ++s) {
      const std::vector<double>& v = s == 0 ? y : z;
      const auto lo = std::min_element(v.begin() + a, v.begin() + b),
                 hi = std::max_element(v.begin() + a, v.begin() + b);
      const double first = lo < hi ? *lo : *hi, second = lo < hi ? *hi : *lo;
      EXPECT_EQ(e.y[s][2 * c], first) << c;
      EXPECT_EQ(e.y[s][2 * c + 1], second) << c;
    }
  }
  EXPECT_EQ(*std::max_element(e.y[0].begin(), e.y[0].end()), 40);
  EXPECT_EQ(*std::min_element(e.y[0].begin(), e.y[0].end()), *std::min_element(y.begin(), y.end()));
}

TEST(Envelope, SkipsNonFiniteSamplesAndGivesAGapForABucketOfThem) {
  std::vector<double> x(40), y(40, 1.0);
  for (std::size_t k = 0; k < 40; ++k) x[k] = static_cast<double>(k);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 0; k < 10; ++k) y[k] = nan;  // bucket 0 of 4: only NaN
  y[12] = std::numeric_limits<double>::infinity();  // skipped in bucket 1
  y[13] = -3;
  const EnvelopeTable e = MinMaxEnvelope(x, {y}, 4);
  ASSERT_EQ(e.y[0].size(), 8u);
  EXPECT_TRUE(std::isnan(e.y[0][0]) && std::isnan(e.y[0][1]));
  EXPECT_EQ(e.y[0][2], 1);  // bucket 1's largest (sample 10) comes before its smallest (13)
  EXPECT_EQ(e.y[0][3], -3);
}

TEST(Envelope, FewSamplesAreShippedAsTheyAreAndALengthMismatchThrows) {
  const std::vector<double> x{0, 1, 2, 3, 4}, y{5, 4, 3, 2, 1}, shorter{1, 2};
  const EnvelopeTable e = MinMaxEnvelope(x, {y}, 3);
  EXPECT_FALSE(e.decimated);
  EXPECT_EQ(e.x, x);
  EXPECT_EQ(e.y[0], y);
  EXPECT_THROW(MinMaxEnvelope(x, {shorter}, 3), std::invalid_argument);
}

TEST(Envelope, ALongLogShipsThreeLevelsAndAShortOneItsSamples) {
  std::vector<double> x(1200000), y(1200000);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = static_cast<double>(k) / 2000, y[k] = std::sin(x[k]);
  const std::vector<EnvelopeTable> levels = EnvelopeLevels(x, {y});
  ASSERT_EQ(levels.size(), 3u);
  EXPECT_EQ(levels[0].x.size(), 4096u);
  EXPECT_EQ(levels[1].x.size(), 16384u);
  EXPECT_EQ(levels[2].x.size(), 65536u);
  x.resize(20000);
  y.resize(20000);
  const std::vector<EnvelopeTable> few = EnvelopeLevels(x, {y});
  ASSERT_EQ(few.size(), 3u);  // 2,048 and 8,192 columns, then the 20,000 samples
  EXPECT_TRUE(few[1].decimated);
  EXPECT_FALSE(few[2].decimated);
  EXPECT_EQ(few[2].x.size(), 20000u);
  // 60,000 samples: three envelopes, then the samples themselves (at most 65,536).
  x.assign(60000, 0);
  y.assign(60000, 0);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = static_cast<double>(k);
  EXPECT_EQ(EnvelopeLevels(x, {y}).size(), 3u);  // 2,048, 8,192 columns; 60,000 <= 2 x 32,768
}

TEST(Report, LowCoherenceSpansReachHalfwayToTheNeighbours) {
  const std::vector<double> f{1, 2, 4, 8, 16, 32}, coh{0.9, 0.5, 0.4, 0.9, 0.2, 0.1};
  const std::vector<XSpan> s = LowCoherenceSpans(f, coh, 0.6);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_NEAR(s[0].lo, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(s[0].hi, std::sqrt(32.0), 1e-12);
  EXPECT_NEAR(s[1].lo, std::sqrt(128.0), 1e-12);
  EXPECT_EQ(s[1].hi, 32);
  EXPECT_TRUE(LowCoherenceSpans(f, std::vector<double>(6, 0.8), 0.6).empty());
}

TEST(Report, PhaseIsUnwrappedThroughCoherentPointsOnly) {
  // A 20 ms delay, coherent to 10 Hz, then noise of random phase where the coherence is 0.1.
  FrequencyResponseEstimate r;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ph(-std::numbers::pi, std::numbers::pi);
  for (int k = 1; k <= 200; ++k) {
    const double f = 0.1 * k;
    r.freq_hz.push_back(f);
    const bool coherent = f <= 10;
    r.h.push_back(std::polar(1.0, coherent ? -2 * std::numbers::pi * f * 0.02 : ph(rng)));
    r.coherence.push_back(coherent ? 0.95 : 0.1);
  }
  const std::vector<double> p = PhaseForFigure(r, 0.6);
  for (std::size_t k = 0; k < 100; ++k) EXPECT_NEAR(p[k], -360 * r.freq_hz[k] * 0.02, 1e-9) << k;
  // Past 10 Hz each point is within half a turn of the last coherent one (-72 deg): the noise does
  // not walk the curve down by turns.
  for (std::size_t k = 100; k < 200; ++k) EXPECT_LE(std::abs(p[k] + 72), 180 + 1e-9) << k;
}

TEST(ReportPage, CarriesItsFiguresDataTablesWithUnitsAndWhatMadeIt) {
  SetCommandLine("crossid", {"validate", "-p", "my quad.yaml"});
  ReportPage page("Validation of q.yaml");
  page.Section("Verdict");
  page.Table({{{"model", "", true}, {"fit", "%"}}, {{"gyro", "93.2"}}});
  page.Subsection("In time");
  Figure f;
  f.name = "m1_fit";
  f.title = "a title with </script> and <!-- in it";
  f.xlabel = "time (s)";
  f.link = "time:a.log";
  std::vector<double> t(300000), y(300000);
  for (std::size_t k = 0; k < t.size(); ++k) t[k] = 0.0005 * static_cast<double>(k), y[k] = std::cos(t[k]);
  f.panels.push_back({"p (rad/s)", {{"measured", t, y, {}, "lines", 5, 1}}, {1.0}, false});
  f.spans.push_back({1, 2, XSpan::kFitted});
  page.Plot(f);
  EXPECT_EQ(page.figures(), 1);
  const std::string html = page.Render();
  EXPECT_NE(html.find("<th class=\"l\">model</th><th>fit (%)</th>"), std::string::npos);
  EXPECT_NE(html.find("<li class=\"h2\"><a href=\"#s1\">Verdict</a></li>"), std::string::npos);
  EXPECT_NE(html.find("<li class=\"h3\"><a href=\"#s2\">In time</a></li>"), std::string::npos);
  EXPECT_NE(html.find("command: <code>crossid validate -p 'my quad.yaml'</code>"), std::string::npos)
      << html.substr(html.find("command:"), 120);
  EXPECT_NE(html.find("crossid " + Version()), std::string::npos);
  // Only the page's own script elements end: the title's "</script>" is escaped in the JSON.
  std::size_t ends = 0;
  for (std::size_t p = html.find("</script>"); p != std::string::npos; p = html.find("</script>", p + 1))
    ++ends;
  EXPECT_EQ(ends, 3u);
  const std::string open = "<script type=\"application/json\" id=\"crossid-figures\">";
  const std::size_t a = html.find(open) + open.size(), b = html.find("</script>", a);
  const nlohmann::json figs = nlohmann::json::parse(html.substr(a, b - a));
  ASSERT_EQ(figs.size(), 1u);
  EXPECT_EQ(figs[0]["title"], f.title);
  EXPECT_EQ(figs[0]["link"], "time:a.log");
  ASSERT_EQ(figs[0]["tables"].size(), 1u);
  const nlohmann::json& levels = figs[0]["tables"][0]["levels"];
  ASSERT_EQ(levels.size(), 3u);  // 300,000 samples: 2,048, 8,192 and 32,768 columns
  const std::vector<double> x0 = Decode<double>(levels[0]["x"]), y0 = Decode<float>(levels[0]["y"][0]);
  const EnvelopeTable e = MinMaxEnvelope(t, {y}, 2048);
  ASSERT_EQ(x0.size(), e.x.size());
  for (std::size_t k = 0; k < x0.size(); ++k) {
    EXPECT_EQ(x0[k], e.x[k]);
    EXPECT_EQ(y0[k], static_cast<float>(e.y[0][k]));
  }
  EXPECT_EQ(figs[0]["panels"][0]["hlines"][0], 1.0);
  EXPECT_EQ(figs[0]["spans"][0][2], 1);
}

TEST(ReportPage, SharesOneTableBetweenSeriesOfTheSameXAndJoinsOthers) {
  ReportPage page("p");
  Figure f;
  f.name = "bode";
  const std::vector<double> a{1, 2, 3}, b{1.5, 2.5};
  f.panels.push_back(
      {"m", {{"one", a, {1, 2, 3}, {}, "lines", 1, 1}, {"two", a, {3, 2, 1}, {}, "lines", 2, 1}}, {}, false});
  f.panels.push_back({"p", {{"three", b, {0, 0}, {1, 1}, "lines", 3, 1}}, {}, false});
  page.Plot(f);
  const std::string html = page.Render();
  const std::string open = "id=\"crossid-figures\">";
  const std::size_t s = html.find(open) + open.size();
  const nlohmann::json figs = nlohmann::json::parse(html.substr(s, html.find("</script>", s) - s));
  ASSERT_EQ(figs[0]["tables"].size(), 2u);
  EXPECT_EQ(figs[0]["panels"][0]["series"][1]["t"], 0);
  EXPECT_EQ(figs[0]["panels"][0]["series"][1]["c"], 1);
  EXPECT_EQ(figs[0]["panels"][1]["series"][0]["t"], 1);
  EXPECT_EQ(figs[0]["panels"][1]["series"][0]["hi"], 1);  // the band's top, the table's second column
}

}  // namespace
}  // namespace crossid
