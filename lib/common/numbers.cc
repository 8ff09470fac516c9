#include "common/numbers.h"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <iterator>

namespace crossid {

std::string FormatDouble(double v) {
  std::string s;
  AppendDouble(s, v);
  return s;
}

void AppendDouble(std::string& out, double v) {
  if (std::isnan(v)) {
    out += "nan";
    return;
  }
  fmt::format_to(std::back_inserter(out), "{}", v);  // shortest round-trip (Dragonbox)
}

namespace {
template <typename F>
void AppendShortest(std::string& out, F v) {
  const std::size_t at = out.size();
  fmt::format_to(std::back_inserter(out), "{}", v);
  if (out.find_first_of(".en", at) == std::string::npos) out += ".0";  // "nan" and "inf" hold an n
}
}  // namespace

void AppendShortestFloat(std::string& out, double v) { AppendShortest(out, v); }
void AppendShortestFloat(std::string& out, float v) { AppendShortest(out, v); }

std::optional<double> ParseDouble(std::string_view text) {
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (first != last && *first == '+') {
    ++first;
    if (first != last && (*first == '-' || *first == '+')) return std::nullopt;
  }
  if (first == last) return std::nullopt;
  double v = 0.0;
  if (ParseSimpleDecimal(first, last, &v)) return v;
  const std::from_chars_result res = std::from_chars(first, last, v);
  if (res.ptr != last || res.ec != std::errc()) return std::nullopt;  // out of range included
  if (std::isinf(v)) return std::nullopt;
  if (std::isnan(v)) {
    // from_chars also takes "nan(chars)"; only a plain nan marks a missing value.
    if (last - first != 3 && !(last - first == 4 && (*first == '-'))) return std::nullopt;
    return std::nan("");
  }
  return v;
}

std::string RelativeUncertaintyText(double value, double std_dev) {
  if (value == 0 || !std::isfinite(value) || !std::isfinite(std_dev)) return "-";
  return fmt::format("{:.1f} %", 100 * std_dev / std::abs(value));
}

std::string RangeTextInside(double first, double last, double step) {
  const double lo0 = first - 0.45 * step, hi0 = first - 0.05 * step;
  const double lo1 = last + 0.05 * step, hi1 = last + 0.45 * step;
  for (int d = 0; d <= 15; ++d) {
    const double scale = std::pow(10.0, d);
    const double a = std::ceil(lo0 * scale) / scale, b = std::floor(hi1 * scale) / scale;
    if (a <= hi0 && b >= lo1) return fmt::format("{:.{}f}:{:.{}f}", a, d, b, d);
  }
  return FormatDouble(first) + ":" + FormatDouble(last);
}

}  // namespace crossid
