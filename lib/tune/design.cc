#include "tune/design.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"

namespace crossid {
namespace {

// The hinge residuals' scales: a residual of 1 is this much short of the target.
constexpr double kPmScale = 2.0, kGmScale = 0.5, kMsScale = 0.25, kOsScale = 2.0, kNoiseScale = 0.02;
constexpr double kNoFigure = 10.0;  // a figure that does not exist (no crossover: the loop is not closed)
// The design's tolerance: a target met to within this is met.
constexpr double kPmTol = 0.1, kGmTol = 0.05, kMsTol = 0.05, kOsTol = 0.2, kNoiseTol = 0.01;
constexpr double kCrossoverTol = 0.02;  // |log(|L(w_c)|)|

double Hinge(double shortfall, double scale) { return shortfall > 0 ? shortfall / scale : 0.0; }

struct Corner {
  std::vector<double> p;
  std::string name;
};

std::vector<Corner> CornersOf(const TuneProblem& pr, double sigma) {
  std::vector<std::size_t> uncertain;
  for (std::size_t j = 0; j < pr.plant.size(); ++j)
    if (pr.plant_std[j] > 0 || pr.plant_extra[j] > 0) uncertain.push_back(j);
  std::vector<Corner> c{{pr.plant, "estimate"}};
  const std::size_t n = uncertain.size();
  if (n == 0 || !(sigma > 0)) return c;  // no spread: the estimate alone
  for (std::size_t mask = 0; mask < (std::size_t{1} << n); ++mask) {
    Corner k{pr.plant, ""};
    for (std::size_t b = 0; b < n; ++b) {
      const std::size_t j = uncertain[b];
      const bool up = (mask >> b) & 1;
      k.p[j] += (up ? 1 : -1) * sigma * pr.plant_std[j] + (up ? pr.plant_extra[j] : 0.0);
      k.p[j] = std::max(k.p[j], pr.plant_min[j]);
      k.name += fmt::format("{}{}{}", k.name.empty() ? "" : " ", pr.plant_names[j], up ? "+" : "-");
    }
    c.push_back(std::move(k));
  }
  return c;
}

// The gains from the free gains' logarithms.
std::vector<double> GainsOf(const TuneProblem& pr, const std::vector<int>& free, const double* x) {
  std::vector<double> g = pr.start;
  for (std::size_t i = 0; i < free.size(); ++i) g[free[i]] = std::exp(x[i]);
  return g;
}

// Each target's residuals on one sample's figures (appended to r).
void TargetResiduals(const LoopFigures& f, const TuneTargets& t, std::vector<double>* r) {
  const LoopMargins& m = f.margins;
  r->push_back(std::isfinite(m.phase_margin_deg) ? Hinge(t.phase_margin_deg - m.phase_margin_deg, kPmScale)
                                                 : kNoFigure);
  r->push_back(std::isfinite(m.gain_margin_db) ? Hinge(t.gain_margin_db - m.gain_margin_db, kGmScale) : 0.0);
  r->push_back(std::isfinite(m.lower_gain_margin_db)
                   ? Hinge(t.gain_margin_db + m.lower_gain_margin_db, kGmScale)
                   : 0.0);
  r->push_back(Hinge(f.max_sensitivity_db - t.max_sensitivity_db, kMsScale));
  if (std::isfinite(t.min_disturbance_bandwidth_hz))
    r->push_back(
        std::isfinite(f.disturbance_bandwidth_hz)
            ? Hinge(std::log(t.min_disturbance_bandwidth_hz / f.disturbance_bandwidth_hz), kNoiseScale)
            : kNoFigure);
  // The overshoot through its frequency-domain proxy, the closed loop's resonance peak (a second
  // order's Mt for that overshoot, tightened by Tune until the time responses meet the target).
  if (std::isfinite(t.max_overshoot_percent))
    r->push_back(f.with_time ? Hinge(f.step.overshoot_percent - t.max_overshoot_percent, kOsScale)
                             : kNoFigure);
  if (std::isfinite(t.command_noise_limit))
    r->push_back(std::isfinite(f.command_noise_rms)
                     ? Hinge(std::log(f.command_noise_rms / t.command_noise_limit), kNoiseScale)
                     : 0.0);
}

bool NeedsTime(const TuneTargets& t) { return std::isfinite(t.max_overshoot_percent); }

struct DesignCost {
  const TuneProblem* pr;
  const TuneTargets* t;
  const std::vector<LoopSample>* samples;
  std::vector<int> free;
  int objective = 0;     // the gain maximised: the integral's (MIGO), else the proportional's
  double reference = 1;  // its value at the start of the solve

