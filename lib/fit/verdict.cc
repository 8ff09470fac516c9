#include "fit/verdict.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace crossid {
namespace {

std::string Fmt(double v) { return fmt::format("{:.4g}", v); }

using Problem = FitProblem::Kind;

std::vector<int> TimeConstants(const VerdictModel& m) {
  std::vector<int> tc;
  for (std::size_t i = 0; i < m.declared.size(); ++i)
    if (m.declared[i].role == ParameterRole::kTimeConstant) tc.push_back(static_cast<int>(i));
  return tc;
}

// A time constant below one sample (at its lower bound, or not told from zero): the output follows
// the input within a sample, and the model reads as one with one lag fewer. A one-pole model is
// then fitted again as the gain with a delay (the estimator's FitAsGainWithDelay, on this warning);
// any other model's such lag would be written as a number the data do not give: a refusal.
std::vector<bool> BelowOneSample(const VerdictModel& m, double delay, const FitOptions& o, FitResult* res) {
  const std::size_t np = m.declared.size();
  std::vector<bool> below(np, false);
  for (int i : TimeConstants(m)) {
    const ParameterEstimate& pe = res->parameters[static_cast<std::size_t>(i)];
    if (!(pe.value < m.h)) continue;
    if (!(pe.value <= m.tau_min * 1.001 || !(pe.std <= o.max_relative_std * pe.value))) continue;
    below[static_cast<std::size_t>(i)] = true;
    const std::string what = fmt::format("{} = {:.3g} ms +- {:.2g} ms is below one sample ({:.3g} ms)",
                                         pe.name, 1000 * pe.value, 1000 * pe.std, 1000 * m.h);
    if (m.reduces_to_gain) {
      const ParameterEstimate& k = res->parameters[0];
      res->warnings.push_back(
          {FitWarning::Kind::kBelowOneSample,
           fmt::format("{} here: the output follows the input within a sample: the model reduces to a gain "
                       "{} = {:.4g} +- {:.2g}{}",
                       what, k.name, k.value, k.std,
                       m.estimate_delay ? fmt::format(" with a delay of {:.3g} ms", 1000 * delay) : ""),
           pe.name, ""});
    } else {
      res->problems.push_back(
          {Problem::kUndetermined,
           fmt::format("{} and not determined by this data: the model reduces to one with a pole fewer, "
                       "which is the model to fit",
                       what)});
    }
  }
  return below;
}

}  // namespace

std::vector<std::pair<double, double>> ParameterBounds(const std::vector<ParameterInfo>& declared,
                                                       double tau_min, double tau_max, double max_delay) {
  std::vector<std::pair<double, double>> b;
  for (const ParameterInfo& p : declared) {
    double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
    if (p.role == ParameterRole::kTimeConstant) lo = tau_min, hi = tau_max;
    if (p.role == ParameterRole::kDelay) lo = 0, hi = max_delay;
    if (p.HasBounds()) lo = p.lower, hi = p.upper;
    b.emplace_back(lo, hi);
  }
  return b;
}

bool Undetermined(const ParameterInfo& p, double value, double std, double max_relative_std, double h) {
  if (std::isnan(std)) return false;
  if (p.role == ParameterRole::kDelay) return std > std::max(max_relative_std * std::abs(value), h);
  const double relative = std / std::abs(value);
  return !std::isnan(relative) && relative > max_relative_std;
}

std::string UndeterminedReason(const ParameterInfo& p, double value, double std, double max_relative_std,
                               double h) {
  if (p.role == ParameterRole::kDelay) {
    return fmt::format(
        "{} is not determined by this data: {:.3g} ms +- {:.3g} ms, more than {:.0f} % of it and more than a "
        "sample ({:.3g} ms)",
        p.name, 1000 * value, 1000 * std, 100 * max_relative_std, 1000 * h);
  }
  return fmt::format("{} is not determined by this data: {:.4g} +- {:.3g} ({:.0f} %, bar {:.0f} %)", p.name,
                     value, std, 100 * std / std::abs(value), 100 * max_relative_std);
}

