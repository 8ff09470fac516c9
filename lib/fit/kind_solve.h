// The per-kind fit (included by kind_fit.h): the streaming problem the non-template
// Levenberg-Marquardt solves, the covariances, the fit itself. The dense Ceres reference and the
// checks the tests run are kind_reference.h, in a translation unit of their own per kind.
#pragma once

namespace crossid::fit_detail {

// The streaming path: J^T J and J^T r accumulated sample by sample from forward sensitivities (yaw:
// Jets), so no N x p Jacobian is ever stored: memory is the log's own, the cost linear in N. The
// Jets carry the delay's derivative only when it is estimated (kDelay); a fixed delay is a plain
// double, and so, through it, is the input.
template <ModelKind Kind, bool kDelay>
class StreamingProblem final : public NormalEquationProblem {
 public:
  using Tr = Traits<Kind>;
  static constexpr int NP = Tr::NP, NE = Tr::NE, ND = kDelay ? 1 : 0, D = NP + ND + NE;
  using Jet = ceres::Jet<double, D>;

  StreamingProblem(const std::vector<Experiment>& ex, const ModelStructure& s) : ex_(ex), s_(s) {}
  int size() const override { return NP + 1 + static_cast<int>(ex_.size()) * NE; }
  // The layout of x: [p (NP), delay, nu of experiment 0 (NE), nu of experiment 1, ...].
  static int NuIndex(std::size_t j, int l) { return NP + 1 + static_cast<int>(j) * NE + l; }

  // Experiment j's rows [dr/dx, r] at x into `acc` (a NormalEquations or ColouredRows).
  template <typename Acc>
  void Pass(const Eigen::VectorXd& x, std::size_t j, Acc* acc) const {
    const OutputError<Kind> oe(ex_[j], s_);
    if constexpr (!Tr::kInputOffset) {
      oe.template RunSensitivities<true, kDelay>(x.data(), x(NP), x.data() + NuIndex(j, 0), acc);
    } else {
      std::array<Jet, NP> p;
      for (int i = 0; i < NP; ++i) p[static_cast<std::size_t>(i)] = Jet(x(i), i);
      std::array<Jet, NE> nu;
      for (int l = 0; l < NE; ++l) nu[static_cast<std::size_t>(l)] = Jet(x(NuIndex(j, l)), NP + ND + l);
      const auto add = [&](std::size_t, const Jet& r) { acc->Add(r); };
      if constexpr (kDelay) {
        const Jet delay(x(NP), NP);
        oe.Run(p.data(), &delay, nu.data(), add);
      } else {
        const double delay = x(NP);
        oe.Run(p.data(), &delay, nu.data(), add);
      }
    }
  }

  // Adds experiment j's block of D x D (its shared model parameters and delay, its own nuisance)
  // to the m x m matrix M, and of its D-vector to v when not null.
  template <typename Block, typename Vec>
  static void Scatter(std::size_t j, const Block& h, const Vec* gl, Eigen::MatrixXd* M, Eigen::VectorXd* v) {
    std::array<int, D> at{};
    for (int i = 0; i < NP + ND; ++i) at[static_cast<std::size_t>(i)] = i;
    for (int l = 0; l < NE; ++l) at[static_cast<std::size_t>(NP + ND + l)] = NuIndex(j, l);
    for (int a = 0; a < D; ++a) {
      if (gl) (*v)(at[static_cast<std::size_t>(a)]) += (*gl)(a);
      for (int b = 0; b < D; ++b)
        (*M)(at[static_cast<std::size_t>(a)], at[static_cast<std::size_t>(b)]) += h(a, b);
    }
  }

  // The parameters held: the delay unless estimated, each experiment's offset unless estimated.
  std::vector<bool> Fixed() const {
    std::vector<bool> fixed(static_cast<std::size_t>(size()), false);
    fixed[static_cast<std::size_t>(NP)] = !kDelay;
    if (!s_.estimate_offsets)
      for (std::size_t j = 0; j < ex_.size(); ++j) fixed[static_cast<std::size_t>(NuIndex(j, 0))] = true;
    return fixed;
  }
  // x of (p, delay, nu) and back.
  Eigen::VectorXd Vector(const std::vector<double>& p, double delay,
                         const std::vector<std::vector<double>>& nu) const {
    Eigen::VectorXd x(size());
    for (int i = 0; i < NP; ++i) x(i) = p[static_cast<std::size_t>(i)];
    x(NP) = delay;
    for (std::size_t j = 0; j < ex_.size(); ++j)
      for (int l = 0; l < NE; ++l) x(NuIndex(j, l)) = nu[j][static_cast<std::size_t>(l)];
    return x;
  }
  void Unvector(const Eigen::VectorXd& x, std::vector<double>* p, double* delay,
                std::vector<std::vector<double>>* nu) const {
    for (int i = 0; i < NP; ++i) (*p)[static_cast<std::size_t>(i)] = x(i);
    *delay = x(NP);
    for (std::size_t j = 0; j < ex_.size(); ++j)
      for (int l = 0; l < NE; ++l) (*nu)[j][static_cast<std::size_t>(l)] = x(NuIndex(j, l));
  }

