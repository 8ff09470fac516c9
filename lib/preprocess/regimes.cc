#include "preprocess/regimes.h"

#include <algorithm>
#include <cmath>

namespace crossid {
namespace {

using Kind = IrregularStretch::Kind;

// Runs of samples where `hit` holds, at least `min_run` long, those closer than `join` samples
// joined.
template <typename Hit>
std::vector<std::pair<std::size_t, std::size_t>> Runs(std::size_t n, Hit hit, std::size_t min_run,
                                                      std::size_t join) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t k = 0; k < n;) {
    if (!hit(k)) {
      ++k;
      continue;
    }
    std::size_t e = k;
    while (e < n && hit(e)) ++e;
    if (e - k >= min_run) {
      if (!out.empty() && k - out.back().second <= join) {
        out.back().second = e;
      } else {
        out.emplace_back(k, e);
      }
    }
    k = e;
  }
  return out;
}

void FullScale(const RegimeSignals& s, std::vector<IrregularStretch>* out) {
  if (!(s.rate_full_scale > 0) || s.rates.empty()) return;
  const std::size_t n = s.rates.front().size();
  const double bar = 0.9 * s.rate_full_scale;
  const auto before = static_cast<std::size_t>(std::lround(0.25 / s.h));
  const auto after = static_cast<std::size_t>(std::lround(0.5 / s.h));
  const auto to_end = static_cast<std::size_t>(std::lround(1.0 / s.h));
  const auto hit = [&](std::size_t k) {
    for (const auto& r : s.rates)
      if (std::abs(r[k]) >= bar) return true;
    return false;
  };
  for (auto [b, e] : Runs(n, hit, 1, before + after)) {
    IrregularStretch st{Kind::kFullScale, b > before ? b - before : 0, std::min(n, e + after), {}, 0};
    if (n - st.end <= to_end) st.end = n;
    for (std::size_t i = 0; i < s.rates.size(); ++i) {
      for (std::size_t k = b; k < e; ++k) {
        const double v = std::abs(s.rates[i][k]);
        if (v <= st.peak) continue;
        st.peak = v;
        st.channel = i < s.rate_names.size() ? s.rate_names[i] : "rate";
      }
    }
    out->push_back(st);
  }
}

void MotorLimits(const RegimeSignals& s, std::vector<IrregularStretch>* out) {
  if (s.motors.empty()) return;
  const std::size_t n = s.motors.front().size();
  const auto join = static_cast<std::size_t>(std::lround(0.1 / s.h));
  const auto at_top = [&](std::size_t k) {
    for (const auto& m : s.motors)
      if (m[k] >= 0.98) return true;
    return false;
  };
  for (auto [b, e] : Runs(n, at_top, 3, join)) {
    IrregularStretch st{Kind::kMotorLimit, b, e, {}, 0};
    double most = -1;
    for (std::size_t i = 0; i < s.motors.size(); ++i) {
      std::size_t c = 0;
      for (std::size_t k = b; k < e; ++k) c += s.motors[i][k] >= 0.98 ? 1 : 0;
      if (static_cast<double>(c) > most) {
        most = static_cast<double>(c);
        st.channel = i < s.motor_names.size() ? s.motor_names[i] : std::string("motor");
      }
      for (std::size_t k = b; k < e; ++k) st.peak = std::max(st.peak, s.motors[i][k]);
    }
    out->push_back(st);
  }
}

void Idle(const RegimeSignals& s, std::vector<IrregularStretch>* out) {
  if (s.input.empty()) return;
  const std::span<const double> u = s.input;
  const std::size_t n = u.size();
  const auto w = static_cast<std::size_t>(std::lround(1.0 / s.h));
  const auto min_len = static_cast<std::size_t>(std::lround(2.0 / s.h));
  if (n < std::max<std::size_t>(w, 2) || w < 4) return;
  double mean = 0, whole = 0;
  for (double v : u) mean += v / static_cast<double>(n);
  for (double v : u) whole += (v - mean) * (v - mean) / static_cast<double>(n);
  if (!(whole > 0)) return;         // an input still throughout is refused as unexcited before any of this
  const double bar = 1e-4 * whole;  // (1 % of the record's std)^2
  // The window [k, k + w) slides one sample a step, its sums of the centred input and its square
  // kept (added at the front, taken off at the back); a sample is still when a still window covers
  // it, i.e. when the last still window to begin at or before it has not ended.
  double s1 = 0, s2 = 0;
  for (std::size_t k = 0; k < w; ++k) {
    const double c = u[k] - mean;
    s1 += c;
    s2 += c * c;
  }
  const auto emit = [&](std::size_t b, std::size_t e) {
    if (e - b < min_len) return;
    IrregularStretch st{Kind::kIdle, b, e, s.input_name.empty() ? std::string("input") : s.input_name, 0};
    double m = 0, q = 0;
    for (std::size_t k = b; k < e; ++k) m += u[k] / static_cast<double>(e - b);
    for (std::size_t k = b; k < e; ++k) q += (u[k] - m) * (u[k] - m) / static_cast<double>(e - b);
    st.peak = std::sqrt(q);
    out->push_back(st);
  };
  std::size_t still_until = 0, run = 0;
  bool in_run = false;
  const double dw = static_cast<double>(w);
  for (std::size_t k = 0; k < n; ++k) {
    if (k + w <= n) {
      const double m = s1 / dw;
      if (s2 / dw - m * m < bar) still_until = k + w;
      if (k + w < n) {  // slide to [k + 1, k + w + 1)
        const double add = u[k + w] - mean, drop = u[k] - mean;
        s1 += add - drop;
        s2 += add * add - drop * drop;
      }
    }
    const bool still = still_until > k;
    if (still && !in_run) run = k;
    if (!still && in_run) emit(run, k);
    in_run = still;
  }
  if (in_run) emit(run, n);
}

}  // namespace

const char* Describe(IrregularStretch::Kind k) {
  switch (k) {
    case Kind::kFullScale:
      return "at 90 % of the gyro's full scale or beyond (a crash or tumble: the readings are not the "
             "vehicle's rate)";
    case Kind::kMotorLimit:
      return "a motor at its maximum (the mixer saturates: the vehicle does not receive the input)";
    case Kind::kIdle:
      return "the input still for 2 s or more (idle: nothing to identify, perhaps not flying)";
  }
  return "";
}

std::vector<IrregularStretch> FindIrregularStretches(const RegimeSignals& s) {
  std::vector<IrregularStretch> out;
  if (!(s.h > 0)) return out;
  FullScale(s, &out);
  MotorLimits(s, &out);
  Idle(s, &out);
  return out;
}

std::pair<std::size_t, std::size_t> LongestClearRun(std::size_t n, const std::vector<IrregularStretch>& cut) {
  std::vector<std::pair<std::size_t, std::size_t>> c;
  for (const IrregularStretch& s : cut) c.emplace_back(s.begin, std::min(s.end, n));
  std::sort(c.begin(), c.end());
  std::pair<std::size_t, std::size_t> best{0, 0};
  std::size_t a = 0;
  for (auto [b, e] : c) {
    if (b > a && b - a > best.second - best.first) best = {a, b};
    a = std::max(a, e);
  }
  if (n > a && n - a > best.second - best.first) best = {a, n};
  return best;
}

}  // namespace crossid
