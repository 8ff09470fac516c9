// The output-error fit's non-template core: the checks of the data, the entry points (each hands
// its model kind to that kind's table, fit/kinds.h), the result's accessors. The per-kind layer is
// fit/kind_fit.h, instantiated in fit/kinds/*.cc; the solver (levenberg_marquardt.h), the start
// (start.h), the covariance (covariance.h) and the verdict (verdict.h) are their own files.
#include "fit/estimator.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <type_traits>
#include <utility>
#include <variant>

#include "common/error.h"
#include "common/numbers.h"
#include "fit/kinds.h"
#include "fit/regime_verdict.h"

namespace crossid {
namespace {

#ifdef CROSSID_FIT_KIND_COUNT
static_assert(kKindCount == CROSSID_FIT_KIND_COUNT,
              "lib/CMakeLists.txt's CROSSID_FIT_KIND_COUNT must be fit/kinds.h's kKindCount: the number of "
              "models in the ProcessModel variant plus those with a Tied packing");
#endif

// The kinds' tables, in KindAt's order.
template <std::size_t... I>
constexpr std::array<const KindOps& (*)(), sizeof...(I)> FitTables(std::index_sequence<I...>) {
  return {&OpsFor<KindAt(static_cast<int>(I))>...};
}
template <std::size_t... I>
constexpr std::array<const ReferenceOps& (*)(), sizeof...(I)> ReferenceTables(std::index_sequence<I...>) {
  return {&ReferenceOpsFor<KindAt(static_cast<int>(I))>...};
}

std::size_t TableIndex(ModelKind k) {
  const int i = KindIndex(k);
  if (i < 0) throw Error("internal: no such model kind (a tied packing of a model that has none)");
  return static_cast<std::size_t>(i);
}

// Whether the model of variant index I carries the output's offset in its initial state.
template <std::size_t... I>
bool OffsetInStateOf(int model, std::index_sequence<I...>) {
  constexpr std::array<bool, sizeof...(I)> in_state{[] {
    using M = std::variant_alternative_t<I, ProcessModel>;
    if constexpr (requires { M::kOffsetInState; }) {
      return M::kOffsetInState;
    } else {
      return false;
    }
  }()...};
  return in_state[static_cast<std::size_t>(model)];
}

// The variant index of the process model of structure s (-1: none).
template <std::size_t... I>
int ProcessIndex(ProcessStructure s, std::index_sequence<I...>) {
  int found = -1;
  (
      [&] {
        using M = std::variant_alternative_t<I, ProcessModel>;
        if constexpr (requires { M::kStructure; }) {
          if (M::kStructure == s) found = static_cast<int>(I);
        }
      }(),
      ...);
  return found;
}

constexpr auto kModelSequence = std::make_index_sequence<std::variant_size_v<ProcessModel>>{};

void CheckExcitation(const Experiment& e, const FitOptions& o) {
  const std::span<const double> u = e.u;
  double mean = 0;
  for (double v : u) mean += v;
  mean /= static_cast<double>(u.size());
  double sq = 0, dsq = 0;
  for (std::size_t k = 0; k < u.size(); ++k) {
    sq += (u[k] - mean) * (u[k] - mean);
    if (k) dsq += (u[k] - u[k - 1]) * (u[k] - u[k - 1]);
  }
  const double rms = std::sqrt(sq / static_cast<double>(u.size()));
  // White noise of std s has first differences of std s sqrt(2): an upper bound of the noise.
  const double noise = std::sqrt(dsq / std::max<double>(1.0, static_cast<double>(u.size() - 1)) / 2.0);
  if (rms < o.min_excitation || rms < 2.0 * noise) {
    throw Error(e.source,
                fmt::format("{}: {:.4f} RMS, below the noise: no {} excitation in {:.1f}-{:.1f} s (fly a "
                            "sweep on this channel, or choose a window that holds one)",
                            e.input_name, rms, e.excitation, e.t0, e.t1));
  }
}

}  // namespace

std::vector<double> InitialCondition::Packed() const {
  std::vector<double> p{offset};
  p.insert(p.end(), state.begin(), state.end());
  return p;
}

InitialCondition InitialCondition::FromPacked(const std::vector<double>& packed) {
  InitialCondition c;
  if (packed.empty()) return c;
  c.offset = packed[0];
  c.state.assign(packed.begin() + 1, packed.end());
  return c;
}

std::vector<double> SimulateWithEstimatedInitialState(const Experiment& e, const ModelStructure& s,
                                                      const ProcessModel& model, InitialCondition* ic) {
  if (IsReduced(model)) {  // a one-pole model with its time constant 0: the gain with a delay
    ModelStructure gain = s;
    gain.kind = KindOf<ProcessP0<>>();
    return SimulateWithEstimatedInitialState(e, gain, Reduced(model), ic);
  }
  if (OffsetInInitialState(s.kind) && s.estimate_offsets) {
    ModelStructure without = s;
    without.estimate_offsets = false;
    return SimulateWithEstimatedInitialState(e, without, model, ic);
  }
  std::vector<double> nu;
  std::vector<double> y = OpsOf(s.kind).simulate_with_nuisance(e, s, model, ic ? &nu : nullptr);
  if (ic) *ic = InitialCondition::FromPacked(nu);
  return y;
}

bool CheckResidualJacobians(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                            double delay, const InitialCondition& initial, double* err) {
  return ReferenceOpsOf(s.kind).check_jacobians(e, s, model, delay, initial.Packed(), err);
}

bool CheckStreamingNormalEquations(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                                   double delay, const InitialCondition& initial, double* err) {
  return ReferenceOpsOf(s.kind).check_normal_equations(e, s, model, delay, initial.Packed(), err);
}

bool FitOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(max_delay_s >= 0)) return fail("the delay search range must be >= 0 s");
  if (!(tau_max_s > 0) || tau_min_s < 0 || (tau_min_s > 0 && tau_min_s >= tau_max_s))
    return fail("bad time-constant bounds");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (min_fit_percent && !(*min_fit_percent <= 100)) return fail("the minimum fit must be at most 100 %");
  if (!(confidence > 0.5 && confidence < 1)) return fail("the confidence must lie in (0.5, 1), e.g. 0.99");
  if (!(max_model_error >= 0 && max_model_error <= 100))
    return fail("the largest model error must be 0..100 % of the output");
  if (!(max_relative_std > 0)) return fail("the largest relative std must be positive");
  return true;
}