  // The cost, J^T J and J^T r at x (J = dr/dx).
  CROSSID_FLATTEN double Linearize(const Eigen::VectorXd& x, Eigen::MatrixXd* H,
                                   Eigen::VectorXd* g) const override {
    const int m = size();
    H->setZero(m, m);
    g->setZero(m);
    double sq = 0;
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      NormalEquations<D> acc;
      Pass(x, j, &acc);
      const Eigen::Matrix<double, D + 1, D + 1> full = acc.Sum();
      const Eigen::Matrix<double, D, 1> gl = full.template block<D, 1>(0, D);
      sq += full(D, D);
      Scatter(j, full.template topLeftCorner<D, D>(), &gl, H, g);
    }
    return 0.5 * sq;
  }

  // J^T J and Z^T Z (J filtered by 1 / A(q), `a` the noise model's coefficients) at x.
  CROSSID_FLATTEN void ColouredGram(const Eigen::VectorXd& x, const std::vector<double>& a,
                                    Eigen::MatrixXd* H, Eigen::MatrixXd* B) const {
    const int m = size();
    H->setZero(m, m);
    B->setZero(m, m);
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      ColouredRows<D> acc(a);
      Pass(x, j, &acc);
      const Eigen::Matrix<double, D + 1, D + 1> raw = acc.raw.Sum(), filtered = acc.filtered.Sum();
      const Eigen::Matrix<double, D, 1>* none = nullptr;
      Scatter(j, raw.template topLeftCorner<D, D>(), none, H, nullptr);
      Scatter(j, filtered.template topLeftCorner<D, D>(), none, B, nullptr);
    }
  }

 private:
  const std::vector<Experiment>& ex_;
  const ModelStructure& s_;
};

// Bounds of the streaming problem's parameters: the time constants' range, the declared bounds,
// the delay's search range; the fixed ones held.
template <ModelKind Kind, bool kDelay>
BoxConstraints StreamingBounds(const StreamingProblem<Kind, kDelay>& prob, const FitOptions& o,
                               double tau_min) {
  using Tr = Traits<Kind>;
  BoxConstraints box = BoxConstraints::Free(prob.size());
  const auto bounds = ParameterBounds(Tr::Declared(), tau_min, o.tau_max_s, o.max_delay_s);
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    box.lower(static_cast<Eigen::Index>(i)) = bounds[i].first;
    box.upper(static_cast<Eigen::Index>(i)) = bounds[i].second;
  }
  if (kDelay) {
    box.lower(Tr::NP) = 0;
    box.upper(Tr::NP) = o.max_delay_s;
  }
  box.fixed = prob.Fixed();
  return box;
}

template <ModelKind Kind, bool kDelay>
Solution SolveStreaming(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                        double tau_min, Solution st) {
  const StreamingProblem<Kind, kDelay> prob(ex, s);
  LevenbergMarquardtOptions lo;
  lo.max_iterations = o.max_iterations;
  lo.function_tolerance = kFunctionTolerance;
  lo.gradient_tolerance = kGradientTolerance;
  lo.parameter_tolerance = kParameterTolerance;
  const BoxConstraints box = StreamingBounds(prob, o, tau_min);
  const LevenbergMarquardtSummary sum =
      SolveLevenbergMarquardt(prob, prob.Vector(st.p, st.delay, st.nu), box, lo);
  prob.Unvector(sum.x, &st.p, &st.delay, &st.nu);
  st.iterations = sum.iterations;
  st.converged = sum.converged;
  st.message = sum.message;
  st.report = sum.BriefReport();
  st.cov = UnscaledCovariance(sum.H, box.fixed, Traits<Kind>::NP + (s.estimate_delay ? 1 : 0), &st.cov_ok);
  return st;
}