  int Residuals() const {
    std::vector<double> r;
    LoopFigures f;
    f.with_time = true;
    f.margins.phase_margin_deg = 0;
    TargetResiduals(f, *t, &r);
    return 3 + static_cast<int>(r.size() * samples->size());
  }

  bool operator()(double const* const* x, double* out) const {
    const std::vector<double> g = GainsOf(*pr, free, x[0]);
    std::vector<double> r;
    double fc = NAN;
    for (const LoopSample& s : *samples) {
      const LoopFigures f = FiguresOf(s, g, NeedsTime(*t));
      if (r.empty()) fc = f.margins.crossover_hz;
      TargetResiduals(f, *t, &r);
    }
    // The crossover: where asked (an equality), else below the range's end (the loops apart).
    const double lc = std::isfinite(fc) ? std::log(fc) : NAN;
    r.push_back(!std::isfinite(lc)               ? kNoFigure
                : std::isfinite(t->crossover_hz) ? 20 * (lc - std::log(t->crossover_hz))
                                                 : Hinge(lc - std::log(pr->f_max_hz), 0.01));
    r.push_back(!std::isfinite(lc) || std::isfinite(t->crossover_hz)
                    ? 0.0
                    : Hinge(std::log(pr->f_min_hz) - lc, 0.01));
    // The objective, weakly: as much integral action as the targets leave, the best rejection of a
    // load disturbance (Astrom, Panagopoulos and Hagglund's MIGO: maximise ki under a robustness bound).
    r.push_back(0.1 * reference / g[objective]);
    for (std::size_t i = 0; i < r.size(); ++i) out[i] = std::isfinite(r[i]) ? r[i] : kNoFigure;
    return true;
  }
};

struct Solved {
  std::vector<double> x, gains;
  bool feasible = false;
  std::string worst;  // the most violated target, in words
  double worst_violation = 0;
  double crossover_hz = NAN, objective = 0;
  double overshoot_excess = 0;  // percent over the target, the worst corner's
};

std::string Describe(const LoopFigures& f, const TuneTargets& t, double* violation) {
  const LoopMargins& m = f.margins;
  struct V {
    double v;
    std::string what;
  };
  std::vector<V> vs{
      {std::isfinite(m.phase_margin_deg) ? (t.phase_margin_deg - m.phase_margin_deg) / kPmScale : kNoFigure,
       std::isfinite(m.phase_margin_deg)
           ? fmt::format("the phase margin ({:.1f} deg of {:g})", m.phase_margin_deg, t.phase_margin_deg)
           : "a crossover (the loop does not close)"},
      {std::isfinite(m.gain_margin_db) ? (t.gain_margin_db - m.gain_margin_db) / kGmScale : -1e9,
       fmt::format("the gain margin ({:.1f} dB of {:g})", m.gain_margin_db, t.gain_margin_db)},
      {std::isfinite(m.lower_gain_margin_db) ? (t.gain_margin_db + m.lower_gain_margin_db) / kGmScale : -1e9,
       fmt::format("the lower gain margin ({:.1f} dB of -{:g})", m.lower_gain_margin_db, t.gain_margin_db)},
      {(f.max_sensitivity_db - t.max_sensitivity_db) / kMsScale,
       fmt::format("the sensitivity peak ({:.1f} dB of {:g})", f.max_sensitivity_db, t.max_sensitivity_db)}};
  if (std::isfinite(t.max_overshoot_percent) && f.with_time)
    vs.push_back(
        {(f.step.overshoot_percent - t.max_overshoot_percent) / kOsScale,
         fmt::format("the overshoot ({:.1f} % of {:g})", f.step.overshoot_percent, t.max_overshoot_percent)});
  if (std::isfinite(t.min_disturbance_bandwidth_hz) && std::isfinite(f.disturbance_bandwidth_hz))
    vs.push_back({std::log(t.min_disturbance_bandwidth_hz / f.disturbance_bandwidth_hz) / kNoiseScale,
                  fmt::format("the disturbance bandwidth ({:.3g} Hz of {:g})", f.disturbance_bandwidth_hz,
                              t.min_disturbance_bandwidth_hz)});
  if (std::isfinite(t.command_noise_limit) && std::isfinite(f.command_noise_rms))
    vs.push_back({std::log(f.command_noise_rms / t.command_noise_limit) / kNoiseScale,
                  fmt::format("the command's noise ({:.3g} rms of {:.3g})", f.command_noise_rms,
                              t.command_noise_limit)});
  const auto worst = std::max_element(vs.begin(), vs.end(), [](const V& a, const V& b) { return a.v < b.v; });
  *violation = worst->v;
  return worst->what;
}

}  // namespace

std::vector<LoopSample> UncertaintySamples(const TuneProblem& pr, double sigma) {
  std::vector<LoopSample> s;
  for (const Corner& c : CornersOf(pr, sigma)) s.push_back(pr.make(c.p, c.name));
  return s;
}

bool MeetsTargets(const LoopFigures& f, const TuneTargets& t, std::string* why) {
  const LoopMargins& m = f.margins;
  std::string w;
  if (!std::isfinite(m.crossover_hz) || !f.stable)
    w = "the loop is not stable";
  else if (m.phase_margin_deg < t.phase_margin_deg - kPmTol)
    w = fmt::format("phase margin {:.1f} deg < {:g}", m.phase_margin_deg, t.phase_margin_deg);
  else if (m.gain_margin_db < t.gain_margin_db - kGmTol)
    w = fmt::format("gain margin {:.1f} dB < {:g}", m.gain_margin_db, t.gain_margin_db);
  else if (m.lower_gain_margin_db > -t.gain_margin_db + kGmTol)
    w = fmt::format("lower gain margin {:.1f} dB > -{:g}", m.lower_gain_margin_db, t.gain_margin_db);
  else if (f.max_sensitivity_db > t.max_sensitivity_db + kMsTol)
    w = fmt::format("sensitivity peak {:.1f} dB > {:g}", f.max_sensitivity_db, t.max_sensitivity_db);
  else if (std::isfinite(t.max_overshoot_percent) && f.with_time &&
           f.step.overshoot_percent > t.max_overshoot_percent + kOsTol)
    w = fmt::format("overshoot {:.1f} % > {:g}", f.step.overshoot_percent, t.max_overshoot_percent);
  else if (std::isfinite(t.min_disturbance_bandwidth_hz) &&
           !(f.disturbance_bandwidth_hz >= t.min_disturbance_bandwidth_hz * std::exp(-kNoiseTol)))
    w = fmt::format("disturbance bandwidth {:.3g} Hz < {:g}", f.disturbance_bandwidth_hz,
                    t.min_disturbance_bandwidth_hz);
  else if (std::isfinite(t.command_noise_limit) &&
           f.command_noise_rms > t.command_noise_limit * std::exp(kNoiseTol))
    w = fmt::format("command noise {:.3g} rms > {:.3g}", f.command_noise_rms, t.command_noise_limit);
  if (why) *why = w;
  return w.empty();
}

namespace {

WorstFigures Worst(const std::vector<LoopFigures>& figs, const std::vector<std::string>& names,
                   const TuneTargets& t) {
  WorstFigures w;
  w.samples = static_cast<int>(figs.size());
  for (std::size_t i = 0; i < figs.size(); ++i) {
    const LoopFigures& f = figs[i];
    const LoopMargins& m = f.margins;
    if (MeetsTargets(f, t)) ++w.met;
    w.all_stable = w.all_stable && f.stable;
    const auto lower = [](double* a, double b) {
      return std::isfinite(b) && !(*a <= b) ? (*a = b, true) : false;
    };
    if (lower(&w.phase_margin_deg, m.phase_margin_deg)) w.phase_margin_at = names[i];
    if (lower(&w.gain_margin_db, m.gain_margin_db)) w.gain_margin_at = names[i];
    if (std::isfinite(f.max_sensitivity_db) && !(w.max_sensitivity_db >= f.max_sensitivity_db)) {
      w.max_sensitivity_db = f.max_sensitivity_db;
      w.max_sensitivity_at = names[i];
    }
    if (f.with_time && !(w.overshoot_percent >= f.step.overshoot_percent))
      w.overshoot_percent = f.step.overshoot_percent;
    if (std::isfinite(f.noise_gain_db) && !(w.noise_gain_db >= f.noise_gain_db))
      w.noise_gain_db = f.noise_gain_db;
    if (std::isfinite(f.command_noise_rms) && !(w.command_noise >= f.command_noise_rms))
      w.command_noise = f.command_noise_rms;
    lower(&w.crossover_min_hz, m.crossover_hz);
    if (std::isfinite(m.crossover_hz) && !(w.crossover_max_hz >= m.crossover_hz))
      w.crossover_max_hz = m.crossover_hz;
  }
  return w;
}

}  // namespace

TuneOutcome Tune(const TuneProblem& pr, const TuneTargets& targets, std::uint64_t seed) {
  TuneTargets t = targets;
  t.command_noise_limit = t.max_command_noise > 0 ? t.max_command_noise * pr.output_limit : NAN;
  const std::size_t ng = pr.start.size(), np = pr.plant.size();
  if (pr.gain_names.size() != ng || pr.free.size() != ng || pr.plant_std.size() != np ||
      pr.plant_min.size() != np || pr.plant_extra.size() != np || pr.plant_names.size() != np || !pr.make)
    throw Error(fmt::format("the {} loop's tuning problem is malformed (sizes)", pr.name));
  std::vector<int> free;
  for (std::size_t i = 0; i < ng; ++i)
    if (pr.free[i]) free.push_back(static_cast<int>(i));
  if (free.empty()) throw Error(fmt::format("the {} loop has no gain to tune", pr.name));
  for (int i : free)
    if (!(pr.start[i] > 0) || !std::isfinite(pr.start[i]))
      throw Error(fmt::format("the {} loop's {} must start positive to be tuned, found {}", pr.name,
                              pr.gain_names[i], pr.start[i]));
  if (!(pr.f_min_hz > 0) || !(pr.f_max_hz > pr.f_min_hz))
    throw Error(
        fmt::format("the {} loop's crossover range {}..{} Hz is empty", pr.name, pr.f_min_hz, pr.f_max_hz));
  const int objective = pr.integral >= 0 && pr.free[pr.integral]           ? pr.integral
                        : pr.proportional >= 0 && pr.free[pr.proportional] ? pr.proportional
                                                                           : free.front();

  TuneOutcome out;
  out.name = pr.name;
  out.gain_names = pr.gain_names;
  out.before_gains = pr.start;
  const std::vector<Corner> corners = CornersOf(pr, t.sigma);
  std::vector<LoopSample> samples;
  for (const Corner& c : corners) {
    samples.push_back(pr.make(c.p, c.name));
    out.corner_names.push_back(c.name);
  }
  const LoopSample& estimate = samples.front();

  // One solve from the start gains scaled (and the integral placed) to cross over at fc.
  const auto solve = [&](double fc, const std::vector<double>* warm, bool optimise = true) {
    ++out.solves;
    const double wc = 2 * std::numbers::pi * fc;
    // The classic loop-shaping start (Astrom and Hagglund, Advanced PID Control, 6.4): the integral's
    // zero a decade below w_c, the derivative giving the phase the target asks for there (with 5 deg
    // to spare), then the whole controller scaled so that the estimate crosses over at w_c.
    std::vector<double> g = pr.start;
    const LoopBasisPoint at = estimate.at(wc);
    const int kp = pr.proportional, ki = pr.integral, kd = pr.derivative;
    if (kp >= 0 && pr.free[kp]) {
      g[kp] = 1.0;
      if (ki >= 0 && pr.free[ki]) g[ki] = wc / 10;
      if (kd >= 0 && pr.free[kd]) {
        std::complex<double> a = 0;
        for (std::size_t i = 0; i < ng; ++i)
          if (static_cast<int>(i) != kd) a += g[i] * at.L[i];
        const double want = (-180.0 + t.phase_margin_deg + 5) * std::numbers::pi / 180;
        const auto phase = [&](double d) {  // arg L in (-2 pi, 0], continuous in d for these loops
          double p = std::arg(a + d * at.L[kd]);
          return p > 0 ? p - 2 * std::numbers::pi : p;
        };
        double lo = 0, hi = 1e-6;
        while (hi < 1e6 && phase(hi) < want) hi *= 4;
        if (phase(hi) >= want) {
          for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (lo + hi);
            (phase(mid) < want ? lo : hi) = mid;
          }
        }
        g[kd] = std::max(hi, 1e-9);
      }
    }
    std::complex<double> l = 0;
    for (std::size_t i = 0; i < ng; ++i) l += g[i] * at.L[i];
    double scale = std::abs(l) > 0 && std::isfinite(std::abs(l)) ? 1.0 / std::abs(l) : 1.0;
    if (warm) g = *warm, scale = 1.0;
    std::vector<double> x(free.size());
    for (std::size_t i = 0; i < free.size(); ++i) x[i] = std::log(g[free[i]] * scale);
    DesignCost cost{&pr, &t, &samples, free, objective, g[objective] * scale};
    ceres::Problem problem;
    auto* fn = new ceres::DynamicNumericDiffCostFunction<DesignCost, ceres::FORWARD>(new DesignCost(cost));
    fn->AddParameterBlock(static_cast<int>(free.size()));
    fn->SetNumResiduals(cost.Residuals());
    problem.AddResidualBlock(fn, nullptr, x.data());
    ceres::Solver::Options o;
    o.max_num_iterations = 60;
    o.function_tolerance = 1e-10;
    o.parameter_tolerance = 1e-10;
    o.logging_type = ceres::SILENT;
    o.linear_solver_type = ceres::DENSE_QR;
    ceres::Solver::Summary summary;
    if (optimise) ceres::Solve(o, &problem, &summary);
    Solved s;
    s.x = x;
    s.gains = GainsOf(pr, free, x.data());
    s.feasible = true;
    s.worst_violation = -1e300;
    for (std::size_t k = 0; k < samples.size(); ++k) {
      const LoopFigures f = FiguresOf(samples[k], s.gains, NeedsTime(t));
      if (!MeetsTargets(f, t)) s.feasible = false;
      if (f.with_time && std::isfinite(t.max_overshoot_percent))
        s.overshoot_excess =
            std::max(s.overshoot_excess, f.step.overshoot_percent - t.max_overshoot_percent - kOsTol);
      double v = 0;
      const std::string what = Describe(f, t, &v);
      if (v > s.worst_violation) {
        s.worst_violation = v;
        s.worst = what + (k ? " on the corner " + samples[k].name() : " at the estimate");
      }
      if (k == 0) {
        const double c = f.margins.crossover_hz;
        const bool placed = std::isfinite(t.crossover_hz)
                                ? std::abs(std::log(c / t.crossover_hz)) < kCrossoverTol
                                : c <= pr.f_max_hz * 1.01 && c >= pr.f_min_hz * 0.99;
        if (!placed) {
          s.feasible = false;
          if (s.worst_violation < 0)
            s.worst = fmt::format("a crossover {} ({:.3g} Hz)",
                                  std::isfinite(t.crossover_hz)
                                      ? fmt::format("at {:.3g} Hz", t.crossover_hz)
                                      : fmt::format("within {:.3g}..{:.3g} Hz", pr.f_min_hz, pr.f_max_hz),
                                  c);
        }
        s.crossover_hz = c;
      }
    }
    s.objective = s.gains[objective];
    return s;
  };