const char* FitProblem::Test() const {
  switch (kind) {
    case Kind::kNotConverged:
      return "converged";
    case Kind::kAtLowerBound:
    case Kind::kAtUpperBound:
      return "bounds";
    case Kind::kDelayAtRangeEnd:
      return "delay-range";
    case Kind::kBelowMinimumFit:
      return "min-fit";
    case Kind::kWrongSign:
      return "sign";
    case Kind::kInputDependent:
      return "independence";
    case Kind::kUndetermined:
      return "determined";
    case Kind::kAboveMaximumCost:
      return "max-cost";
    case Kind::kNotOneRegime:
      return "regime";
  }
  return "";
}

double FitResult::Value(const std::string& name) const {
  for (const ParameterEstimate& p : parameters) {
    if (p.name == name) return p.value;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

double FitResult::Std(const std::string& name) const {
  for (const ParameterEstimate& p : parameters) {
    if (p.name == name) return p.std;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

std::string FitResult::BriefReport() const {
  std::string s;
  for (const ParameterEstimate& p : parameters) {
    s += fmt::format("{}{} {:.6g} +- {:.3g}", s.empty() ? "" : ", ", p.name, p.value, p.std);
  }
  s += fmt::format("; fit {:.1f} %, {} iterations; {}", fit_percent, iterations,
                   IsUsable() ? "usable" : "not usable: " + problems.front().message);
  return s;
}

double Rms(std::span<const double> v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? 0 : std::sqrt(s / static_cast<double>(v.size()));
}

double FitPercent(std::span<const double> y, std::span<const double> yhat) {
  double mean = 0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(y.size());
  double num = 0, den = 0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    num += (y[k] - yhat[k]) * (y[k] - yhat[k]);
    den += (y[k] - mean) * (y[k] - mean);
  }
  return den > 0 ? 100.0 * (1.0 - std::sqrt(num / den)) : -std::numeric_limits<double>::infinity();
}

void RequireCompleteSamples(const Experiment& e) {
  for (const auto* sig : {&e.y, &e.u}) {
    if (std::all_of(sig->begin(), sig->end(), [](double v) { return std::isfinite(v); })) continue;
    // Say where the longest complete stretch is, so the user can cut to it.
    std::size_t best_a = 0, best_n = 0, a = 0;
    for (std::size_t k = 0; k <= sig->size(); ++k) {
      const bool ok = k < sig->size() && std::isfinite(e.y[k]) && std::isfinite(e.u[k]);
      if (!ok) {
        if (k - a > best_n) {
          best_n = k - a;
          best_a = a;
        }
        a = k + 1;
      }
    }
    const char* which = sig == &e.y ? "output" : "input";
    if (best_n == 0) throw Error(e.source, fmt::format("the {} has no complete sample in the window", which));
    const double first = e.t0 + static_cast<double>(best_a) * e.h;
    const double last = e.t0 + static_cast<double>(best_a + best_n - 1) * e.h;
    throw Error(e.source,
                fmt::format("the {} has missing (nan) samples in the window: cut them out; the longest "
                            "complete stretch is {:.2f}-{:.2f} s (the window {})",
                            which, first, last, RangeTextInside(first, last, e.h)));
  }
}

namespace {

// A one-pole fit whose time constant came out below one sample without the data determining it:
// verdict.cc's BelowOneSample warns so only for the models that reduce (VerdictModel::reduces_to_gain,
// which kind_fit.h sets for FirstOrderRate and P1; any other model's such lag is a refusal), so the
// warning alone says so.
bool ReducesToGain(const FitResult& r) {
  return std::any_of(r.warnings.begin(), r.warnings.end(),
                     [](const FitWarning& w) { return w.kind == FitWarning::Kind::kBelowOneSample; });
}

// The same data fitted as the gain with a delay the one-pole model reduces to (P0, its delay
// estimated or fixed as the first order's), with that fit's own uncertainties and verdict, and the
// model given back in the declared type with its time constant 0 (Reduced, model/models.h): K and
// the delay are what the data determine; the lag below a sample is not written as a number.
FitResult FitAsGainWithDelay(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                             const FitResult& full) {
  ModelStructure gain = s;
  gain.kind = KindOf<ProcessP0<>>();
  FitResult r = FitProcessModel(ex, gain, o);
  const std::vector<ParameterInfo> declared = DeclaredParameters(full.model);  // K, tau, delay
  const std::string delay_name(declared.back().name);
  auto in_declared = [&](const ProcessModel& p0, double tau) {
    const std::vector<double> v = ParameterValues(p0);  // K, Td
    return WithParameterValues(full.model, {v[0], tau, v[1]});
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.model = in_declared(r.model, 0.0);
  r.model_std = in_declared(r.model_std, nan);
  r.model_std_white = in_declared(r.model_std_white, nan);
  for (ParameterEstimate& p : r.parameters)
    if (p.name == ProcessP0<>::kDelayName) p.name = delay_name;
  const ParameterEstimate& tau = full.parameters[1];
  r.warnings.insert(
      r.warnings.begin(),
      {FitWarning::Kind::kBelowOneSample,
       fmt::format(
           "{} = {:.3g} ms +- {:.2g} ms is below one sample ({:.3g} ms) and not determined by the "
           "data: the output follows the input within a sample, so the model is the gain{} it reduces "
           "to ({} = 0), fitted as such",
           tau.name, 1000 * tau.value, 1000 * tau.std, 1000 * ex[0].h,
           s.estimate_delay ? " with a delay" : "", tau.name),
       tau.name, ""});
  return r;
}

}  // namespace

FitResult FitProcessModel(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  if (ex.empty()) throw Error("no experiment to fit");
  for (const auto& e : ex) {
    if (e.u.size() != e.y.size() || (!e.w.empty() && e.w.size() != e.y.size())) {
      throw Error(e.source, "internal: input and output lengths differ");
    }
    if (e.y.size() < 20)
      throw Error(e.source, fmt::format("{} samples are too few to identify a model", e.y.size()));
    if (std::abs(e.h - ex[0].h) > 1e-9 * ex[0].h) {
      throw Error(e.source,
                  fmt::format("sampled every {} s, the first experiment every {} s: resample them to one "
                              "rate",
                              e.h, ex[0].h));
    }
    RequireCompleteSamples(e);
    CheckExcitation(e, o);
  }
  if (s.kind == ModelKind::kYaw && !(s.yaw.Jzz > 0 && s.yaw.K_v > 0 && s.yaw.tau_f > 0)) {
    throw Error("the yaw model needs Jzz, K_v and tau_f from the vehicle file");
  }
  if (OffsetInInitialState(s.kind) && s.estimate_offsets) {
    ModelStructure without = s;  // the integrator's initial state is the output's offset
    without.estimate_offsets = false;
    return FitProcessModel(ex, without, o);
  }
  FitResult res = OpsOf(s.kind).fit(ex, s, o);
  if (ReducesToGain(res)) return FitAsGainWithDelay(ex, s, o, res);
  // A segment that is not one regime comes first: the other problems follow from it.
  std::vector<FitProblem> regime;
  JudgeRegimes(ex, res.simulated, &regime, &res.warnings);
  res.problems.insert(res.problems.begin(), regime.begin(), regime.end());
  return res;
}

ModelKind ProcessKind(ProcessStructure s) {
  const int i = ProcessIndex(s, kModelSequence);
  if (i < 0)
    throw Error(fmt::format("internal: process structure {} is not a model of ProcessModel", Name(s)));
  return {i, false};
}

bool OffsetInInitialState(ModelKind k) { return OffsetInStateOf(k.model, kModelSequence); }

const KindOps& OpsOf(ModelKind k) {
  static constexpr auto tables = FitTables(std::make_index_sequence<kKindCount>{});
  return tables[TableIndex(k)]();
}

const ReferenceOps& ReferenceOpsOf(ModelKind k) {
  static constexpr auto tables = ReferenceTables(std::make_index_sequence<kKindCount>{});
  return tables[TableIndex(k)]();
}

}  // namespace crossid