// The covariance with the residual's colour at the solution (covariance.h), J^T J and Z^T Z from
// one streamed pass.
template <ModelKind Kind, bool kDelay>
Eigen::MatrixXd ColouredCovarianceOf(const std::vector<Experiment>& ex, const ModelStructure& s,
                                     const Solution& sol, const NoiseModel& noise,
                                     double innovation_variance) {
  const StreamingProblem<Kind, kDelay> prob(ex, s);
  Eigen::MatrixXd H, B;
  prob.ColouredGram(prob.Vector(sol.p, sol.delay, sol.nu), noise.a, &H, &B);
  return ColouredCovariance(H, B, prob.Fixed(), Traits<Kind>::NP + (kDelay ? 1 : 0), innovation_variance);
}

// The start clamped inside the bounds, as the solvers take it.
template <ModelKind Kind>
Solution ClampedStart(const StartPoint& st, const FitOptions& o, double tau_min) {
  using Tr = Traits<Kind>;
  Solution start;
  start.p = st.p;
  start.delay = st.delay;
  start.nu = st.nu;
  const auto bounds = ParameterBounds(Tr::Declared(), tau_min, o.tau_max_s, o.max_delay_s);
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    const auto [lo, hi] = bounds[i];
    if (std::isfinite(lo) && std::isfinite(hi)) start.p[i] = std::clamp(start.p[i], lo * 1.01, hi * 0.99);
  }
  return start;
}

template <ModelKind Kind>
Solution Solve(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
               double tau_min, Solution start) {
  if (o.solver == FitSolver::kDense)
    return ReferenceOpsFor<Kind>().solve_dense(ex, s, o, tau_min, std::move(start));
  if (s.estimate_delay) return SolveStreaming<Kind, true>(ex, s, o, tau_min, std::move(start));
  return SolveStreaming<Kind, false>(ex, s, o, tau_min, std::move(start));
}

// Where the fit of the whole experiments starts. A long record's start came from its windows: the
// fit converges on them first (a few thousand samples an iteration), and the whole record's fit
// starts at that optimum with its own offsets and initial states, so its iterations are those of a
// start next to the optimum whatever the record's length.
template <ModelKind Kind>
Solution FullStart(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                   double tau_min, const WindowedStart& ws) {
  if (!ws.cut) return ClampedStart<Kind>(ws.point, o, tau_min);
  const Solution w = Solve<Kind>(ws.windows, s, o, tau_min, ClampedStart<Kind>(ws.point, o, tau_min));
  StartPoint next = ws.point;
  const auto finite = [](double v) { return std::isfinite(v); };
  if (std::all_of(w.p.begin(), w.p.end(), finite) && std::isfinite(w.delay)) {
    next.p = w.p;
    next.delay = w.delay;
  }
  next.nu.clear();
  for (const Experiment& e : ex) next.nu.push_back(LinearNuisanceOf<Kind>(e, s, next.p, next.delay));
  return ClampedStart<Kind>(next, o, tau_min);
}

// The covariances of the model's parameters and delay: the classical sigma^2 (J^T J)^-1 and the
// one corrected for the residual's colour (white residuals: the variance's correction alone).
template <ModelKind Kind>
void Covariances(const std::vector<Experiment>& ex, const ModelStructure& s, const Solution& sol,
                 const FitNoise& fn, Eigen::MatrixXd* cov, Eigen::MatrixXd* cov_white, FitResult* res) {
  const int nrep = Traits<Kind>::NP + (s.estimate_delay ? 1 : 0);
  *cov_white = Eigen::MatrixXd::Constant(nrep, nrep, std::numeric_limits<double>::quiet_NaN());
  *cov = *cov_white;
  if (!sol.cov_ok) {
    res->warnings.push_back({FitWarning::Kind::kNoCovariance,
                             "the covariance could not be computed (the parameters are not all identifiable "
                             "from this data): no uncertainties",
                             "", ""});
    return;
  }
  *cov_white = sol.cov * fn.sigma2;
  *cov = fn.noise.order() == 0 ? Eigen::MatrixXd(sol.cov * fn.innovation)
         : s.estimate_delay    ? ColouredCovarianceOf<Kind, true>(ex, s, sol, fn.noise, fn.innovation)
                               : ColouredCovarianceOf<Kind, false>(ex, s, sol, fn.noise, fn.innovation);
}

