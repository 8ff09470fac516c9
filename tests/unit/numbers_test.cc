#include "common/numbers.h"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <tuple>

#include "common/suggest.h"

namespace crossid {
namespace {

TEST(Numbers, ParsesDecimalForms) {
  EXPECT_EQ(*ParseDouble("0"), 0.0);
  EXPECT_EQ(*ParseDouble("-1.5e-3"), -1.5e-3);
  EXPECT_EQ(*ParseDouble("+2.25"), 2.25);
  EXPECT_EQ(*ParseDouble("1E3"), 1000.0);
  EXPECT_EQ(*ParseDouble(".5"), 0.5);
  EXPECT_EQ(*ParseDouble("5."), 5.0);
}

TEST(Numbers, NanInAnyCaseIsMissing) {
  for (const char* s : {"nan", "NaN", "NAN", "nAn", "-nan"}) {
    auto v = ParseDouble(s);
    ASSERT_TRUE(v.has_value()) << s;
    EXPECT_TRUE(std::isnan(*v)) << s;
  }
}

TEST(Numbers, RejectsWhatIsNotOneNumber) {
  for (const char* s : {"", "+", "-", "abc", "1.0x", "1,5", "inf", "-inf", "infinity", "nan(1)", "++1", "+-1",
                        "0x10", " 1", "1 ", "1e", "1e999"}) {
    EXPECT_FALSE(ParseDouble(s).has_value()) << '"' << s << '"';
  }
}

TEST(Numbers, ShortestFormRoundTripsBitForBit) {
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<std::uint64_t> bits;
  int checked = 0;
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t b = bits(rng);
    double v;
    std::memcpy(&v, &b, sizeof v);
    if (!std::isfinite(v)) continue;
    const std::string s = FormatDouble(v);
    auto back = ParseDouble(s);
    ASSERT_TRUE(back.has_value()) << s;
    std::uint64_t b2;
    std::memcpy(&b2, &*back, sizeof b2);
    EXPECT_EQ(b, b2) << s;
    ++checked;
  }
  EXPECT_GT(checked, 19000);
  EXPECT_EQ(FormatDouble(0.1), "0.1");
  EXPECT_EQ(FormatDouble(3.8738), "3.8738");
  EXPECT_EQ(FormatDouble(1.0), "1");
  EXPECT_EQ(FormatDouble(std::nan("")), "nan");
  EXPECT_EQ(FormatDouble(-std::nan("")), "nan");
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The fast path must give exactly the double std::from_chars gives, or decline.
TEST(Numbers, SimpleDecimalFastPathAgreesWithFromChars) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_int_distribution<int> prec(1, 17), scale(-30, 30), fmtk(0, 2);
  int taken = 0;
  for (int i = 0; i < 200000; ++i) {
    char buf[96];
    const double x = g(rng) * std::pow(10.0, scale(rng));
    const char* f = fmtk(rng) == 0 ? "%.*g" : fmtk(rng) == 1 ? "%.*f" : "%.*e";
    std::snprintf(buf, sizeof buf, f, prec(rng), x);
    const std::size_t n = std::strlen(buf);
    double fast = 0, ref = 0, swar = 0;
    const bool ok = ParseSimpleDecimal(buf, buf + n, &fast);
    std::from_chars(buf, buf + n, ref);
    // The padded (SWAR) scanner, with digits after the end that it must not read as part
    // of the number, and with a field separator after it.
    std::memset(buf + n, '7', 20);
    const char* end_swar = ScanSimpleDecimalPadded(buf, buf + n, &swar);
    EXPECT_EQ(ok, end_swar == buf + n) << buf;
    if (ok) {
      ++taken;
      ASSERT_EQ(std::memcmp(&fast, &ref, sizeof fast), 0) << buf;
      ASSERT_EQ(std::memcmp(&swar, &ref, sizeof swar), 0) << buf;
    }
  }
  EXPECT_GT(taken, 50000);
  double v = 1;
  for (const char* s : {"", "-", ".", "1e", "1e+", "1x", "12345678901234567890", "9007199254740993", "1e23",
                        "1e-23", "+1", "nan"}) {
    EXPECT_FALSE(ParseSimpleDecimal(s, s + std::strlen(s), &v)) << s;
  }
  EXPECT_TRUE(ParseSimpleDecimal("-0", "-0" + 2, &v));
  EXPECT_TRUE(std::signbit(v));
}

TEST(Numbers, RelativeUncertaintyOfAZeroEstimateIsADash) {
  EXPECT_EQ(RelativeUncertaintyText(2.0, 0.1), "5.0 %");
  EXPECT_EQ(RelativeUncertaintyText(-4.0, 1.0), "25.0 %");
  EXPECT_EQ(RelativeUncertaintyText(0.0, 0.003), "-");  // not a 300-digit percentage
  EXPECT_EQ(RelativeUncertaintyText(1.0, std::nan("")), "-");
}

TEST(Numbers, SuggestedRangesSelectExactlyTheStretch) {
  // Samples every 0.02 s; the stretch 18.02 .. 130.00 s: the text's ends lie strictly between
  // each end sample and its outside neighbour.
  for (const auto& [first, last, step] : {std::tuple{18.02, 130.0, 0.02}, std::tuple{0.0005, 2.0, 0.0005},
                                          std::tuple{3.0, 3.5, 0.25}, std::tuple{1234.56789, 1300.0, 1e-4}}) {
    const std::string r = RangeTextInside(first, last, step);
    const auto colon = r.find(':');
    const double a = std::stod(r.substr(0, colon)), b = std::stod(r.substr(colon + 1));
    EXPECT_GT(a, first - step) << r;
    EXPECT_LT(a, first) << r;
    EXPECT_GT(b, last) << r;
    EXPECT_LT(b, last + step) << r;
  }
  EXPECT_EQ(RangeTextInside(18.02, 130.0, 0.02), "18.011:130.008");
}

// "Did you mean": the nearest name within a third of the word's length (1 to 3 edits, a swap of two
// neighbours one), case aside; nothing when none is near (issue 31).
TEST(Suggest, TheNearestNameOrNone) {
  const std::vector<std::string> commands = {"identify", "info", "import", "validate", "margins", "step"};
  EXPECT_EQ(NearestName("idnetify", commands), "identify");  // a swap
  EXPECT_EQ(NearestName("identfy", commands), "identify");   // a deletion
  EXPECT_EQ(NearestName("VALIDATE", commands), "validate");  // case
  EXPECT_EQ(NearestName("stpe", commands), "step");
  EXPECT_EQ(NearestName("inf", commands), "info");
  EXPECT_EQ(NearestName("simulate", commands), "");  // nothing near
  EXPECT_EQ(NearestName("", commands), "");
  EXPECT_EQ(NearestName("info", commands), "");  // itself is not a suggestion
  EXPECT_EQ(DidYouMean("--rnage", {"--range", "--json"}), " (did you mean --range?)");
  EXPECT_EQ(DidYouMean("--xyz", {"--range", "--json"}), "");
  EXPECT_EQ(NearestName(std::string(100, 'a'), {std::string(100, 'a') + "b"}), "");  // over 64: not compared
}

}  // namespace
}  // namespace crossid