  // Starts spread over the crossover's range; the feasible solution with the most integral action.
  std::vector<double> starts;
  if (std::isfinite(t.crossover_hz)) {
    starts = {t.crossover_hz};
  } else {
    constexpr int kStarts = 5;
    for (int i = 0; i < kStarts; ++i)
      starts.push_back(pr.f_min_hz * std::pow(pr.f_max_hz / pr.f_min_hz, (i + 0.5) / kStarts));
  }
  const auto better = [](const Solved& s, const Solved& b) {
    return (s.feasible && !b.feasible) ||
           (s.feasible == b.feasible &&
            (s.feasible ? s.objective > b.objective : s.worst_violation < b.worst_violation));
  };
  Solved best;
  for (std::size_t i = 0; i < starts.size(); ++i) {
    Solved s = solve(starts[i], nullptr);
    if (i == 0 || better(s, best)) best = std::move(s);
  }
  // The gains flown now, as they are and as a start: a tune never takes less integral action than a
  // start that already meets the targets.
  for (bool optimise : {false, true}) {
    Solved s = solve(starts.front(), &pr.start, optimise);
    if (better(s, best)) best = std::move(s);
  }
  out.met = best.feasible;
  out.crossover_target_hz = best.crossover_hz;
  out.gains = best.gains;
  out.objective = pr.gain_names[objective];
  if (!best.feasible) {
    out.binding = best.worst;
  } else {
    // The targets that hold with the least room: those that stop the integral growing.
    std::vector<std::pair<double, std::string>> tight;
    for (std::size_t k = 0; k < samples.size(); ++k) {
      const LoopFigures f = FiguresOf(samples[k], best.gains, NeedsTime(t));
      double v = 0;
      const std::string what = Describe(f, t, &v);
      tight.push_back({v, what + (k ? " on the corner " + samples[k].name() : " at the estimate")});
    }
    if (!std::isfinite(t.crossover_hz) && best.crossover_hz >= pr.f_max_hz * 0.98)
      tight.push_back({0.0, fmt::format("the crossover's upper limit, {:.3g} Hz{}", pr.f_max_hz,
                                        pr.f_max_reason.empty() ? "" : " (" + pr.f_max_reason + ")")});
    std::sort(tight.begin(), tight.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    out.binding = tight.front().second;
  }

  // The figures before and after: at the estimate and over the corners, with the time responses.
  std::vector<LoopFigures> before, after;
  for (const LoopSample& s : samples) {
    before.push_back(FiguresOf(s, pr.start, true));
    after.push_back(FiguresOf(s, out.gains, true));
  }
  out.before = before.front();
  out.after = after.front();
  out.before_worst = Worst(before, out.corner_names, t);
  out.after_worst = Worst(after, out.corner_names, t);
  if (!out.met) {
    std::string why;
    for (std::size_t k = 0; k < after.size(); ++k)
      if (!MeetsTargets(after[k], t, &why)) out.reasons.push_back(out.corner_names[k] + ": " + why);
    if (out.reasons.empty()) out.reasons.push_back(out.binding);
  }

  // Monte Carlo draws from the same spread (normal, an unmodelled delay uniform up to its extra).
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01;
  std::vector<LoopFigures> draws;
  std::vector<std::string> names;
  for (int d = 0; d < t.monte_carlo; ++d) {
    std::vector<double> p = pr.plant;
    for (std::size_t j = 0; j < np; ++j) {
      p[j] += pr.plant_std[j] * n01(rng) + pr.plant_extra[j] * u01(rng);
      p[j] = std::max(p[j], pr.plant_min[j]);
    }
    names.push_back(fmt::format("draw {}", d + 1));
    draws.push_back(FiguresOf(pr.make(p, names.back()), out.gains, NeedsTime(t)));
  }
  out.monte_carlo = Worst(draws, names, t);
  return out;
}

}  // namespace crossid
