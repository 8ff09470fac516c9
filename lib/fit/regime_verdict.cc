#include "fit/regime_verdict.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/numbers.h"

namespace crossid {
namespace {

using Kind = IrregularStretch::Kind;

std::string StretchText(const Experiment& e, const IrregularStretch& s) {
  const double a = e.t0 + static_cast<double>(s.begin) * e.h, b = e.t0 + static_cast<double>(s.end - 1) * e.h;
  switch (s.kind) {
    case Kind::kFullScale:
      return fmt::format("{} reaches {:.1f} rad/s at {:.2f}-{:.2f} s, {}", s.channel, s.peak, a, b,
                         Describe(s.kind));
    case Kind::kMotorLimit:
      return fmt::format("{} at {:.3f} of its range at {:.2f}-{:.2f} s", s.channel, s.peak, a, b);
    case Kind::kIdle:
      return fmt::format("{} still (std {:.3g}) at {:.2f}-{:.2f} s", s.channel, s.peak, a, b);
  }
  return "";
}

// "A at ..., B at ... and 3 more".
std::string List(const Experiment& e, const std::vector<const IrregularStretch*>& v) {
  std::string out;
  const std::size_t shown = std::min<std::size_t>(v.size(), 2);
  for (std::size_t i = 0; i < shown; ++i) out += (i ? "; " : "") + StretchText(e, *v[i]);
  if (v.size() > shown) out += fmt::format(" and {} more", v.size() - shown);
  return out;
}

}  // namespace

void JudgeRegimes(const std::vector<Experiment>& ex, const std::vector<std::vector<double>>& simulated,
                  std::vector<FitProblem>* problems, std::vector<FitWarning>* warnings) {
  for (std::size_t i = 0; i < ex.size(); ++i) {
    const Experiment& e = ex[i];
    if (e.irregular.empty()) continue;
    const std::size_t n = e.y.size();
    const bool have = i < simulated.size() && simulated[i].size() == n;
    std::vector<double> r2(n, 0);
    for (std::size_t k = 0; have && k < n; ++k) {
      const double r = e.y[k] - simulated[i][k];
      r2[k] = std::isfinite(r) ? r * r : 0;
    }
    std::vector<const IrregularStretch*> crash, limits, idle;
    for (const IrregularStretch& s : e.irregular) {
      (s.kind == Kind::kFullScale ? crash : s.kind == Kind::kMotorLimit ? limits : idle).push_back(&s);
    }
    // A crash's samples are out whatever else is there: the other kinds are sized on the rest (the
    // motors at their limits in a crash are the crash's), and those wholly inside one are dropped.
    std::vector<char> crashed(n, 0);
    const auto at = [&](std::size_t k) {
      return crashed.begin() + static_cast<std::ptrdiff_t>(std::min(k, n));
    };
    for (const IrregularStretch* c : crash) std::fill(at(c->begin), at(c->end), 1);
    for (auto* v : {&limits, &idle}) {
      std::erase_if(*v, [&](const IrregularStretch* s) {
        return std::all_of(at(s->begin), at(s->end), [](char c) { return c != 0; });
      });
    }
    // Share of the residual and of the time, of one kind's stretches together; a crash's of the
    // whole record, the others' of the samples outside the crashes.
    const auto share = [&](const std::vector<const IrregularStretch*>& v, bool of_all, double* time) {
      std::vector<char> in(n, 0);
      for (const IrregularStretch* s : v)
        for (std::size_t k = s->begin; k < std::min(s->end, n); ++k) in[k] = 1;
      double part = 0, total = 0, count = 0, samples = 0;
      for (std::size_t k = 0; k < n; ++k) {
        if (!of_all && crashed[k]) continue;
        part += in[k] ? r2[k] : 0;
        total += r2[k];
        count += in[k];
        ++samples;
      }
      *time = samples > 0 ? count / samples : 0.0;
      return total > 0 ? part / total : 0.0;
    };
    std::vector<IrregularStretch> cut;
    std::vector<std::string> found;
    const auto judge = [&](const std::vector<const IrregularStretch*>& v, bool always) {
      if (v.empty()) return;
      double time = 0;
      const double s = share(v, always, &time);
      const std::string text = fmt::format("{} ({:.0f} % of the residual in {:.1f} % of the time)",
                                           List(e, v), 100 * s, 100 * time);
      // Disproportionate: the stretch's residual per sample kRegimeDensityBar times the rest's.
      const double density = time > 0 && time < 1 && s < 1 ? (s / time) / ((1 - s) / (1 - time)) : INFINITY;
      if (always || (s > kRegimeShareBar && density > kRegimeDensityBar)) {
        for (const IrregularStretch* x : v) cut.push_back(*x);
        found.push_back(text);
      } else {
        warnings->push_back(
            {FitWarning::Kind::kIrregular,
             fmt::format("{}: {}: {}; left in, the model holds there (cut when such stretches hold over "
                         "{:.0f} % of the residual at over {:g} times the rest's per sample)",
                         e.source, Describe(v.front()->kind), text, 100 * kRegimeShareBar, kRegimeDensityBar),
             {},
             {}});
      }
    };
    judge(crash, true);
    judge(limits, false);
    judge(idle, false);
    if (found.empty()) continue;
    const auto [a, b] = LongestClearRun(n, cut);
    std::string range = "no stretch of it is free of them";
    if (b > a + 1) {
      const double first = e.t0 + static_cast<double>(a) * e.h,
                   last = e.t0 + static_cast<double>(b - 1) * e.h;
      range = fmt::format("the longest stretch free of them is {:.2f}-{:.2f} s (--range {})", first, last,
                          RangeTextInside(first, last, e.h));
    }
    std::string all;
    for (const std::string& f : found) all += (all.empty() ? "" : "; ") + f;
    const std::string which = ex.size() > 1 ? fmt::format("experiment {} ({}) is ", i + 1, e.source) : "";
    problems->push_back(
        {FitProblem::Kind::kNotOneRegime, fmt::format("{}not one regime: {}; {}", which, all, range)});
  }
}

}  // namespace crossid
