#include "frequency/fit.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <memory>
#include <numbers>

#include "common/error.h"
#include "fit/regime_verdict.h"
#include "fit/solver.h"
#include "fit/verdict.h"

namespace crossid {
namespace {

// CIFER's coherence weighting and its phase weight (1 dB of magnitude error counts as 7.57 deg of
// phase error: 0.01745 = (1 / 7.57)^2).
constexpr double kPhaseWeight = 0.01745;
double CoherenceWeight(double gamma2) {
  const double w = 1.58 * (1 - std::exp(-gamma2));
  return w * w;
}

double WrapDeg(double d) { return d - 360 * std::floor((d + 180) / 360); }

// Which of the model's parameters (ParameterNames order) the fit moves, and how they are bounded.
struct Layout {
  std::vector<std::string> names;  // all of the model's
  std::vector<double> full;        // the start, all of them
  std::vector<std::size_t> free;   // indices into full
  int tied_to = -1, tied = -1;     // full[tied] = full[tied_to] (the tied hover model)
  std::vector<double> lo, hi;      // per free parameter
};

Layout MakeLayout(const ModelStructure& s, const ProcessModel& start, const FrequencyFitOptions& o,
                  double h) {
  Layout l;
  l.names = ParameterNames(start);
  l.full = ParameterValues(start);
  const std::vector<ParameterInfo> declared = DeclaredParameters(start);
  const double tau_min = o.tau_min_s > 0 ? o.tau_min_s : h / 20;
  const auto bounds = ParameterBounds(declared, tau_min, o.tau_max_s, o.max_delay_s);
  for (std::size_t i = 0; i < l.names.size(); ++i) {
    const ParameterRole role = declared[i].role;
    if (role == ParameterRole::kDelay && !s.estimate_delay) continue;
    // A tied packing: the model's second time constant follows its first.
    if (s.kind.tied && role == ParameterRole::kTimeConstant) {
      if (l.tied_to >= 0) {
        l.tied = static_cast<int>(i);
        continue;
      }
      l.tied_to = static_cast<int>(i);
    }
    l.free.push_back(i);
    const auto [lo, hi] = bounds[i];
    l.lo.push_back(lo);
    l.hi.push_back(hi);
    l.full[i] = std::clamp(l.full[i], lo, hi);
  }
  return l;
}

ProcessModel ModelOf(const Layout& l, const ProcessModel& like, const double* x) {
  std::vector<double> v = l.full;
  for (std::size_t k = 0; k < l.free.size(); ++k) v[l.free[k]] = x[k];
  if (l.tied >= 0 && l.tied_to >= 0)
    v[static_cast<std::size_t>(l.tied)] = v[static_cast<std::size_t>(l.tied_to)];
  return WithParameterValues(like, v);
}

// The weighted residuals whose squares sum to J: per frequency in the band, magnitude (dB) and
// phase (deg) errors.
struct Residuals {
  Residuals(const FrequencyResponseEstimate& response, std::vector<std::size_t> bins, const Layout& layout,
            const ProcessModel& model, Intersample h = {})
      : r(response), at(std::move(bins)), l(layout), like(model), hold(h) {
    for (std::size_t i : at) w_rad.push_back(2 * std::numbers::pi * r.freq_hz[i]);
  }
  const FrequencyResponseEstimate& r;
  std::vector<std::size_t> at;  // frequencies in the band
  const Layout& l;
  const ProcessModel& like;
  Intersample hold{};
  std::vector<double> w_rad;  // at's, rad/s
  bool operator()(double const* const* x, double* out) const {
    const ProcessModel m = ModelOf(l, like, x[0]);
    const std::vector<std::complex<double>> model = hold.Responses(m, w_rad);
    const double scale = 20.0 / static_cast<double>(at.size());
    for (std::size_t k = 0; k < at.size(); ++k) {
      const std::size_t i = at[k];
      const std::complex<double> t = model[k];
      const std::complex<double> hm = r.h[i];
      const double mag = 20 * std::log10(std::abs(hm)) - 20 * std::log10(std::abs(t));
      const double ph = WrapDeg((std::arg(hm) - std::arg(t)) * 180 / std::numbers::pi);
      const double w = std::sqrt(scale * CoherenceWeight(r.coherence[i]));
      out[2 * k] = std::isfinite(mag) ? w * mag : 1e6;
      out[2 * k + 1] = w * std::sqrt(kPhaseWeight) * ph;
    }
    return true;
  }
};

// The frequency-domain fit's verdict, with the time-domain fit's rules where they are the same
// (Undetermined), in the order the user reads them.
void JudgeFrequencyFit(const FrequencyFitOptions& o, FrequencyFitResult* ff) {
  using Kind = FitProblem::Kind;
  if (!ff->converged)
    ff->problems.push_back(
        {Kind::kNotConverged, "the frequency-domain fit did not converge (" + ff->report + ")"});
  if (!(ff->cost <= o.max_cost)) {
    ff->problems.push_back(
        {Kind::kAboveMaximumCost,
         fmt::format("CIFER cost J = {:.1f} is above {:g} (J <= 100 acceptable, <= 50 excellent): the "
                     "model does not follow the response",
                     ff->cost, o.max_cost)});
  }
  const std::vector<ParameterInfo> declared = DeclaredParameters(ff->model);
  for (const FrequencyParameter& p : ff->parameters) {
    const auto d = std::find_if(declared.begin(), declared.end(),
                                [&](const ParameterInfo& i) { return i.name == p.name; });
    // Judged by the standard deviation the vehicle file would hold (the response's random error through
    // the fit), which covers the truth, not by CIFER's bound (up to half of it, FrequencyFit.
    // TheStandardDeviationsCoverTheTruth); none (a singular information matrix) is no determination.
    const double sd = std::isfinite(p.std) ? p.std : std::numeric_limits<double>::infinity();
    if (d != declared.end() && Undetermined(*d, p.value, sd, o.max_relative_std, ff->hold.interval_s)) {
      ff->problems.push_back(
          {Kind::kUndetermined,
           fmt::format(
               "{} is not determined by the response: std {:.1f} % (bar {:g} %; Cramer-Rao bound {:.1f} %)",
               p.name, p.std_percent, 100 * o.max_relative_std, p.cramer_rao_percent)});
    }
  }
}

}  // namespace

bool FrequencyFitOptions::IsValid(std::string* why) const {
  std::string composite_why;
  if (!composite.IsValid(&composite_why)) return *why = composite_why, false;
  if (!(min_coherence >= 0 && min_coherence < 1)) return *why = "the coherence bar must be in [0, 1)", false;
  if (!(f_min_hz >= 0) || !(f_max_hz >= 0) || (f_max_hz > 0 && f_max_hz <= f_min_hz))
    return *why = "the band must have 0 <= f_min < f_max", false;
  if (!(max_delay_s >= 0) || !(tau_max_s > 0) || !(tau_min_s >= 0) || max_iterations < 1)
    return *why = "the delay range, time-constant bounds and iterations must be positive", false;
  if (!(max_cost > 0) || !(max_relative_std > 0))
    return *why = "the cost and std bars must be positive", false;
  return true;
}

std::complex<double> Intersample::Response(const ProcessModel& m, double w) const {
  return interval_s > 0 ? DiscreteFrequencyResponse(m, w, interval_s, zero_order) : FrequencyResponse(m, w);
}

std::vector<std::complex<double>> Intersample::Responses(const ProcessModel& m,
                                                         std::span<const double> w) const {
  if (interval_s > 0) return DiscreteFrequencyResponses(m, w, interval_s, zero_order);
  std::vector<std::complex<double>> out;
  out.reserve(w.size());
  for (double wk : w) out.push_back(FrequencyResponse(m, wk));
  return out;
}

double CiferCost(const FrequencyResponseEstimate& response, const std::vector<bool>& in_band,
                 const ProcessModel& model, const Intersample& hold) {
  Layout l;
  l.full = ParameterValues(model);
  std::vector<std::size_t> at;
  for (std::size_t i = 0; i < in_band.size(); ++i)
    if (in_band[i]) at.push_back(i);
  if (at.empty()) return NAN;
  const Residuals res{response, std::move(at), l, model, hold};
  std::vector<double> r(2 * res.at.size());
  const double* none = nullptr;
  res(&none, r.data());
  double j = 0;
  for (double v : r) j += v * v;
  return j;
}

double ResponseTimeScale(const ProcessModel& m, double f_hz) {
  const double w = 2 * std::numbers::pi * f_hz, dw = 1e-3 * w;
  // ln H's step as the log of the ratio: no phase unwrapping.
  const std::complex<double> a = FrequencyResponse(m, w - dw), b = FrequencyResponse(m, w + dw);
  const double tau = std::abs(std::log(b / a)) / (2 * dw);
  return std::isfinite(tau) ? tau : 0.0;
}

namespace {

// The flights' composite response (two-input, conditioned on p q, for yaw; through the reference
// when one is given: the closed loop's input and output responses to it), naming the flight in an
// error.
FrequencyResponseEstimate FlightResponse(const std::vector<Experiment>& ex, bool two_inputs,
                                         const ProcessModel& start, const FrequencyFitOptions& o) {
  std::vector<Record> records;
  std::vector<TwoInputRecord> two;
  for (const Experiment& e : ex) {
    if (std::abs(e.h - ex[0].h) > 1e-9 * ex[0].h)
      throw Error(e.source, "sampled at another rate than the first experiment: one rate for a response");
    records.push_back({e.u, e.y});
    if (two_inputs) {
      if (e.w.size() != e.u.size()) throw Error(e.source, "the yaw model needs its second input, p q");
      two.push_back({e.u, e.w, e.y});
    }
  }
  if (!o.references.empty() && o.references.size() != ex.size())
    throw Error("internal: one reference per experiment");
  FrequencyFitResult out;
  CompositeOptions co = o.composite;
  if (!co.time_scale) co.time_scale = [&start](double f) { return ResponseTimeScale(start, f); };
  try {
    if (two_inputs) {
      out.response = CompositeTwoInputResponse(two, 1.0 / ex[0].h, co).Response(0);
    } else if (o.references.empty()) {
      out.response = CompositeFrequencyResponse(records, 1.0 / ex[0].h, co);
    } else {
      std::vector<Record> to_input, to_output;
      for (std::size_t i = 0; i < ex.size(); ++i) {
        if (o.references[i].size() != ex[i].u.size())
          throw Error(ex[i].source, "the reference and the input differ in length");
        to_input.push_back({o.references[i], ex[i].u});
        to_output.push_back({o.references[i], ex[i].y});
      }
      out.response = ClosedLoopResponse(CompositeFrequencyResponse(to_input, 1.0 / ex[0].h, co),
                                        CompositeFrequencyResponse(to_output, 1.0 / ex[0].h, co));
    }
  } catch (const Error& e) {
    throw Error(ex[0].source, e.what());  // the response's reason, naming the flight
  }
  return out.response;
}

// The frequencies the fit uses: coherent enough, inside the band, a finite nonzero response.
std::vector<std::size_t> FittedFrequencies(const std::vector<Experiment>& ex, const FrequencyFitOptions& o,
                                           FrequencyFitResult* fit) {
  FrequencyFitResult& out = *fit;
  const FrequencyResponseEstimate& r = out.response;
  out.in_band.assign(r.freq_hz.size(), false);
  std::vector<std::size_t> at;
  for (std::size_t i = 0; i < r.freq_hz.size(); ++i) {
    const double f = r.freq_hz[i];
    const bool ok = r.Excited(i) && std::isfinite(r.coherence[i]) && r.coherence[i] >= o.min_coherence &&
                    f >= o.f_min_hz && (o.f_max_hz == 0 || f <= o.f_max_hz) && std::abs(r.h[i]) > 0 &&
                    std::isfinite(std::abs(r.h[i]));
    out.in_band[i] = ok;
    if (ok) at.push_back(i);
  }
  if (at.size() < 5) {
    throw Error(
        ex[0].source,
        fmt::format("{} frequencies with coherence >= {:g}: too few for a fit in the frequency domain (fly a "
                    "longer or stronger sweep, or check the channels)",
                    at.size(), o.min_coherence));
  }
  out.points = at.size();
  out.band_lo_hz = r.freq_hz[at.front()];
  out.band_hi_hz = r.freq_hz[at.back()];
  return at;
}

using WeightedCost = ceres::DynamicNumericDiffCostFunction<Residuals, ceres::CENTRAL>;

// Ceres' cost function of the residuals (a copy of them: Ceres owns its functor).
std::unique_ptr<WeightedCost> MakeCost(const Residuals& res) {
  auto cost = std::make_unique<WeightedCost>(new Residuals(res));
  cost->AddParameterBlock(static_cast<int>(res.l.free.size()));
  cost->SetNumResiduals(static_cast<int>(2 * res.at.size()));
  return cost;
}

// CIFER's J at the free parameters x: the weighted residuals' sum of squares.
double CostAt(const Residuals& res, const std::vector<double>& x, std::vector<double>* buffer) {
  buffer->resize(2 * res.at.size());
  const double* xp = x.data();
  res(&xp, buffer->data());
  double j = 0;
  for (double v : *buffer) j += v * v;
  return j;
}

// The values the grid tries for one free parameter (its role's), within its bounds.
std::vector<double> GridValues(const ParameterInfo& p, double start, double lo, double hi, double f_lo,
                               double f_hi) {
  const auto inside = [&](std::vector<double> v) {
    for (double& x : v) x = std::clamp(x, lo, hi);
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
    return v;
  };
  switch (p.role) {
    case ParameterRole::kTimeConstant: {
      // From a third of the band's fastest time scale to three times its slowest, five per span.
      const double a = 1 / (2 * std::numbers::pi * f_hi) / 3, b = 3 / (2 * std::numbers::pi * f_lo);
      std::vector<double> v;
      for (int i = 0; i < 5; ++i) v.push_back(a * std::pow(b / a, i / 4.0));
      return inside(v);
    }
    case ParameterRole::kDelay: {
      // A quarter period of the band's top frequency apart (90 deg of phase there), 17 at most.
      std::vector<double> v;
      for (int i = 0; i <= 16 && i * 0.25 / f_hi <= hi; ++i) v.push_back(i * 0.25 / f_hi);
      return inside(v);
    }
    case ParameterRole::kDamping:
      return inside({0.3, 0.7, 1.5});
    case ParameterRole::kZero:
      return inside({0.0, start});
    default:
      return {start};  // a gain is solved per point; a coefficient is kept
  }
}

// The best `keep` points of the coarse grid (FrequencyFitOptions::grid_starts), no two neighbours
// (a kept point differs from every other kept one by two grid steps in some parameter), ranked by J
// with the continuous response (the hold's part matters only near the Nyquist frequency, and the
// fit from each point takes it).
std::vector<std::vector<double>> GridStarts(const Residuals& exact, const Layout& l, const ProcessModel& like,
                                            const std::vector<double>& start, double f_lo, double f_hi,
                                            int keep) {
  const std::vector<ParameterInfo> declared = DeclaredParameters(like);
  std::vector<std::vector<double>> values;
  int gain = -1, delay = -1;
  for (std::size_t k = 0; k < l.free.size(); ++k) {
    const ParameterInfo& p = declared[l.free[k]];
    if (p.role == ParameterRole::kGain && gain < 0) gain = static_cast<int>(k);
    if (p.role == ParameterRole::kDelay) delay = static_cast<int>(k);
    values.push_back(GridValues(p, start[k], l.lo[k], l.hi[k], f_lo, f_hi));
  }
  // The gain and the delay are not evaluated point by point: the response is K times the rest and
  // e^(-j w Td) times it, so at each point of the other parameters the model is evaluated once (K =
  // 1, no delay), the best gain is the weighted mean of the magnitude errors, and each delay and sign
  // only turns the phase errors.
  std::vector<double> delays{0.0};
  if (delay >= 0) {
    delays = values[static_cast<std::size_t>(delay)];
    values[static_cast<std::size_t>(delay)] = {0.0};
  }
  if (gain >= 0) values[static_cast<std::size_t>(gain)] = {1.0};
  const std::size_t nb = exact.at.size();
  const double scale = 20.0 / static_cast<double>(nb);
  std::vector<double> weight(nb), mag(nb), phase(nb);
  for (std::size_t k = 0; k < nb; ++k) weight[k] = scale * CoherenceWeight(exact.r.coherence[exact.at[k]]);
  struct Point {
    double cost;
    std::vector<std::size_t> index;
    std::vector<double> x;
  };
  std::vector<Point> points;
  std::vector<std::size_t> index(values.size(), 0);
  for (bool more = true; more;) {
    std::vector<double> x(values.size());
    for (std::size_t k = 0; k < values.size(); ++k) x[k] = values[k][index[k]];
    const ProcessModel m = ModelOf(l, like, x.data());
    bool finite = true;
    double wsum = 0, msum = 0;
    for (std::size_t k = 0; k < nb && finite; ++k) {
      const std::complex<double> t = FrequencyResponse(m, exact.w_rad[k]), hm = exact.r.h[exact.at[k]];
      mag[k] = 20 * std::log10(std::abs(hm) / std::abs(t));
      phase[k] = (std::arg(hm) - std::arg(t)) * 180 / std::numbers::pi;
      finite = std::isfinite(mag[k]) && std::isfinite(phase[k]);
      wsum += weight[k];
      msum += weight[k] * mag[k];
    }
    if (finite && wsum > 0) {
      const double g = gain >= 0 ? msum / wsum : 0.0;  // 20 log10 |K|
      double jmag = 0;
      for (std::size_t k = 0; k < nb; ++k) jmag += weight[k] * (mag[k] - g) * (mag[k] - g);
      for (std::size_t d = 0; d < delays.size(); ++d) {
        for (const double sign : {1.0, -1.0}) {
          if (sign < 0 && gain < 0) continue;
          double jph = 0;
          for (std::size_t k = 0; k < nb; ++k) {
            const double e = WrapDeg(phase[k] + (sign < 0 ? 180.0 : 0.0) +
                                     exact.w_rad[k] * delays[d] * 180 / std::numbers::pi);
            jph += weight[k] * kPhaseWeight * e * e;
          }
          Point pt{jmag + jph, index, x};
          if (gain >= 0) pt.x[static_cast<std::size_t>(gain)] = sign * std::pow(10.0, g / 20);
          if (delay >= 0) {
            pt.x[static_cast<std::size_t>(delay)] = delays[d];
            pt.index[static_cast<std::size_t>(delay)] = d;
          }
          points.push_back(std::move(pt));
        }
      }
    }
    more = false;  // the next index, as an odometer
    for (std::size_t k = 0; k < values.size() && !more; ++k) {
      if (++index[k] < values[k].size())
        more = true;
      else
        index[k] = 0;
    }
  }
  std::sort(points.begin(), points.end(), [](const Point& a, const Point& b) { return a.cost < b.cost; });
  std::vector<const Point*> kept;
  for (const Point& p : points) {
    if (static_cast<int>(kept.size()) >= keep) break;
    const bool apart = std::all_of(kept.begin(), kept.end(), [&](const Point* q) {
      for (std::size_t k = 0; k < p.index.size(); ++k) {
        const auto d = p.index[k] > q->index[k] ? p.index[k] - q->index[k] : q->index[k] - p.index[k];
        if (d >= 2) return true;
      }
      return false;
    });
    // Poles listed in another order have the same response, to the last bit: one of them.
    const bool same = std::any_of(kept.begin(), kept.end(), [&](const Point* q) {
      return std::abs(q->cost - p.cost) <= 1e-12 * std::max(1.0, p.cost);
    });
    if (apart && !same) kept.push_back(&p);
  }
  std::vector<std::vector<double>> out;
  for (const Point* p : kept) out.push_back(p->x);
  return out;
}

struct Solution {
  std::vector<double> x;
  bool converged = false;
  int iterations = 0;
  std::string report;
  double cost = 0;
};

// The bounded least squares of the weighted residuals (numeric central differences) from the free
// parameters x.
Solution SolveWeighted(WeightedCost* cost, const Layout& l, const FrequencyFitOptions& o,
                       std::vector<double> x) {
  const int np = static_cast<int>(l.free.size());
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(cost, nullptr, x.data());
  for (int k = 0; k < np; ++k) {
    const auto u = static_cast<std::size_t>(k);
    if (std::isfinite(l.lo[u])) problem.SetParameterLowerBound(x.data(), k, l.lo[u]);
    if (std::isfinite(l.hi[u])) problem.SetParameterUpperBound(x.data(), k, l.hi[u]);
  }
  ceres::Solver::Options so = QuietSolverOptions();
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  Solution s;
  s.converged = sum.termination_type == ceres::CONVERGENCE;
  s.iterations = static_cast<int>(sum.iterations.size());
  s.report = sum.BriefReport();
  s.cost = 2 * sum.final_cost;  // Ceres' cost is half the sum of squares
  s.x = std::move(x);
  return s;
}

// The Cramer-Rao bounds and insensitivities of the free parameters at the optimum x; the standard
// deviations of every parameter of the layout (NaN for the fixed, a tied one's its partner's).
std::vector<double> Bounds(const ceres::CostFunction& costf, const std::vector<std::size_t>& at,
                           const Layout& l, const std::vector<double>& x, FrequencyFitResult* fit) {
  FrequencyFitResult& out = *fit;
  const ceres::CostFunction* cost = &costf;
  const int np = static_cast<int>(l.free.size());
  // The Cramer-Rao bounds: the weighted residuals' Jacobian at the optimum, scaled by the fit's own
  // residual variance (J over the degrees of freedom); the insensitivity holds the others fixed.
  std::vector<double> res(2 * at.size()), jac(res.size() * l.free.size());
  double* jp = jac.data();
  const double* xp = x.data();
  cost->Evaluate(&xp, res.data(), &jp);
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(
      jac.data(), static_cast<Eigen::Index>(res.size()), np);
  const Eigen::MatrixXd M = J.transpose() * J;
  // The composite's points are interpolated from spectra they share, not independent: the bounds
  // count the band as CIFER's recommended 20 points per decade when it holds more (a response of 200
  // points over 2.5 decades: bounds twice those of 200 independent points).
  const double decades = std::log10(out.band_hi_hz / out.band_lo_hz);
  const double independent = std::min(static_cast<double>(at.size()), std::max(5.0, 20 * decades));
  const double dof = std::max(1.0, static_cast<double>(res.size()) - np);
  const double s2 = out.cost / dof * static_cast<double>(at.size()) / independent;
  Eigen::MatrixXd C = Eigen::MatrixXd::Constant(np, np, NAN);
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(M);
  if (cod.rank() == np) C = cod.pseudoInverse() * s2;
  // The standard deviations from the response's own random error (its magnitude's and phase's,
  // from the coherence and the independent averages: docs/frequency-domain.md), propagated through
  // the weighted least squares as a sandwich, M^-1 (J^T W Sigma W J) M^-1, with the estimates that lie
  // within the noise bandwidth of the windows behind them counted as sharing their error: each point's
  // term weighted by the points per bandwidth there, c_k (the log-spaced points crowd at low frequency,
  // where a slow pole is decided: CIFER's uniform 20 a decade undercounts them there and overcounts
  // them at the top).
  Eigen::MatrixXd cov = Eigen::MatrixXd::Constant(np, np, NAN);
  if (cod.rank() == np) {
    const FrequencyResponseEstimate& r = out.response;
    const std::size_t nf = at.size();
    const double scale = 20.0 / static_cast<double>(nf);  // the residuals' weight (Residuals)
    Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(np, np);
    // Also what the residuals' weighted sum of squares would be from the random error alone, and the
    // independent points it is counted over (for the scaling below).
    double expected = 0, independent_points = 0;
    for (std::size_t k = 0; k < nf; ++k) {
      const std::size_t i = at[k];
      const double lo = r.freq_hz[at[k > 0 ? k - 1 : k]], hi = r.freq_hz[at[k + 1 < nf ? k + 1 : k]];
      const int sides = (k > 0) + (k + 1 < nf);
      const double spacing = sides > 0 ? (hi - lo) / sides : 0;
      const double bw = i < r.bandwidth_hz.size() ? r.bandwidth_hz[i] : 0.0;
      const double c = spacing > 0 ? std::max(1.0, bw / spacing) : 1.0;
      const double eps = r.random_error[i];
      const double w = scale * CoherenceWeight(r.coherence[i]);
      const double s_mag = 20 * std::log10(1 + eps), s_ph = eps * 180 / std::numbers::pi;
      const auto row = static_cast<Eigen::Index>(2 * k);
      meat += c * w * s_mag * s_mag * J.row(row).transpose() * J.row(row);
      meat += c * w * kPhaseWeight * s_ph * s_ph * J.row(row + 1).transpose() * J.row(row + 1);
      expected += w * (s_mag * s_mag + kPhaseWeight * s_ph * s_ph);
      independent_points += 1 / c;
    }
    const Eigen::MatrixXd Mi = cod.pseudoInverse();
    cov = Mi * meat * Mi;
    // Where the residuals are larger than the random error explains (a model error, a bias the error
    // does not hold: the ratio's, a sweep's edges), the spread is scaled up by their ratio (the
    // weighted least squares' reduced chi-square, counted over the independent points), never down.
    expected *= std::max(0.1, 1 - np / std::max(1.0, 2 * independent_points));
    if (expected > 0 && out.cost > expected) cov *= out.cost / expected;
  }
  std::vector<double> sd(l.full.size(), NAN);
  for (int k = 0; k < np; ++k) {
    const auto u = static_cast<std::size_t>(k);
    FrequencyParameter p;
    p.name = l.names[l.free[u]];
    p.value = x[u];
    p.cramer_rao = std::sqrt(C(k, k));
    p.insensitivity = M(k, k) > 0 ? std::sqrt(s2 / M(k, k)) : NAN;
    p.cramer_rao_percent = 100 * p.cramer_rao / std::abs(p.value);
    p.insensitivity_percent = 100 * p.insensitivity / std::abs(p.value);
    p.std = std::sqrt(cov(k, k));
    p.std_percent = 100 * p.std / std::abs(p.value);
    sd[l.free[u]] = p.std;
    out.parameters.push_back(p);
  }
  if (l.tied >= 0 && l.tied_to >= 0)
    sd[static_cast<std::size_t>(l.tied)] = sd[static_cast<std::size_t>(l.tied_to)];
  return sd;
}

// One fit: the flights' response (its windows chosen for `start` unless the options give a time
// scale), every start fitted to it, the lowest kept, its bounds.
FrequencyFitResult FitOnResponse(const std::vector<Experiment>& ex, const ModelStructure& s,
                                 const ProcessModel& start, const FrequencyFitOptions& o, bool two_inputs) {
  FrequencyFitResult out;
  out.response = FlightResponse(ex, two_inputs, start, o);
  const FrequencyResponseEstimate& r = out.response;
  const std::vector<std::size_t> at = FittedFrequencies(ex, o, &out);
  const Layout l = MakeLayout(s, start, o, ex[0].h);
  out.hold = Intersample{ex[0].h, s.zero_order_hold};
  std::vector<double> given(l.free.size());
  for (std::size_t k = 0; k < l.free.size(); ++k) given[k] = l.full[l.free[k]];
  const Residuals exact{r, at, l, start, out.hold};
  const auto cost = MakeCost(exact);
  std::vector<std::vector<double>> xs{given};
  if (o.grid_starts > 0) {
    for (auto& x : GridStarts(exact, l, start, given, out.band_lo_hz, out.band_hi_hz, o.grid_starts))
      xs.push_back(std::move(x));
  }
  // Every start fitted; the given one kept unless another ends more than 5 % lower (a basin of its
  // own: two starts in one basin end a rounding apart, and a few percent is not worth a response
  // of other windows), or the given one's fit failed.
  Solution best;
  std::vector<double> buffer;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    Solution sol = SolveWeighted(cost.get(), l, o, xs[i]);
    out.starts.push_back({i == 0 ? "given" : "grid", ParameterValues(ModelOf(l, start, xs[i].data())),
                          CostAt(exact, xs[i], &buffer), sol.cost, sol.converged});
    const bool better = !std::isfinite(best.cost) ? std::isfinite(sol.cost)
                                                  : sol.cost < (out.kept_start == 0 ? 0.95 : 1.0) * best.cost;
    if (i == 0 || better) {
      best = std::move(sol);
      out.kept_start = i;
    }
  }
  // Poles in any order are reported slowest first, as the time-domain fit reports them.
  if (std::visit([](const auto& m) { return InterchangeablePoles<std::decay_t<decltype(m)>>(); }, start)) {
    const std::vector<ParameterInfo> declared = DeclaredParameters(start);
    std::vector<double*> taus;
    for (std::size_t k = 0; k < l.free.size(); ++k)
      if (declared[l.free[k]].role == ParameterRole::kTimeConstant) taus.push_back(&best.x[k]);
    std::vector<double> v;
    for (double* t : taus) v.push_back(*t);
    std::sort(v.rbegin(), v.rend());
    for (std::size_t k = 0; k < taus.size(); ++k) *taus[k] = v[k];
  }
  out.converged = best.converged;
  out.iterations = best.iterations;
  out.report = best.report;
  out.cost = best.cost;
  out.model = ModelOf(l, start, best.x.data());
  const std::vector<double>& x = best.x;
  const std::vector<double> sd = Bounds(*cost, at, l, x, &out);
  out.model_std = WithParameterValues(start, sd);
  return out;
}

}  // namespace

