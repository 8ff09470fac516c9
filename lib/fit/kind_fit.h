// The per-kind layer of the output-error fit: what must know the model's type at compile time (its
// simulation, sensitivities and the linear least squares of the start), each a short template that
// hands the rest to the non-template parts (start.h, levenberg_marquardt.h, covariance.h,
// verdict.h). Included only by lib/fit/kinds/*.cc: each instantiates it for one kind, so the kinds
// compile in parallel and an edit to one model rebuilds one file.
#pragma once

#include <ceres/jet.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "common/dot.h"
#include "common/error.h"
#include "fit/covariance.h"
#include "fit/kinds.h"
#include "fit/levenberg_marquardt.h"
#include "fit/normal_equations.h"
#include "fit/output_error.h"
#include "fit/start.h"
#include "fit/verdict.h"

namespace crossid::fit_detail {

// Both solvers stop on the same tolerances (Ceres' meanings): tight enough that the optimum is
// found to 6 digits whichever path finds it; the iterations near the optimum are cheap.
constexpr double kFunctionTolerance = 1e-14, kGradientTolerance = 1e-14, kParameterTolerance = 1e-12;

template <ModelKind Kind>
VerdictModel VerdictModelOf(const ModelStructure& s, double h, double tau_min) {
  constexpr bool kReduces = Kind == ModelKind::kFirstOrder || Kind == KindOf<ProcessP1<>>();
  return {Traits<Kind>::Declared(), Traits<Kind>::DelayName(), s.estimate_delay, h, tau_min, kReduces};
}

// The start's grid: at each time constant of the grid and each delay, the parameters that enter
// linearly (gain, offsets, initial state) by least squares.
template <ModelKind Kind>
class GridStart {
 public:
  using Tr = Traits<Kind>;
  static constexpr int NS = Tr::NS, NP = Tr::NP, NE = Tr::NE;
  // The yaw model's way (its gain d scales a state, its offset is the input's): the start regresses
  // on its base, free and offset responses; the others' gain scales the input's response.
  static constexpr bool kYaw = Tr::kInputOffset;

  GridStart(const std::vector<Experiment>& ex, const ModelStructure& s) : ex_(ex), s_(s), E_(ex.size()) {
    per_exp_ = (kYaw ? 2 : NS) + (s.estimate_offsets ? 1 : 0);
    cols_ = 1 + static_cast<int>(E_) * per_exp_;
    free_.resize(E_);
    base_.resize(E_);
    offset_.resize(E_);
    resp_.resize(E_);
    step_.resize(E_);
    if constexpr (!kYaw) {
      for (std::size_t j = 0; j < E_; ++j) {
        base_[j].assign(ex[j].y.size(), 0.0);
        offset_[j].assign(ex[j].y.size(), 1.0);
      }
      // The inputs of the shifted-response trick, made once: u - u[0] and the constant u[0].
      if (Shifted()) {
        for (std::size_t j = 0; j < E_; ++j) {
          Experiment v;
          v.h = ex[j].h;
          v.y = std::vector<double>(ex[j].y.size(), 0.0);
          const double u0 = ex[j].u[0];
          std::vector<double> du(ex[j].u.size());
          for (std::size_t k = 0; k < du.size(); ++k) du[k] = ex[j].u[k] - u0;
          v.u = std::move(du);
          deviation_.push_back(v);
          v.u = std::vector<double>(ex[j].u.size(), u0);
          constant_.push_back(std::move(v));
        }
      }
    }
  }

  StartPoint Run(const std::vector<double>& taus, const std::vector<double>& delays) {
    best_ = StartPoint{};
    for (double tau : taus) {
      std::vector<double> p(NP, 0.0);
      if constexpr (requires { Tr::Shape::GridShape(0.0, p.data()); }) {
        Tr::Shape::GridShape(tau, p.data());
      } else {
        for (int i : Tr::TimeConstants()) p[static_cast<std::size_t>(i)] = tau;
      }
      FreeResponses(p);
      if (Shifted()) {
        ShiftedDelays(p, delays);
      } else {
        GeneralDelays(p, delays);
      }
    }
    SpreadPoles();
    return best_;
  }

 private:
  bool Shifted() const { return !kYaw && (s_.estimate_delay || s_.fixed_delay == 0); }