FitNoise AnalyseFit(const std::vector<Experiment>& ex, double time_scale, double delay, int free_params,
                    const FitOptions& o, FitResult* res) {
  const double h = ex[0].h;
  double sq = 0, ysum = 0, yy = 0;
  std::size_t total = 0;
  for (std::size_t j = 0; j < ex.size(); ++j) {
    const std::vector<double>& yhat = res->simulated[j];
    const std::span<const double> y = ex[j].y;
    res->fit_per_experiment.push_back(FitPercent(y, yhat));
    for (std::size_t k = 0; k < yhat.size(); ++k) {
      sq += (y[k] - yhat[k]) * (y[k] - yhat[k]);
      ysum += y[k];
    }
    total += y.size();
  }
  const double ymean = ysum / static_cast<double>(total);
  for (const auto& e : ex)
    for (double v : e.y.span()) yy += (v - ymean) * (v - ymean);
  res->fit_percent = yy > 0 ? 100.0 * (1.0 - std::sqrt(sq / yy)) : -std::numeric_limits<double>::infinity();
  res->rmse = std::sqrt(sq / static_cast<double>(total));
  const double dof = std::max(1.0, static_cast<double>(total) - free_params);
  FitNoise fn;
  fn.sigma2 = sq / dof;
  res->noise_std = std::sqrt(fn.sigma2);
  if (total >= 200) {
    std::vector<ResidualSegment> segs;
    for (std::size_t j = 0; j < ex.size(); ++j) segs.push_back({ex[j].y, res->simulated[j], ex[j].u});
    ResidualTestOptions ro;
    ro.confidence = o.confidence;
    ro.max_model_error = o.max_model_error;
    ro.h = h;
    ro.time_scale_s = time_scale;
    ro.delay_s = delay;
    ro.likely_white = true;  // the fit's own residuals
    res->residuals = AnalyseResiduals(segs, ro);
    res->analysed = true;
    fn.noise = res->residuals.noise;
  } else {
    std::vector<std::vector<double>> e(ex.size());
    std::vector<const std::vector<double>*> ep;
    for (std::size_t j = 0; j < ex.size(); ++j) {
      const std::span<const double> y = ex[j].y;
      for (std::size_t k = 0; k < y.size(); ++k) e[j].push_back(y[k] - res->simulated[j][k]);
      ep.push_back(&e[j]);
    }
    fn.noise = FitNoiseModel(ep, 5);
  }
  fn.innovation = fn.noise.innovation_variance * static_cast<double>(total) / dof;
  return fn;
}

void AddBoundProblems(const VerdictModel& m, const std::vector<double>& p, double delay, const FitOptions& o,
                      std::vector<FitProblem>* problems) {
  for (int i : TimeConstants(m)) {
    const double v = p[static_cast<std::size_t>(i)];
    const std::string name(m.declared[static_cast<std::size_t>(i)].name);
    // Below one sample the lag is an answer, not a failure (judged with the uncertainties later).
    if (v <= m.tau_min * 1.001 && m.tau_min >= m.h) {
      problems->push_back({Problem::kAtLowerBound,
                           fmt::format("{} ended at its lower bound ({} s): the data cannot resolve it", name,
                                       Fmt(m.tau_min))});
    }
    if (v >= o.tau_max_s * 0.999) {
      problems->push_back(
          {Problem::kAtUpperBound,
           fmt::format("{} ended at its upper bound ({} s): the output does not follow the input "
                       "(wrong channel or mode, or no excitation of this axis)",
                       name, Fmt(o.tau_max_s))});
    }
  }
  for (std::size_t i = 0; i < m.declared.size(); ++i) {
    const ParameterInfo& d = m.declared[i];
    if (!d.HasBounds()) continue;
    const double v = p[i], lo = d.lower, hi = d.upper;
    if (v <= lo * 1.001 || v >= hi * 0.999) {
      problems->push_back({v <= lo * 1.001 ? Problem::kAtLowerBound : Problem::kAtUpperBound,
                           fmt::format("{} ended at its bound ({} to {}): the data cannot resolve it", d.name,
                                       Fmt(lo), Fmt(hi))});
    }
  }
  if (m.estimate_delay && delay >= o.max_delay_s * 0.999) {
    problems->push_back(
        {Problem::kDelayAtRangeEnd,
         fmt::format("the delay ended at the top of its search range ({} s)", Fmt(o.max_delay_s))});
  }
}

