// The per-kind reference path: the dense Ceres solver (automatic differentiation over whole
// trajectories, an N x p Jacobian per evaluation, DENSE_QR, ceres::Covariance) that the streaming
// path is tested against (FitSolver::kDense), and the checks of the Jacobians against finite
// differences and of the streamed normal equations against the dense ones. Included by
// lib/fit/kinds/*_reference.cc, one per kind.
#pragma once

#include <ceres/ceres.h>

#include "fit/kind_fit.h"
#include "fit/solver.h"

namespace crossid::fit_detail {

// ceres::Covariance of the dense problem at its solution: the model's parameters and the delay.
template <ModelKind Kind>
void DenseCovariance(const ModelStructure& s, ceres::Problem* problem, Solution* sol) {
  constexpr int NP = Traits<Kind>::NP;
  Solution& st = *sol;
  std::vector<double>& p = st.p;
  double& delay = st.delay;
  const int nrep = NP + (s.estimate_delay ? 1 : 0);
  st.cov = Eigen::MatrixXd::Constant(nrep, nrep, std::numeric_limits<double>::quiet_NaN());
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  co.num_threads = 1;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{p.data(), p.data()}};
  if (s.estimate_delay) {
    blocks.push_back({p.data(), &delay});
    blocks.push_back({&delay, &delay});
  }
  if (covariance.Compute(blocks, problem)) {
    st.cov_ok = true;
    std::vector<double> cpp(NP * NP);
    covariance.GetCovarianceBlock(p.data(), p.data(), cpp.data());
    for (int a = 0; a < NP; ++a)
      for (int b = 0; b < NP; ++b) st.cov(a, b) = cpp[static_cast<std::size_t>(a * NP + b)];
    if (s.estimate_delay) {
      std::vector<double> cpd(NP);
      double cdd = 0;
      covariance.GetCovarianceBlock(p.data(), &delay, cpd.data());
      covariance.GetCovarianceBlock(&delay, &delay, &cdd);
      for (int a = 0; a < NP; ++a) st.cov(a, NP) = st.cov(NP, a) = cpd[static_cast<std::size_t>(a)];
      st.cov(NP, NP) = cdd;
    }
  }
}

// The dense path: Ceres with automatic differentiation over whole trajectories (an N x p
// Jacobian per evaluation, DENSE_QR) and ceres::Covariance. Kept as the reference the streaming
// path is tested against (FitSolver::kDense).
template <ModelKind Kind>
Solution SolveDense(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                    double tau_min, Solution st) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  std::vector<double>& p = st.p;
  double& delay = st.delay;
  std::vector<std::vector<double>>& nu = st.nu;
  ceres::Problem problem;
  for (std::size_t j = 0; j < ex.size(); ++j) {
    const int n = static_cast<int>(ex[j].y.size());
    auto* cost = new ceres::AutoDiffCostFunction<OutputError<Kind>, ceres::DYNAMIC, NP, 1, NE>(
        new OutputError<Kind>(ex[j], s), n);
    problem.AddResidualBlock(cost, nullptr, p.data(), &delay, nu[j].data());
    if (!s.estimate_offsets) problem.SetManifold(nu[j].data(), new ceres::SubsetManifold(NE, {0}));
  }
  const auto bounds = ParameterBounds(Tr::Declared(), tau_min, o.tau_max_s, o.max_delay_s);
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    if (std::isfinite(bounds[i].first))
      problem.SetParameterLowerBound(p.data(), static_cast<int>(i), bounds[i].first);
    if (std::isfinite(bounds[i].second))
      problem.SetParameterUpperBound(p.data(), static_cast<int>(i), bounds[i].second);
  }
  if (s.estimate_delay) {
    problem.SetParameterLowerBound(&delay, 0, 0.0);
    problem.SetParameterUpperBound(&delay, 0, o.max_delay_s);
  } else {
    problem.SetParameterBlockConstant(&delay);
  }
  ceres::Solver::Options so = QuietSolverOptions();
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = kFunctionTolerance;
  so.gradient_tolerance = kGradientTolerance;
  so.parameter_tolerance = kParameterTolerance;
  so.num_threads = 1;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  st.iterations = static_cast<int>(sum.iterations.size());
  st.report = sum.BriefReport();
  st.message = sum.message;
  st.converged = sum.IsSolutionUsable() && sum.termination_type != ceres::NO_CONVERGENCE;
  DenseCovariance<Kind>(s, &problem, &st);
  return st;
}