  void SimInto(const Experiment& e, const std::vector<double>& pp, double dl, const std::vector<double>& nn,
               std::vector<double>* out) const {
    out->resize(e.y.size());
    OutputError<Kind>(e, s_).Simulate(pp.data(), &dl, nn.data(), out->data());
  }

  // Responses that do not depend on the delay: the initial state's free responses (and yaw's
  // base and offset responses).
  void FreeResponses(const std::vector<double>& p) {
    for (std::size_t j = 0; j < E_; ++j) {
      std::vector<double> p0 = p, nu(NE, 0.0);
      if constexpr (kYaw) {
        // base: d = 0 (only the known coupling); free: d = 1 with r0 = 1 or Omega0 = 1;
        // offset: d = 1, input offset 1 (its coefficient is -d b).
        p0[0] = 0;
        base_[j] = SimT<Kind>(ex_[j], s_, p0.data(), 0, nu.data());
        p0[0] = 1;
        const std::vector<double> ref = SimT<Kind>(ex_[j], s_, p0.data(), 0, nu.data());
        free_[j].clear();
        for (int i = 0; i <= 2; ++i) {
          std::vector<double> n1 = nu;
          n1[static_cast<std::size_t>(i)] = 1;
          std::vector<double> r = SimT<Kind>(ex_[j], s_, p0.data(), 0, n1.data());
          for (std::size_t k = 0; k < r.size(); ++k) r[k] -= ref[k];
          if (i == 0) {
            offset_[j] = std::move(r);
          } else {
            free_[j].push_back(std::move(r));
          }
        }
      } else {
        p0[0] = 0;  // zero gain: the input has no effect
        free_[j].resize(NS);
        for (int i = 0; i < NS; ++i) {
          std::vector<double> n1 = nu;
          n1[static_cast<std::size_t>(1 + i)] = 1;
          SimInto(ex_[j], p0, 0, n1, &free_[j][static_cast<std::size_t>(i)]);
        }
      }
    }
  }

  // The unit-gain response to the input delayed by n whole samples is, by linearity and time
  // invariance, u[0] times the step response plus the response to u - u[0] shifted by n samples:
  // two simulations per time constant serve every delay. Only the gain's column depends on the
  // delay, so the rest of the normal equations is formed once.
  void ShiftedDelays(const std::vector<double>& p, const std::vector<double>& delays) {
    const double h = ex_[0].h;
    for (std::size_t j = 0; j < E_; ++j) {
      std::vector<double> p1 = p, nu(NE, 0.0);
      p1[0] = 1;
      SimInto(deviation_[j], p1, 0, nu, &resp_[j]);
      SimInto(constant_[j], p1, 0, nu, &step_[j]);
    }
    Eigen::MatrixXd G0 = Eigen::MatrixXd::Zero(cols_, cols_);
    Eigen::VectorXd b0 = Eigen::VectorXd::Zero(cols_);
    double yy = 0;
    std::vector<std::vector<const double*>> colp(E_);
    for (std::size_t j = 0; j < E_; ++j) {
      const int c0 = 1 + static_cast<int>(j) * per_exp_;
      for (int i = 0; i < NS; ++i) colp[j].push_back(free_[j][static_cast<std::size_t>(i)].data());
      if (s_.estimate_offsets) colp[j].push_back(offset_[j].data());
      const std::size_t n = ex_[j].y.size();
      for (std::size_t a = 0; a < colp[j].size(); ++a) {
        b0(c0 + static_cast<int>(a)) = Dot(colp[j][a], ex_[j].y.data(), n);
        for (std::size_t b = 0; b <= a; ++b) {
          G0(c0 + static_cast<int>(a), c0 + static_cast<int>(b)) =
              G0(c0 + static_cast<int>(b), c0 + static_cast<int>(a)) = Dot(colp[j][a], colp[j][b], n);
        }
      }
      yy += Dot(ex_[j].y.data(), ex_[j].y.data(), n);
    }
    std::vector<double> g;
    for (double delay : delays) {
      const auto shift = static_cast<std::size_t>(std::lround(delay / h));
      Eigen::MatrixXd G = G0;
      Eigen::VectorXd bv = b0;
      double gg = 0, gy = 0;
      for (std::size_t j = 0; j < E_; ++j) {
        const std::size_t n = ex_[j].y.size();
        g.resize(n);
        for (std::size_t k = 0; k < n; ++k) g[k] = step_[j][k] + (k >= shift ? resp_[j][k - shift] : 0.0);
        const int c0 = 1 + static_cast<int>(j) * per_exp_;
        for (std::size_t a = 0; a < colp[j].size(); ++a)
          G(0, c0 + static_cast<int>(a)) = G(c0 + static_cast<int>(a), 0) = Dot(g.data(), colp[j][a], n);
        gg += Dot(g.data(), g.data(), n);
        gy += Dot(g.data(), ex_[j].y.data(), n);
      }
      G(0, 0) = gg;
      bv(0) = gy;
      const Eigen::VectorXd beta = SolveScaledNormalEquations(G, bv);
      Consider(p, delay, beta, yy - 2 * beta.dot(bv) + beta.dot(G * beta));
    }
  }

