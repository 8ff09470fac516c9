// Number text in and out. Writing uses the shortest decimal form that reads back to the same
// double (so files round-trip bit for bit); reading uses std::from_chars (no locale, no
// allocation).
#pragma once

#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>

namespace crossid {

namespace detail {
inline constexpr double kExactPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                           1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                           1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
}  // namespace detail

/// Exact fast path for the plain decimals a logger prints ("-0.0123", "4.5e-3"): when the
/// digits form an integer m <= 2^53 and the decimal exponent e is within +-22, both m and
/// 10^|e| are exact doubles and one IEEE multiplication or division gives the correctly
/// rounded result (Clinger, 1990), the same double std::from_chars returns. Returns false,
/// leaving *out alone, for anything else; callers then use std::from_chars. It exists
/// because libstdc++ 12's from_chars costs about 30 ns a field, which alone would cap the
/// log reader near 300 MB/s (docs/performance.md).
/// Scans a simple decimal at `p` (see ParseSimpleDecimal) and returns the first byte after
/// it, or nullptr when the text there is not one it can read exactly. It stops at the first
/// byte that cannot continue the number; the caller checks that byte is a separator.
inline const char* ScanSimpleDecimal(const char* p, const char* end, double* out) {
  bool neg = false;
  if (p < end && *p == '-') {
    neg = true;
    ++p;
  }
  std::uint64_t m = 0;
  int digits = 0;
  int exp10 = 0;
  while (p < end && static_cast<unsigned>(*p - '0') < 10u) {
    m = m * 10 + static_cast<unsigned>(*p - '0');
    ++digits;
    ++p;
  }
  if (p < end && *p == '.') {
    ++p;
    const char* frac = p;
    while (p < end && static_cast<unsigned>(*p - '0') < 10u) {
      m = m * 10 + static_cast<unsigned>(*p - '0');
      ++p;
    }
    digits += static_cast<int>(p - frac);
    exp10 -= static_cast<int>(p - frac);
  }
  if (digits == 0 || digits > 19) return nullptr;  // no digits, or m may have wrapped
  if (p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    bool eneg = false;
    if (p < end && (*p == '-' || *p == '+')) {
      eneg = *p == '-';
      ++p;
    }
    const char* es = p;
    int e = 0;
    while (p < end && static_cast<unsigned>(*p - '0') < 10u && e < 10000) {
      e = e * 10 + (*p - '0');
      ++p;
    }
    if (p == es) return nullptr;
    exp10 += eneg ? -e : e;
  }
  if (m > (std::uint64_t{1} << 53) || exp10 < -22 || exp10 > 22) return nullptr;
  double v = static_cast<double>(m);
  v = exp10 < 0 ? v / detail::kExactPow10[-exp10] : v * detail::kExactPow10[exp10];
  *out = neg ? -v : v;
  return p;
}

namespace detail {
inline std::uint64_t Load8(const char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}
// Count of leading ASCII digits in the 8 bytes of v (first byte lowest, little-endian).
// For the lowest non-digit byte every byte below it is a digit, so no borrow or carry
// from the SWAR arithmetic reaches it: the first flagged byte is exact.
inline int LeadingDigits8(std::uint64_t v) {
  const std::uint64_t x = v - 0x3030303030303030ULL;  // high bit: byte < '0' (or >= 0xb0)
  const std::uint64_t y = v + 0x4646464646464646ULL;  // high bit: byte > '9'
  const std::uint64_t m = (x | y) & 0x8080808080808080ULL;
  return m ? __builtin_ctzll(m) >> 3 : 8;
}
// Value of 8 ASCII digits, the first in the lowest byte (zero bytes count as leading 0s).
inline std::uint64_t Parse8Digits(std::uint64_t v) {
  v = ((v & 0x0F0F0F0F0F0F0F0FULL) * 2561) >> 8;
  v = ((v & 0x00FF00FF00FF00FFULL) * 6553601) >> 16;
  return ((v & 0x0000FFFF0000FFFFULL) * 42949672960001ULL) >> 32;
}
inline constexpr std::uint64_t kPow10Int[9] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000, 100000000};
// Appends the run of digits at p (up to end) to m, eight at a time and without a branch per
// digit; returns the count.
inline int ScanDigitRun(const char*& p, const char* end, std::uint64_t& m) {
  int count = 0;
  for (;;) {
    const std::uint64_t v = Load8(p);
    int n = LeadingDigits8(v);
    if (n > end - p) n = static_cast<int>(end - p);
    if (n == 0) return count;
    m = m * kPow10Int[n] + Parse8Digits(v << (8 * (8 - n)));
    p += n;
    count += n;
    if (n < 8) return count;
  }
}
}  // namespace detail