FrequencyFitResult FitFrequencyDomain(const std::vector<Experiment>& ex, const ModelStructure& s,
                                      const ProcessModel& start, const FrequencyFitOptions& o) {
  if (ex.empty()) throw Error("no experiment to fit");
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  // The yaw model has a second input, the gyroscopic p q of eq. 3.23: its response is the motor
  // input's conditioned on p q (the two-input composite's first response, its partial coherence),
  // so that a p q correlated with the motors is not taken for them.
  const bool two_inputs = s.kind == ModelKind::kYaw;
  if (two_inputs && !o.references.empty())
    throw Error(ex[0].source,
                "the yaw model's response is conditioned on its second input (p q), not "
                "taken from a reference: fit it without --reference");
  // A time-domain estimate reduced to the gain with a delay (its lag below a sample, 0: Reduced,
  // model/models.h) starts the one-pole fit at half a sample, where its time constant is positive.
  ProcessModel first = start;
  if (IsReduced(start)) {
    std::vector<double> v = ParameterValues(start);  // K, tau, delay
    v[1] = ex[0].h / 2;
    first = WithParameterValues(start, v);
  }
  FrequencyFitResult out = FitOnResponse(ex, s, first, o, two_inputs);
  // A grid's start won: the response's windows were chosen for a start the data do not support.
  // The kept model is fitted again on the response whose windows follow it (the last start,
  // "refit"), so that neither the response nor the fit depends on a bad start.
  if (out.kept_start > 0 && !o.composite.time_scale) {
    FrequencyFitOptions again = o;
    again.grid_starts = 0;
    FrequencyFitResult refit = FitOnResponse(ex, s, out.model, again, two_inputs);
    refit.starts.front().origin = "refit";
    std::vector<FrequencyStart> starts = std::move(out.starts);
    starts.push_back(refit.starts.front());
    out = std::move(refit);
    out.starts = std::move(starts);
    out.kept_start = out.starts.size() - 1;
  }
  JudgeFrequencyFit(o, &out);
  // The time domain's rule for the flights' regimes, on the residual of the fitted model.
  for (const Experiment& e : ex) out.simulated.push_back(SimulateWithEstimatedInitialState(e, s, out.model));
  std::vector<FitProblem> regime;
  JudgeRegimes(ex, out.simulated, &regime, &out.warnings);
  out.problems.insert(out.problems.begin(), regime.begin(), regime.end());
  return out;
}

}  // namespace crossid