  // Any delay (and the yaw model): the regression on the simulated columns, by QR.
  void GeneralDelays(const std::vector<double>& p, const std::vector<double>& delays) {
    std::size_t total = 0;
    for (const auto& e : ex_) total += e.y.size();
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(total), cols_);
    Eigen::VectorXd Y(static_cast<Eigen::Index>(total));
    for (double delay : delays) {
      std::size_t row = 0;
      for (std::size_t j = 0; j < E_; ++j) {
        std::vector<double> p1 = p, nu(NE, 0.0);
        p1[0] = 1;
        const std::vector<double> g = SimT<Kind>(ex_[j], s_, p1.data(), delay, nu.data());
        const std::span<const double> y = ex_[j].y;
        const int c0 = 1 + static_cast<int>(j) * per_exp_;
        for (std::size_t k = 0; k < g.size(); ++k, ++row) {
          const auto r = static_cast<Eigen::Index>(row);
          X(r, 0) = g[k] - base_[j][k];
          for (std::size_t i = 0; i < free_[j].size(); ++i) X(r, c0 + static_cast<int>(i)) = free_[j][i][k];
          if (s_.estimate_offsets) X(r, c0 + static_cast<int>(free_[j].size())) = offset_[j][k];
          Y(r) = y[k] - base_[j][k];
        }
      }
      double cost = 0;
      const Eigen::VectorXd beta = SolveLeastSquares(X, Y, &cost);
      Consider(p, delay, beta, cost);
    }
  }

  // Keeps (p with gain beta(0), delay, the experiments' linear parameters) when it is the best start
  // so far. The columns are [gain, per experiment: free responses..., offset].
  void Consider(const std::vector<double>& p, double delay, const Eigen::VectorXd& beta, double cost) {
    if (!(cost < best_.cost) || !beta.allFinite()) return;
    best_.cost = cost;
    best_.p = p;
    best_.p[0] = beta(0);
    best_.delay = delay;
    best_.nu.assign(E_, std::vector<double>(NE, 0.0));
    for (std::size_t j = 0; j < E_; ++j) {
      const int c0 = 1 + static_cast<int>(j) * per_exp_;
      auto& n = best_.nu[j];
      if constexpr (kYaw) {
        const double d = beta(0);
        const double safe = std::abs(d) > 1e-12 ? d : 1e-12;
        n[1] = beta(c0);                                         // r0
        n[2] = beta(c0 + 1) / safe;                              // (d Omega0) / d
        n[0] = s_.estimate_offsets ? beta(c0 + 2) / safe : 0.0;  // (d b) / d
      } else {
        for (int i = 0; i < NS; ++i) n[static_cast<std::size_t>(1 + i)] = beta(c0 + i);
        n[0] = s_.estimate_offsets ? beta(c0 + NS) : 0.0;
      }
    }
  }

  // Breaks the symmetry of a start with equal poles so they can separate.
  void SpreadPoles() {
    if constexpr (Tr::kInterchangeablePoles) {
      if (best_.p.empty()) return;  // no finite start: the caller says so
      constexpr std::array<double, 3> spread{1.25, 0.8, 0.64};
      std::size_t n = 0;
      for (int i : Tr::TimeConstants()) best_.p[static_cast<std::size_t>(i)] *= spread[n++];
    }
  }

  const std::vector<Experiment>& ex_;
  const ModelStructure& s_;
  std::size_t E_;
  int per_exp_ = 0, cols_ = 0;
  // Buffers reused for every time constant (fresh big allocations cost page faults).
  std::vector<std::vector<std::vector<double>>> free_;
  std::vector<std::vector<double>> base_, offset_, resp_, step_;
  std::vector<Experiment> deviation_, constant_;
  StartPoint best_;
};