void SortPolesSlowestFirst(const VerdictModel& m, std::vector<double>* p, Eigen::MatrixXd* cov,
                           Eigen::MatrixXd* cov_white) {
  const std::vector<int> tc = TimeConstants(m);
  const auto np = static_cast<int>(p->size());
  const auto nrep = static_cast<int>(cov->rows());
  std::vector<int> order = tc;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return (*p)[static_cast<std::size_t>(a)] > (*p)[static_cast<std::size_t>(b)];
  });
  Eigen::VectorXi perm = Eigen::VectorXi::LinSpaced(nrep, 0, nrep - 1);
  for (std::size_t k = 0; k < order.size(); ++k) perm(tc[k]) = order[k];
  std::vector<double> q = *p;
  for (int a = 0; a < np; ++a) q[static_cast<std::size_t>(a)] = (*p)[static_cast<std::size_t>(perm(a))];
  *p = q;
  for (Eigen::MatrixXd* c : {cov, cov_white}) {
    Eigen::MatrixXd s(nrep, nrep);
    for (int a = 0; a < nrep; ++a)
      for (int b = 0; b < nrep; ++b) s(a, b) = (*c)(perm(a), perm(b));
    *c = s;
  }
}

void SetEstimates(const VerdictModel& m, const std::vector<double>& p, double delay,
                  const Eigen::MatrixXd& cov, const Eigen::MatrixXd& cov_white, const FitOptions& o,
                  FitResult* res) {
  const auto nrep = static_cast<int>(cov.rows());
  std::vector<double> sd(static_cast<std::size_t>(nrep)), sdw(sd.size());
  for (int a = 0; a < nrep; ++a) {
    sd[static_cast<std::size_t>(a)] = std::sqrt(cov(a, a));
    sdw[static_cast<std::size_t>(a)] = std::sqrt(cov_white(a, a));
  }
  for (std::size_t a = 0; a < m.declared.size(); ++a)
    res->parameters.push_back({std::string(m.declared[a].name), p[a], sd[a], sdw[a]});
  if (m.estimate_delay) res->parameters.push_back({m.delay_name, delay, sd.back(), sdw.back()});
  res->correlation = Eigen::MatrixXd::Identity(nrep, nrep);
  for (int a = 0; a < nrep; ++a) {
    for (int b = 0; b < nrep; ++b) {
      if (a != b)
        res->correlation(a, b) =
            cov(a, b) / (sd[static_cast<std::size_t>(a)] * sd[static_cast<std::size_t>(b)]);
    }
  }
  for (int a = 0; a < nrep; ++a) {
    for (int b = a + 1; b < nrep; ++b) {
      const double c = res->correlation(a, b);
      if (!(std::isfinite(c) && std::abs(c) > o.correlation_warning)) continue;
      const std::string& na = res->parameters[static_cast<std::size_t>(a)].name;
      const std::string& nb = res->parameters[static_cast<std::size_t>(b)].name;
      res->warnings.push_back({FitWarning::Kind::kCorrelated,
                               fmt::format("{} and {} are nearly indistinguishable (correlation {:.3f}): the "
                                           "data cannot separate them",
                                           na, nb, c),
                               na, nb});
    }
  }
}

void AddVerdict(const VerdictModel& m, double delay, const FitOptions& o, FitResult* res) {
  for (std::size_t a = 0; a < m.declared.size(); ++a) {
    const ParameterInfo& d = m.declared[a];
    const double v = res->parameters[a].value;
    if (d.if_not_positive.empty() || v > 0) continue;
    res->problems.push_back({Problem::kWrongSign, fmt::format("{} came out {:.4g}, not positive: {}", d.name,
                                                              v, d.if_not_positive)});
  }
  // The residuals independent of the input (the model misses no more of its effect than the bar).
  if (res->analysed && !res->residuals.independent) {
    res->problems.push_back(
        {Problem::kInputDependent,
         res->residuals.DependenceReason() +
             " (a missing delay or pole, or an input or output that is not the model's)"});
  }
  const std::vector<bool> below = BelowOneSample(m, delay, o, res);
  for (std::size_t a = 0; a < m.declared.size(); ++a) {
    const ParameterEstimate& pe = res->parameters[a];
    if (below[a]) continue;
    if (Undetermined(m.declared[a], pe.value, pe.std, o.max_relative_std, m.h)) {
      res->problems.push_back({Problem::kUndetermined,
                               UndeterminedReason(m.declared[a], pe.value, pe.std, o.max_relative_std, m.h)});
    }
  }
  if (o.min_fit_percent && !(res->fit_percent >= *o.min_fit_percent)) {
    res->problems.push_back(
        {Problem::kBelowMinimumFit,
         res->analysed ? fmt::format("fit {:.1f} % is below the minimum {:g} % (--min-fit), of an attainable "
                                     "{:.1f} % with this noise",
                                     res->fit_percent, *o.min_fit_percent, res->residuals.attainable_fit)
                       : fmt::format("fit {:.1f} % is below the minimum {:g} % (--min-fit)", res->fit_percent,
                                     *o.min_fit_percent)});
  }
}

}  // namespace crossid