template <ModelKind Kind>
bool CheckJacobians(const Experiment& e, const ModelStructure& s, const ProcessModel& model, double delay,
                    std::vector<double> nu, double* err) {
  using Tr = Traits<Kind>;
  std::vector<double> p = Packed<Kind>(model);
  const int n = static_cast<int>(e.y.size());
  ceres::AutoDiffCostFunction<OutputError<Kind>, ceres::DYNAMIC, Tr::NP, 1, Tr::NE> cost(
      new OutputError<Kind>(e, s), n);
  std::vector<double*> blocks = {p.data(), &delay, nu.data()};
  const std::vector<int> sizes = {Tr::NP, 1, Tr::NE};
  std::vector<std::vector<double>> jac(3);
  std::vector<double*> jp(3);
  for (int b = 0; b < 3; ++b) {
    jac[static_cast<std::size_t>(b)].resize(static_cast<std::size_t>(n * sizes[static_cast<std::size_t>(b)]));
    jp[static_cast<std::size_t>(b)] = jac[static_cast<std::size_t>(b)].data();
  }
  std::vector<double> r(static_cast<std::size_t>(n)), rp(r.size()), rm(r.size());
  cost.Evaluate(blocks.data(), r.data(), jp.data());
  // Central differences, step 1e-6 relative (1e-8 absolute near zero).
  *err = 0;
  for (int b = 0; b < 3; ++b) {
    for (int c = 0; c < sizes[static_cast<std::size_t>(b)]; ++c) {
      double& x = blocks[static_cast<std::size_t>(b)][c];
      const double x0 = x, step = std::max(1e-8, 1e-6 * std::abs(x0));
      x = x0 + step;
      cost.Evaluate(blocks.data(), rp.data(), nullptr);
      x = x0 - step;
      cost.Evaluate(blocks.data(), rm.data(), nullptr);
      x = x0;
      double scale = 0;
      for (int k = 0; k < n; ++k)
        scale = std::max(scale, std::abs(jac[static_cast<std::size_t>(b)][static_cast<std::size_t>(
                                    k * sizes[static_cast<std::size_t>(b)] + c)]));
      for (int k = 0; k < n; ++k) {
        const double num = (rp[static_cast<std::size_t>(k)] - rm[static_cast<std::size_t>(k)]) / (2 * step);
        const double ad = jac[static_cast<std::size_t>(b)]
                             [static_cast<std::size_t>(k * sizes[static_cast<std::size_t>(b)] + c)];
        *err = std::max(*err, std::abs(num - ad) / std::max(scale, 1e-12));
      }
    }
  }
  return *err < 1e-5;
}

template <ModelKind Kind>
bool CheckNormalEquations(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                          double delay, std::vector<double> nu, double* err) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE, M = NP + 1 + NE;
  std::vector<double> p = Packed<Kind>(model);
  const int n = static_cast<int>(e.y.size());
  ceres::AutoDiffCostFunction<OutputError<Kind>, ceres::DYNAMIC, NP, 1, NE> cost(new OutputError<Kind>(e, s),
                                                                                 n);
  const std::vector<double*> blocks = {p.data(), &delay, nu.data()};
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> jp(n, NP), jn(n, NE);
  Eigen::VectorXd jd(n);
  Eigen::VectorXd r(n);
  std::array<double*, 3> jac = {jp.data(), jd.data(), jn.data()};
  cost.Evaluate(blocks.data(), r.data(), jac.data());
  Eigen::MatrixXd J(n, M);
  J << jp, jd, jn;
  const Eigen::MatrixXd Href = J.transpose() * J;
  const Eigen::VectorXd gref = J.transpose() * r;
  Eigen::VectorXd x(M);
  for (int i = 0; i < NP; ++i) x(i) = p[static_cast<std::size_t>(i)];
  x(NP) = delay;
  for (int l = 0; l < NE; ++l) x(NP + 1 + l) = nu[static_cast<std::size_t>(l)];
  const std::vector<Experiment> ex = {e};
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  const double c = OpsFor<Kind>().linearize(ex, s, x, &H, &g);
  const double rr = r.squaredNorm();
  *err = std::abs(c - 0.5 * rr) / std::max(0.5 * rr, 1e-300);
  for (int a = 0; a < M; ++a) {
    if (a == NP && !s.estimate_delay) continue;
    *err = std::max(*err, std::abs(g(a) - gref(a)) / std::max(std::sqrt(Href(a, a) * rr), 1e-300));
    for (int b = 0; b < M; ++b) {
      if (b == NP && !s.estimate_delay) continue;
      *err = std::max(*err,
                      std::abs(H(a, b) - Href(a, b)) / std::max(std::sqrt(Href(a, a) * Href(b, b)), 1e-300));
    }
  }
  return *err < 1e-9;
}

template <ModelKind Kind>
ReferenceOps MakeReferenceOps() {
  return {&SolveDense<Kind>, &CheckJacobians<Kind>, &CheckNormalEquations<Kind>};
}

}  // namespace crossid::fit_detail