/// ScanSimpleDecimal for text that is followed by at least 8 readable bytes (a padded
/// buffer): the same result, with the digits read eight at a time (SWAR), so the cost no
/// longer depends on mispredicted per-digit loop exits.
inline const char* ScanSimpleDecimalPadded(const char* p, const char* end, double* out) {
  // Branch-free sign: in flight data it is a coin toss, and a mispredicted branch costs more
  // than the rest of the field.
  const bool neg = (p < end) & (*p == '-');
  p += neg;
  std::uint64_t m = 0;
  int digits = detail::ScanDigitRun(p, end, m);
  int exp10 = 0;
  if (p < end && *p == '.') {
    ++p;
    const int frac = detail::ScanDigitRun(p, end, m);
    digits += frac;
    exp10 -= frac;
  }
  if (digits == 0 || digits > 19) return nullptr;
  if (p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    bool eneg = false;
    if (p < end && (*p == '-' || *p == '+')) {
      eneg = *p == '-';
      ++p;
    }
    const char* es = p;
    int e = 0;
    while (p < end && static_cast<unsigned>(*p - '0') < 10u && e < 10000) {
      e = e * 10 + (*p - '0');
      ++p;
    }
    if (p == es) return nullptr;
    exp10 += eneg ? -e : e;
  }
  if (m > (std::uint64_t{1} << 53) || exp10 < -22 || exp10 > 22) return nullptr;
  double v = static_cast<double>(m);
  v = exp10 < 0 ? v / detail::kExactPow10[-exp10] : v * detail::kExactPow10[exp10];
  std::uint64_t bits;
  std::memcpy(&bits, &v, 8);
  bits |= static_cast<std::uint64_t>(neg) << 63;
  std::memcpy(out, &bits, 8);
  return p;
}

inline bool ParseSimpleDecimal(const char* p, const char* end, double* out) {
  double v = 0;  // (set by ScanSimpleDecimal whenever it returns `end`)
  if (ScanSimpleDecimal(p, end, &v) != end) return false;
  *out = v;
  return true;
}

/// Shortest round-trip decimal text of `v`; NaN is "nan", infinities "inf" / "-inf".
std::string FormatDouble(double v);

/// "T0:T1" for a --range that selects exactly the samples first .. last of a grid with spacing
/// `step`: each end sits between its sample and the neighbour outside (about a twentieth to a
/// half step away), with the fewest decimals that allow it, so a rounded printout never
/// takes in the sample beyond nor drops the end sample.
std::string RangeTextInside(double first, double last, double step);

/// A standard deviation relative to its estimate, "12.3 %", or "-" when there is none (the
/// estimate is 0, or either is not finite).
std::string RelativeUncertaintyText(double value, double std_dev);

/// Appends FormatDouble(v) to `out` without a temporary string.
void AppendDouble(std::string& out, double v);

/// Appends v as Python's repr and numpy's str print a float: the shortest digits that read back
/// to v in its own precision, ".0" on a whole number, "nan", "inf", "-inf" (what pyulog's and
/// DFReader's CSVs hold).
void AppendShortestFloat(std::string& out, double v);
void AppendShortestFloat(std::string& out, float v);

/// Parses the whole of `text` as a decimal number (an optional leading '+' or '-', digits,
/// '.', exponent; "nan" in any case). Returns nullopt when `text` is not exactly one number.
/// Infinities are rejected: no crossid file stores them.
std::optional<double> ParseDouble(std::string_view text);

}  // namespace crossid