// Each experiment's offsets and initial state that fit it best with the model (p, delay) fixed:
// they enter the output linearly, so one streamed pass from nu = 0 with the derivatives in them
// alone (r = r(0) + J nu exactly) and a small least squares give them exactly, storing nothing of
// length N (the output-offset models by their sensitivity pass, yaw by Jets).
template <ModelKind Kind>
std::vector<double> LinearNuisanceOf(const Experiment& e, const ModelStructure& s,
                                     const std::vector<double>& p, double delay) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  const OutputError<Kind> oe(e, s);
  const std::vector<double> zero(NE, 0.0);
  NormalEquations<NE> acc;
  if constexpr (!Tr::kInputOffset) {
    oe.template RunSensitivities<false, false>(p.data(), delay, zero.data(), &acc);
  } else {
    using Jet = ceres::Jet<double, NE>;
    std::array<Jet, NP> pj;
    for (int i = 0; i < NP; ++i) pj[static_cast<std::size_t>(i)] = Jet(p[static_cast<std::size_t>(i)]);
    std::array<Jet, NE> nj;
    for (int l = 0; l < NE; ++l) nj[static_cast<std::size_t>(l)] = Jet(0.0, l);
    oe.Run(pj.data(), &delay, nj.data(), [&](std::size_t, const Jet& r) { acc.Add(r); });
  }
  const Eigen::Matrix<double, NE + 1, NE + 1> full = acc.Sum();
  const int first = s.estimate_offsets ? 0 : 1;  // the offset is fixed at 0 otherwise
  const int m = NE - first;
  const Eigen::MatrixXd G = full.topLeftCorner(NE, NE).bottomRightCorner(m, m);
  const Eigen::VectorXd b = -full.col(NE).segment(first, m);
  const Eigen::VectorXd beta = SolveMinimumNorm(G, b);
  std::vector<double> nu(NE, 0.0);
  for (int c = 0; c < m; ++c) nu[static_cast<std::size_t>(first + c)] = beta.allFinite() ? beta(c) : 0.0;
  return nu;
}

// The starting point: the grid on at most kStartSamples of each experiment (its best-excited
// windows), the delays searched coarse-then-fine (start.h). When an experiment was cut to windows,
// the point is the windows' (their own offsets and initial states), and FullStart takes it on to
// the whole experiments.
struct WindowedStart {
  StartPoint point;                 // on `windows` when cut, else on the experiments
  bool cut = false;                 // an experiment was longer than kStartSamples
  std::vector<Experiment> windows;  // what the grid saw
};

template <ModelKind Kind>
WindowedStart StartingPoint(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                            double tau_min, int* delays_searched) {
  WindowedStart out;
  bool& cut = out.cut;
  std::vector<Experiment>& win = out.windows;
  for (const auto& e : ex) {
    cut = cut || e.y.size() > kStartSamples;
    for (Experiment& w : StartWindows(e, kStartSamples, kStartParts)) win.push_back(std::move(w));
  }
  const double h = ex[0].h;
  // A model without time constants (yaw, a pure gain) has one grid point.
  const std::vector<double> taus = Traits<Kind>::TimeConstants().empty()
                                       ? std::vector<double>{0.0}
                                       : TimeConstantGrid(tau_min, o.tau_max_s, h);
  GridStart<Kind> grid(win, s);
  StartPoint st;
  if (s.estimate_delay) {
    const int nmax = static_cast<int>(std::floor(o.max_delay_s / h + 1e-9));
    st = SearchDelays(
        nmax, h, [&](const std::vector<double>& delays) { return grid.Run(taus, delays); }, delays_searched);
  } else {
    const std::vector<double> delays = DelayGrid(s, o, h);
    *delays_searched = static_cast<int>(delays.size());
    st = grid.Run(taus, delays);
  }
  out.point = std::move(st);
  return out;
}

// What a solver returns: the optimum, how it got there, and the unscaled covariance (J^T J)^-1 of
// the model parameters and the delay (when estimated).
struct Solution {
  std::vector<double> p;
  double delay = 0;
  std::vector<std::vector<double>> nu;
  int iterations = 0;
  bool converged = false;
  std::string message, report;
  Eigen::MatrixXd cov;
  bool cov_ok = false;
};

}  // namespace crossid::fit_detail

#include "fit/kind_solve.h"