template <ModelKind Kind>
FitResult Fit(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  const double h = ex[0].h;
  const double tau_min = o.tau_min_s > 0 ? o.tau_min_s : h / 20;
  FitResult res;
  const WindowedStart ws = StartingPoint<Kind>(ex, s, o, tau_min, &res.delay_samples_searched);
  if (!std::isfinite(ws.point.cost))
    throw Error(ex[0].source, "no starting point for the fit: the data holds NaN or Inf");
  const Solution sol = Solve<Kind>(ex, s, o, tau_min, FullStart<Kind>(ex, s, o, tau_min, ws));
  std::vector<double> p = sol.p;
  const double delay = sol.delay;
  res.iterations = sol.iterations;
  res.solver_report = sol.report;
  if (!sol.converged) {
    res.problems.push_back(
        {FitProblem::Kind::kNotConverged,
         fmt::format("the fit did not converge in {} iterations ({})", res.iterations, sol.message)});
  }
  const VerdictModel vm = VerdictModelOf<Kind>(s, h, tau_min);
  AddBoundProblems(vm, p, delay, o, &res.problems);  // answers the data cannot give
  {
    const std::vector<std::string> names = Tr::NuisanceNames();
    res.offset_name = names[0];
    res.state_names.assign(names.begin() + 1, names.end());
  }
  for (const std::vector<double>& nu : sol.nu) res.initial.push_back(InitialCondition::FromPacked(nu));
  for (std::size_t j = 0; j < ex.size(); ++j)
    res.simulated.push_back(SimT<Kind>(ex[j], s, p.data(), delay, sol.nu[j].data()));
  const int free_params =
      NP + (s.estimate_delay ? 1 : 0) + static_cast<int>(ex.size()) * (NE - (s.estimate_offsets ? 0 : 1));
  const FitNoise fn =
      AnalyseFit(ex, TimeScale(Tr::Unpacked(p.data(), delay, s)), delay, free_params, o, &res);
  Eigen::MatrixXd cov, cov_white;
  Covariances<Kind>(ex, s, sol, fn, &cov, &cov_white, &res);
  if constexpr (Tr::kInterchangeablePoles) SortPolesSlowestFirst(vm, &p, &cov, &cov_white);
  SetEstimates(vm, p, delay, cov, cov_white, o, &res);
  std::vector<double> sd, sdw;
  for (const ParameterEstimate& pe : res.parameters) {
    sd.push_back(pe.std);
    sdw.push_back(pe.std_white);
  }
  res.model = Tr::Unpacked(p.data(), delay, s);
  res.model_std = Tr::Unpacked(sd.data(), s.estimate_delay ? sd.back() : std::nan(""), s);
  res.model_std_white = Tr::Unpacked(sdw.data(), s.estimate_delay ? sdw.back() : std::nan(""), s);
  AddVerdict(vm, delay, o, &res);
  return res;
}

// The optimiser's vector of `model` as `Kind` packs it.
template <ModelKind Kind>
std::vector<double> Packed(const ProcessModel& model) {
  using Tr = Traits<Kind>;
  using M = decltype(Tr::Unpacked(static_cast<const double*>(nullptr), 0.0, ModelStructure{}));
  const M* m = std::get_if<M>(&model);
  if (!m) throw Error("internal: the model is not of the structure's kind");
  std::vector<double> p(Tr::NP);
  Tr::Pack(*m, p.data());
  return p;
}

// The model fixed: the experiment's offsets and initial state by linear least squares (exact: they
// enter the output linearly), and the simulation from them.
template <ModelKind Kind>
std::vector<double> SimulateWithNuisance(const Experiment& e, const ModelStructure& s,
                                         const ProcessModel& model, std::vector<double>* nu_out) {
  const std::vector<double> p = Packed<Kind>(model);
  const double delay = DelayOf(model);
  const std::vector<double> nu = LinearNuisanceOf<Kind>(e, s, p, delay);
  if (nu_out) *nu_out = nu;
  return SimT<Kind>(e, s, p.data(), delay, nu.data());
}

// The streaming problem's cost and normal equations at x, for the check against the dense one.
template <ModelKind Kind>
double LinearizeStreaming(const std::vector<Experiment>& ex, const ModelStructure& s,
                          const Eigen::VectorXd& x, Eigen::MatrixXd* H, Eigen::VectorXd* g) {
  return s.estimate_delay ? StreamingProblem<Kind, true>(ex, s).Linearize(x, H, g)
                          : StreamingProblem<Kind, false>(ex, s).Linearize(x, H, g);
}

template <ModelKind Kind>
KindOps MakeOps() {
  return {&Fit<Kind>, &SimulateWithNuisance<Kind>, &LinearizeStreaming<Kind>};
}

}  // namespace crossid::fit_detail
