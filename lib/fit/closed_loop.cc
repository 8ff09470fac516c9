#include "fit/closed_loop.h"

#include <ceres/jet.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "common/error.h"
#include "fit/covariance.h"
#include "fit/levenberg_marquardt.h"
#include "fit/verdict.h"
#include "model/lti.h"

namespace crossid {
namespace {

// The record's excitation from outside the loop: the injection where there is one, else the reference.
const Samples& Excitation(const ClosedLoopExperiment& e) {
  return e.injection.empty() ? e.reference : e.injection;
}

// The loop's interval against the record's: the controller (and the plant with it) runs `substeps`
// loops per logged sample (a Betaflight PID at 4 kHz logged at 250 Hz: 16), 1 when they are one.
int Substeps(const ClosedLoopExperiment& e, const LinearLoopController& c) {
  const double ratio = e.data.h / c.h;
  const int m = static_cast<int>(std::lround(ratio));
  if (m < 1 || std::abs(ratio - m) > 1e-6 * ratio)
    throw Error(e.data.source, fmt::format("the record's interval {:g} ms is not a whole number of the "
                                           "controller's loops ({:g} ms)",
                                           e.data.h * 1e3, c.h * 1e3));
  return m;
}

// A record the loop can be run on: a whole number of the controller's loops a sample, its command,
// reference and injection as long as its output.
void CheckRecord(const ClosedLoopExperiment& e, const LinearLoopController& c) {
  Substeps(e, c);
  const std::size_t n = e.data.y.size();
  if (e.data.u.size() != n || e.reference.size() != n || (!e.injection.empty() && e.injection.size() != n))
    throw Error(e.data.source, "the command, reference and injection are not all as long as the output");
}

// The controller's matrices without their zeros (a firmware's PID has a few dozen entries of its 13 x
// 13), for the loop's inner product at every substep.
struct SparseController {
  struct Entry {
    int row, col;
    double value;
  };
  std::vector<Entry> A, B, C, D;  // B, D: col 0 the reference, 1 the output
  explicit SparseController(const LinearLoopController& c) {
    const auto take = [](const Eigen::MatrixXd& m, std::vector<Entry>* out) {
      for (int i = 0; i < m.rows(); ++i)
        for (int j = 0; j < m.cols(); ++j)
          if (m(i, j) != 0) out->push_back({i, j, m(i, j)});
    };
    take(c.A, &A);
    take(c.B, &B);
    take(c.C, &C);
    take(c.D, &D);
  }
};

// The closed loop of plant S and the linear controller, on the scalar T (double, or Jets for the
// normal equations): per sample the output estimate and the command, handed to `sample(k, yhat, u)`.
// nu = [the controller's free initial states, the plant's initial state]. No output offset: a loop with
// integral action holds the measured output at its reference whatever the sensor's offset (the plant
// settles at the reference less it), so the output cannot tell the offset; the firmware has removed the
// gyro's bias before its controller reads it. With several loops per sample the reference is
// interpolated linearly between its samples (a smoothed setpoint) and the injection held (a digital
// command), and the controller reads the plant's output at every loop.
template <ProcessStructure S, typename T, typename F>
void RunLoop(const ClosedLoopExperiment& e, const LinearLoopController& c, const Process<T, S>& m,
             const T& delay, const T* nu, F&& sample) {
  using M = Process<T, S>;
  constexpr int NS = M::kStates;
  const int sub = Substeps(e, c);
  const double hs = c.h;  // the loop's interval
  const SparseController sc(c);
  Eigen::Matrix<T, NS, NS> A;
  Eigen::Matrix<T, NS, 1> B;
  m.StateSpace(&A, &B);
  const FohDiscrete<T, NS, 1> d = DiscretiseFoh<T, NS, 1>(A, B, hs);  // held: g0 alone
  const double loops = ScalarValue(delay) / hs;
  const int whole = static_cast<int>(std::floor(loops));
  const T f = delay / hs - T(static_cast<double>(whole));
  const int nf = c.free_states(), nc = c.states();
  const T* free = nu;
  const T* x0 = nu + nf;
  // The controller's state before sample 0, X0 [r0; y0; free].
  std::vector<T> xc(static_cast<std::size_t>(nc), T(0.0)), next(xc.size());
  for (int i = 0; i < nc; ++i) {
    T v = T(c.X0(i, 0) * e.reference[0] + c.X0(i, 1) * e.data.y[0]);
    for (int j = 0; j < nf; ++j) v += c.X0(i, 2 + j) * free[j];
    xc[static_cast<std::size_t>(i)] = v;
  }
  Eigen::Matrix<T, NS, 1> x;
  for (int i = 0; i < NS; ++i) x(i) = x0[i];
  // The commands of the last whole + 2 loops; before the record, the logged command's first value.
  const std::size_t ring = static_cast<std::size_t>(whole) + 2;
  std::vector<T> hist(ring, T(e.data.u[0]));
  const std::size_t n = e.data.y.size();
  // The record's signals as spans, read a sample at a time below.
  const std::span<const double> reference = e.reference, injection = e.injection;
  std::size_t loop = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double r0 = reference[k], r1 = k + 1 < n ? reference[k + 1] : r0;
    const double inj = injection.empty() ? 0.0 : injection[k];
    for (int s = 0; s < sub; ++s, ++loop) {
      const T yhat = x(0);
      const T r(r0 + (r1 - r0) * s / sub);
      const T v[2] = {r, yhat};
      T u(inj);
      for (const auto& en : sc.D) u += en.value * v[en.col];
      for (const auto& en : sc.C) u += en.value * xc[static_cast<std::size_t>(en.col)];
      std::fill(next.begin(), next.end(), T(0.0));
      for (const auto& en : sc.B) next[static_cast<std::size_t>(en.row)] += en.value * v[en.col];
      for (const auto& en : sc.A)
        next[static_cast<std::size_t>(en.row)] += en.value * xc[static_cast<std::size_t>(en.col)];
      std::swap(xc, next);
      hist[loop % ring] = u;
      // The plant's input over this loop: the command `whole` loops back, and the fraction f of the one
      // before (the delay as the open-loop fit applies it).
      const auto at = [&](std::size_t back) -> T {
        return back > loop ? T(e.data.u[0]) : hist[(loop - back) % ring];
      };
      const T ud =
          (T(1.0) - f) * at(static_cast<std::size_t>(whole)) + f * at(static_cast<std::size_t>(whole) + 1);
      if (s == 0) sample(k, yhat, u);
      x = d.phi * x + d.g0 * ud;
    }
  }
}

template <ProcessStructure S>
class ClosedLoopProblem : public NormalEquationProblem {
 public:
  using M = Process<double, S>;
  static constexpr int NP = M::kShape, NS = M::kStates;
  // The most parameters one record's residual depends on: the plant's, its delay, the controller's free
  // initial states (two at most: an integrator and an attitude) and the plant's initial state.
  static constexpr int kFree = 2, kLocal = NP + 1 + kFree + NS;
  using Jet = ceres::Jet<double, kLocal>;

  // One controller per record, or one for all; the output's residual weighted by wy and the command's by wu
  // (0: the indirect method's output error alone; both: the joint input-output method's).
  ClosedLoopProblem(const std::vector<ClosedLoopExperiment>& ex, const std::vector<LinearLoopController>& c,
                    double wy = 1, double wu = 0)
      : ex_(ex), c_(c), wy_(std::sqrt(wy)), wu_(std::sqrt(wu)) {
    if (c.empty() || (c.size() != 1 && c.size() != ex.size()))
      throw Error("internal: one controller per closed-loop record, or one for all");
    for (const LinearLoopController& k : c)
      if (k.free_states() != c[0].free_states())
        throw Error("the records' controllers differ in their free initial states: fit each on its own");
    ne_ = c[0].free_states() + NS;
    if (c[0].free_states() > kFree)
      throw Error("internal: a controller with more than two free initial states");
  }
  int size() const override { return NP + 1 + static_cast<int>(ex_.size()) * ne_; }
  int nuisances() const { return ne_; }

  double Linearize(const Eigen::VectorXd& x, Eigen::MatrixXd* H, Eigen::VectorXd* g) const override {
    return Accumulate(x, nullptr, H, g, nullptr);
  }
  // How each residual's Jacobian rows enter B: filtered by its noise model A(q) (a1..an; none: white) and
  // scaled (covariance.h: B = sum scale Z^T Z).
  struct Colour {
    const std::vector<double>* ar = nullptr;
    double scale = 1;
    bool used = false;  ///< the residual enters B
  };
  // Also B = Z^T Z, Z the Jacobian's rows filtered by the noise model A(q) (covariance.h).
  double Accumulate(const Eigen::VectorXd& x, const std::vector<double>* ar, Eigen::MatrixXd* H,
                    Eigen::VectorXd* g, Eigen::MatrixXd* Bz) const {
    return Accumulate(x, Colour{ar, 1, ar != nullptr}, Colour{}, H, g, Bz);
  }
  double Accumulate(const Eigen::VectorXd& x, const Colour& cy, const Colour& cu, Eigen::MatrixXd* H,
                    Eigen::VectorXd* g, Eigen::MatrixXd* Bz) const {
    const int n = size();
    H->setZero(n, n);
    g->setZero(n);
    if (Bz) Bz->setZero(n, n);
    double cost = 0;
    const int local = NP + 1 + ne_;
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      std::vector<int> map;
      const std::vector<Jet> v = LocalJets(j, x, &map);
      const Process<Jet, S> m = Process<Jet, S>::Unpack(v.data(), v[NP]);
      Eigen::Matrix<double, kLocal, kLocal> h = Eigen::Matrix<double, kLocal, kLocal>::Zero(), b = h;
      Eigen::Matrix<double, kLocal, 1> gl = Eigen::Matrix<double, kLocal, 1>::Zero();
      // z = J / A(q): e[k] + a1 e[k-1] + ... = w[k], so the rows are shaped as the noise is.
      struct Filter {
        const Colour& c;
        std::vector<Eigen::Matrix<double, kLocal, 1>> past;
        void Add(std::size_t k, const Eigen::Matrix<double, kLocal, 1>& row,
                 Eigen::Matrix<double, kLocal, kLocal>* b) {
          const std::size_t order = c.ar ? c.ar->size() : 0;
          Eigen::Matrix<double, kLocal, 1> z = row;
          for (std::size_t i = 1; i <= order && i <= k; ++i)
            z -= (*c.ar)[i - 1] * past[(k - i) % (order + 1)];
          past[k % (order + 1)] = z;
          b->noalias() += c.scale * z * z.transpose();
        }
      };
      const auto rows = [](const Colour& c) {
        return std::vector<Eigen::Matrix<double, kLocal, 1>>((c.ar ? c.ar->size() : 0) + 1,
                                                             Eigen::Matrix<double, kLocal, 1>::Zero());
      };
      Filter fy{cy, rows(cy)}, fu{cu, rows(cu)};
      const bool colour_y = Bz && cy.used, colour_u = Bz && cu.used;
      const std::span<const double> y = ex_[j].data.y, ul = ex_[j].data.u;
      RunLoop<S>(ex_[j], Of(j), m, v[NP], v.data() + NP + 1,
                 [&](std::size_t k, const Jet& yhat, const Jet& u) {
                   const Jet r = wy_ * (yhat - y[k]);
                   cost += 0.5 * r.a * r.a;
                   gl += r.a * r.v;
                   h.noalias() += r.v * r.v.transpose();
                   if (colour_y) fy.Add(k, r.v, &b);
                   if (wu_ > 0) {
                     const Jet q = wu_ * (u - ul[k]);
                     cost += 0.5 * q.a * q.a;
                     gl += q.a * q.v;
                     h.noalias() += q.v * q.v.transpose();
                     if (colour_u) fu.Add(k, q.v, &b);
                   }
                 });
      for (int a = 0; a < local; ++a) {
        const int ga = map[static_cast<std::size_t>(a)];
        (*g)(ga) += gl(a);
        for (int c = 0; c < local; ++c) {
          (*H)(ga, map[static_cast<std::size_t>(c)]) += h(a, c);
          if (Bz) (*Bz)(ga, map[static_cast<std::size_t>(c)]) += b(a, c);
        }
      }
    }
    return cost;
  }

  // The joint method's meat: the sum of the per-sample scores' products, g_k = e_y[k] z_y[k] + e_u[k]
  // z_u[k] (each residual and its Jacobian row filtered by its own noise model A(q), so that the scores
  // are near white), with their products up to `lags` samples apart (Bartlett-weighted): the output's and
  // the command's residuals are not independent (the logged command holds the controller's answer to
  // the output's noise), which a sum of the two streams' own terms would miss.
  Eigen::MatrixXd Scores(const Eigen::VectorXd& x, const std::vector<double>& ar_y,
                         const std::vector<double>& ar_u, int lags) const {
    const int n = size();
    Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(n, n);
    const int local = NP + 1 + ne_;
    using Row = Eigen::Matrix<double, kLocal, 1>;
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      std::vector<int> map;
      const std::vector<Jet> v = LocalJets(j, x, &map);
      const Process<Jet, S> m = Process<Jet, S>::Unpack(v.data(), v[NP]);
      Eigen::Matrix<double, kLocal, kLocal> b = Eigen::Matrix<double, kLocal, kLocal>::Zero();
      // e[k] + a1 e[k-1] + ... = w[k]: the residual whitened by A(q), its Jacobian row filtered by 1 / A(q)
      // (covariance.h's Z), so that sum z w = sum J e and each stream's scores are near white.
      struct Whiten {
        const std::vector<double>& a;
        std::vector<double> past_e;
        std::vector<Eigen::Matrix<double, kLocal, 1>> past_z;
        std::size_t k = 0;
        Eigen::Matrix<double, kLocal, 1> Next(const Jet& r) {
          const std::size_t order = a.size(), slots = order + 1;
          double w = r.a;
          Eigen::Matrix<double, kLocal, 1> z = r.v;
          for (std::size_t i = 1; i <= order && i <= k; ++i) {
            w += a[i - 1] * past_e[(k - i) % slots];
            z -= a[i - 1] * past_z[(k - i) % slots];
          }
          past_e[k % slots] = r.a;
          past_z[k % slots] = z;
          ++k;
          return w * z;
        }
      };
      const auto whiten = [](const std::vector<double>& a) {
        return Whiten{a, std::vector<double>(a.size() + 1, 0.0),
                      std::vector<Eigen::Matrix<double, kLocal, 1>>(
                          a.size() + 1, Eigen::Matrix<double, kLocal, 1>::Zero())};
      };
      Whiten wy = whiten(ar_y), wu = whiten(ar_u);
      const std::size_t ring = static_cast<std::size_t>(lags) + 1;
      std::vector<Row> recent(ring, Row::Zero());
      const std::span<const double> y = ex_[j].data.y, ul = ex_[j].data.u;
      RunLoop<S>(
          ex_[j], Of(j), m, v[NP], v.data() + NP + 1, [&](std::size_t k, const Jet& yhat, const Jet& u) {
            const Row g = wy.Next(wy_ * (yhat - y[k])) + wu.Next(wu_ * (u - ul[k]));
            // The lagged products through the Bartlett-weighted sum of the past scores: two outer
            // products a sample, not two a lag.
            Row past = Row::Zero();
            for (std::size_t l = 1; l < ring && l <= k; ++l)
              past += (1 - static_cast<double>(l) / static_cast<double>(ring)) * recent[(k - l) % ring];
            b.noalias() += g * g.transpose() + g * past.transpose() + past * g.transpose();
            recent[k % ring] = g;
          });
      for (int a = 0; a < local; ++a)
        for (int c = 0; c < local; ++c)
          meat(map[static_cast<std::size_t>(a)], map[static_cast<std::size_t>(c)]) += b(a, c);
    }
    return meat;
  }

  // The cost 0.5 |y - yhat|^2 at x, simulated in doubles (what ranking the starts needs; a Jet pass
  // would carry the derivatives too).
  double Cost(const Eigen::VectorXd& x) const {
    const M m = M::Unpack(x.data(), x(NP));
    double cost = 0;
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      const double* nu = x.data() + NP + 1 + static_cast<int>(j) * ne_;
      const std::span<const double> y = ex_[j].data.y, ul = ex_[j].data.u;
      RunLoop<S>(ex_[j], Of(j), m, x(NP), nu, [&](std::size_t k, double yhat, double u) {
        cost += 0.5 * wy_ * wy_ * (yhat - y[k]) * (yhat - y[k]) + 0.5 * wu_ * wu_ * (u - ul[k]) * (u - ul[k]);
      });
    }
    return cost;
  }

  // The simulation in doubles at x: per record the output and the command.
  std::vector<ClosedLoopSimulation> Simulate(const Eigen::VectorXd& x) const {
    std::vector<ClosedLoopSimulation> out;
    const M m = M::Unpack(x.data(), x(NP));
    for (std::size_t j = 0; j < ex_.size(); ++j) {
      ClosedLoopSimulation s;
      const double* nu = x.data() + NP + 1 + static_cast<int>(j) * ne_;
      RunLoop<S>(ex_[j], Of(j), m, x(NP), nu, [&](std::size_t, double yhat, double u) {
        s.y.push_back(yhat);
        s.u.push_back(u);
      });
      out.push_back(std::move(s));
    }
    return out;
  }

 private:
  const LinearLoopController& Of(std::size_t j) const { return c_.size() == 1 ? c_[0] : c_[j]; }
  // Record j's parameters as Jets (the plant's, its delay, the record's own initial states), and where
  // each sits in the problem's vector.
  std::vector<Jet> LocalJets(std::size_t j, const Eigen::VectorXd& x, std::vector<int>* map) const {
    const int local = NP + 1 + ne_;
    map->assign(static_cast<std::size_t>(local), 0);
    for (int i = 0; i <= NP; ++i) (*map)[static_cast<std::size_t>(i)] = i;
    for (int i = 0; i < ne_; ++i)
      (*map)[static_cast<std::size_t>(NP + 1 + i)] = NP + 1 + static_cast<int>(j) * ne_ + i;
    std::vector<Jet> v(static_cast<std::size_t>(local));
    for (int i = 0; i < local; ++i)
      v[static_cast<std::size_t>(i)] = Jet(x((*map)[static_cast<std::size_t>(i)]), i);
    return v;
  }
  const std::vector<ClosedLoopExperiment>& ex_;
  const std::vector<LinearLoopController>& c_;
  double wy_ = 1, wu_ = 0;  // the residuals' weights' square roots
  int ne_ = 0;
};

// The nuisances (the controller's free states, the plant's initial state) at fixed plant parameters: they
// enter the output linearly, so one Gauss-Newton step on them alone is their least-squares value.
template <ProcessStructure S>
void SolveNuisances(const ClosedLoopProblem<S>& prob, Eigen::VectorXd* x) {
  constexpr int NP = ClosedLoopProblem<S>::NP;
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  prob.Linearize(*x, &H, &g);
  const int n = prob.size() - NP - 1;
  if (n <= 0) return;
  const Eigen::MatrixXd Hn = H.bottomRightCorner(n, n);
  const Eigen::VectorXd step = Hn.completeOrthogonalDecomposition().solve(-g.tail(n));
  if (step.allFinite()) x->tail(n) += step;
}

constexpr std::size_t kWindow = 5000;
// The joint method's scores: their products counted up to this many samples apart (fit/closed_loop.h).
constexpr int kScoreLags = 40;

// Samples [begin, begin + n) of a record, as a record of its own (its initial states its own).
ClosedLoopExperiment Window(const ClosedLoopExperiment& e, std::size_t begin, std::size_t n) {
  ClosedLoopExperiment w;
  const auto cut = [&](const Samples& v) { return v.Sub(begin, n); };  // (an empty one stays empty)
  w.data.source = e.data.source;
  w.data.h = e.data.h;
  w.data.t0 = e.data.t0 + static_cast<double>(begin) * e.data.h;
  w.data.t1 = w.data.t0 + static_cast<double>(n - 1) * e.data.h;
  w.data.u = cut(e.data.u);
  w.data.y = cut(e.data.y);
  w.data.input_name = e.data.input_name;
  w.reference = cut(e.reference);
  w.injection = cut(e.injection);
  w.reference_name = e.reference_name;
  w.injection_name = e.injection_name;
  return w;
}

template <ProcessStructure S>
ClosedLoopResult Fit(const std::vector<ClosedLoopExperiment>& ex, const std::vector<LinearLoopController>& c,
                     const ModelStructure& s, const FitOptions& o, const ClosedLoopOptions& cl) {
  using M = Process<double, S>;
  constexpr int NP = M::kShape, NS = M::kStates;
  const double h = ex[0].data.h;  // the log's sample interval: the verdict's "one sample", the bounds'
  const double tau_min = o.tau_min_s > 0 ? o.tau_min_s : h / 20;
  ClosedLoopResult out;
  // The direct method first: the comparison the report shows, and the closed-loop fit's first start.
  // On strongly closed-loop data it may not be possible at all (the command is the D term's noise).
  {
    std::vector<Experiment> direct;
    for (const ClosedLoopExperiment& e : ex) direct.push_back(e.data);
    try {
      out.direct = FitProcessModel(direct, s, o);
      out.direct_fitted = true;
    } catch (const Error& err) {
      out.direct_error = err.what();
    }
  }
  const ClosedLoopProblem<S> prob(ex, c);
  const int ne = prob.nuisances();
  std::vector<ParameterInfo> declared(M::kParameters.begin(), M::kParameters.end());
  declared.push_back({M::kDelayName, "s", ParameterRole::kDelay});
  const auto bounds = ParameterBounds(declared, tau_min, o.tau_max_s, o.max_delay_s);
  BoxConstraints box = BoxConstraints::Free(prob.size());
  for (int i = 0; i <= NP; ++i) {
    box.lower(i) = bounds[static_cast<std::size_t>(i)].first;
    box.upper(i) = bounds[static_cast<std::size_t>(i)].second;
  }
  box.fixed[NP] = !s.estimate_delay;
  // Starts: the direct fit's plant, and its time constants halved and doubled (on strongly closed-loop
  // data the direct estimate leans towards the controller's inverse); without a direct fit, a grid of
  // time constants and gains about the output's spread over the command's. Each is the plant's
  // parameters and delay; a problem's vector adds its records' initial states.
  std::vector<std::vector<double>> starts;  // [p..., delay]
  const auto clamp_start = [&](std::vector<double> p, double delay) {
    p.push_back(s.estimate_delay ? delay : s.fixed_delay);
    for (int i = 0; i <= NP; ++i) {
      auto& v = p[static_cast<std::size_t>(i)];
      if (std::isfinite(box.lower(i)) && std::isfinite(box.upper(i)))
        v = std::clamp(v, box.lower(i) + 0.01 * std::abs(box.lower(i)), box.upper(i) * 0.99);
    }
    return p;
  };
  const auto shaped = [&](const std::vector<double>& p, double scale) {
    std::vector<double> q = p;
    for (int i = 1; i < NP; ++i)
      if (declared[static_cast<std::size_t>(i)].role == ParameterRole::kTimeConstant)
        q[static_cast<std::size_t>(i)] *= scale;
    return q;
  };
  if (out.direct_fitted) {
    std::vector<double> p0(NP);
    std::get<M>(out.direct.model).Pack(p0.data());
    const double delay0 = DelayOf(std::get<M>(out.direct.model));
    for (const double scale : {1.0, 0.5, 2.0}) starts.push_back(clamp_start(shaped(p0, scale), delay0));
  }
  {
    double su = 0, sy = 0, mu = 0, my = 0, n = 0;
    for (const ClosedLoopExperiment& e : ex)
      for (std::size_t k = 0; k < e.data.y.size(); ++k, ++n) {
        mu += e.data.u[k];
        my += e.data.y[k];
      }
    mu /= n;
    my /= n;
    for (const ClosedLoopExperiment& e : ex)
      for (std::size_t k = 0; k < e.data.y.size(); ++k) {
        su += (e.data.u[k] - mu) * (e.data.u[k] - mu);
        sy += (e.data.y[k] - my) * (e.data.y[k] - my);
      }
    const double ratio = su > 0 ? std::sqrt(sy / su) : 1.0;
    for (const double tau : {0.02, 0.1, 0.5}) {
      std::vector<double> p(NP, tau);
      M::GridShape(tau, p.data());
      for (const double gain : {cl.grid_gain_sign, 10 * cl.grid_gain_sign}) {
        // An integrator's gain is per second: the ratio over its time scale.
        p[0] = ratio * gain * (M::kIntegrates ? 1.0 / tau : 1.0);
        starts.push_back(clamp_start(p, 2 * h));
      }
    }
  }
  // A problem's vector for a start: the plant's, its delay, each record's initial states by least
  // squares (the plant at rest at the record's first output to begin with).
  const auto vector_of = [&](const ClosedLoopProblem<S>& pr, const std::vector<ClosedLoopExperiment>& recs,
                             const std::vector<double>& st) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(pr.size());
    for (int i = 0; i <= NP; ++i) x(i) = st[static_cast<std::size_t>(i)];
    for (std::size_t j = 0; j < recs.size(); ++j)
      x(NP + 1 + static_cast<int>(j) * ne + (ne - NS)) = recs[j].data.y[0];
    SolveNuisances<S>(pr, &x);
    return x;
  };
  LevenbergMarquardtOptions lo;
  lo.max_iterations = o.max_iterations;
  // Each start's cost; the solver from the three best, and from the direct fit's own (the one the
  // closed-loop fit most often refines) when it is not among them.
  const auto best_of = [&](const ClosedLoopProblem<S>& pr, const std::vector<ClosedLoopExperiment>& recs) {
    BoxConstraints b = BoxConstraints::Free(pr.size());
    b.lower.head(NP + 1) = box.lower.head(NP + 1);
    b.upper.head(NP + 1) = box.upper.head(NP + 1);
    b.fixed[NP] = box.fixed[NP];
    struct Ranked {
      double cost;
      std::size_t index;
      Eigen::VectorXd x;
    };
    std::vector<Ranked> ranked;
    for (std::size_t i = 0; i < starts.size(); ++i) {
      Eigen::VectorXd x = vector_of(pr, recs, starts[i]);
      if (!x.allFinite()) continue;
      const double cost = pr.Cost(x);
      if (std::isfinite(cost)) ranked.push_back({cost, i, std::move(x)});
    }
    std::stable_sort(ranked.begin(), ranked.end(),
                     [](const Ranked& a, const Ranked& c) { return a.cost < c.cost; });
    LevenbergMarquardtSummary best;
    best.final_cost = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < ranked.size(); ++i) {
      if (i >= 3 && !(out.direct_fitted && ranked[i].index == 0)) continue;
      ++out.starts;
      const LevenbergMarquardtSummary sum = SolveLevenbergMarquardt(pr, ranked[i].x, b, lo);
      if (std::isfinite(sum.final_cost) && sum.final_cost < best.final_cost) best = sum;
    }
    return best;
  };
  // A long record (over 40 000 samples in all, each record 22 500 or more; btfl_001's 130 s at 250 Hz is
  // not: from windows its fit ended 0.14 ms of delay away, half a PID loop, and took longer):
  // the starts are solved on windows of it first (four of 5 000 samples a record, one in each quarter,
  // each with its own initial states), and the whole record's fit starts from the best: one solve of the
  // whole record instead of three (a 10-minute 2 kHz flight: 11.6 s before, 2.0 s).
  std::size_t samples = 0;
  for (const ClosedLoopExperiment& e : ex) samples += e.data.y.size();
  LevenbergMarquardtSummary best;
  const bool long_records = std::all_of(ex.begin(), ex.end(), [](const ClosedLoopExperiment& e) {
    return e.data.y.size() >= 4 * kWindow + kWindow / 2;
  });
  if (samples > 8 * kWindow && long_records) {
    std::vector<ClosedLoopExperiment> windows;
    std::vector<LinearLoopController> wc;  // each window's controller, its record's
    for (std::size_t j = 0; j < ex.size(); ++j) {
      const std::size_t n = ex[j].data.y.size();
      for (std::size_t q = 0; q < 4; ++q) {
        const std::size_t begin = q * (n / 4) + (n / 4 - kWindow) / 2;
        windows.push_back(Window(ex[j], begin, kWindow));
        wc.push_back(c.size() == 1 ? c[0] : c[j]);
      }
    }
    const ClosedLoopProblem<S> wp(windows, wc);
    const LevenbergMarquardtSummary w = best_of(wp, windows);
    if (std::isfinite(w.final_cost)) {
      const std::vector<double> st(w.x.data(), w.x.data() + NP + 1);
      ++out.starts;
      best = SolveLevenbergMarquardt(prob, vector_of(prob, ex, st), box, lo);
    } else {
      best.final_cost = std::numeric_limits<double>::infinity();
    }
  } else {
    best = best_of(prob, ex);
  }
  if (!std::isfinite(best.final_cost))
    throw Error(ex[0].data.source,
                "the closed loop could not be simulated from any start (the plant with this "
                "controller is unstable there): no closed-loop fit");
  // The estimate at a solution of `pr` (the indirect problem, or the joint one with its weights): its
  // simulation, verdict and covariance, into `res` and the result's loop fields.
  const auto judge = [&](const LevenbergMarquardtSummary& best, const ClosedLoopProblem<S>& pr, bool joint,
                         FitResult& res) {
    const Eigen::VectorXd& x = best.x;
    out.simulated_command.clear();
    out.free_initial.clear();
    res.iterations = best.iterations;
    res.solver_report = best.BriefReport();
    if (!best.converged)
      res.problems.push_back({FitProblem::Kind::kNotConverged,
                              fmt::format("the closed-loop fit did not converge in {} iterations ({})",
                                          best.iterations, best.message)});
    std::vector<double> p(x.data(), x.data() + NP);
    const double delay = x(NP);
    const VerdictModel vm{std::vector<ParameterInfo>(M::kParameters.begin(), M::kParameters.end()),
                          std::string(M::kDelayName),
                          s.estimate_delay,
                          h,
                          tau_min,
                          false};
    AddBoundProblems(vm, p, delay, o, &res.problems);
    // The simulation, and what the verdict reads: the residual against the loop's excitation.
    const std::vector<ClosedLoopSimulation> sims = pr.Simulate(x);
    // A loop that diverges with the best plant found (a controller that is not the one that flew, a
    // gain's sign): no estimate to judge.
    for (std::size_t j = 0; j < ex.size(); ++j) {
      double ymax = 0, shat = 0;
      for (double v : ex[j].data.y) ymax = std::max(ymax, std::abs(v));
      for (double v : sims[j].y) shat = std::isfinite(v) ? std::max(shat, std::abs(v)) : INFINITY;
      if (!(shat <= 100 * ymax + 1))
        throw Error(
            ex[j].data.source,
            fmt::format(
                "the loop through this controller diverges with every plant tried (its output reaches "
                "{:.3g} where the flight's stays within {:.3g}): is the controller the one that flew?",
                shat, ymax));
    }
    std::vector<Experiment> judged;
    std::vector<double> all_u, all_e, all_uhat;
    for (std::size_t j = 0; j < ex.size(); ++j) {
      Experiment e = ex[j].data;
      e.u = Excitation(ex[j]);
      e.input_name = ex[j].injection.empty() ? ex[j].reference_name : ex[j].injection_name;
      judged.push_back(std::move(e));
      res.simulated.push_back(sims[j].y);
      out.simulated_command.push_back(sims[j].u);
      const double* nu = x.data() + NP + 1 + static_cast<int>(j) * ne;
      InitialCondition ic;
      const int nf = c[0].free_states();
      out.free_initial.emplace_back(nu, nu + nf);
      ic.state.assign(nu + nf, nu + nf + NS);
      res.initial.push_back(ic);
      for (std::size_t i = 0; i < sims[j].y.size(); ++i) {
        all_u.push_back(ex[j].data.u[i]);
        all_e.push_back(ex[j].data.y[i] - sims[j].y[i]);
        all_uhat.push_back(sims[j].u[i]);
      }
    }
    out.free_names = c[0].free_names;
    out.command_fit_percent = FitPercent(all_u, all_uhat);
    // How the logged command reacts to the noise the closed-loop fit leaves: the residual tests' feedback
    // measure (fit/residuals.h) of that residual against the command.
    out.command_reacts_to_noise_percent = AnalyseResiduals(all_e, all_u, 25, o.confidence).feedback_percent;
    res.offset_name = "";  // none estimated (RunLoop)
    for (int i = 0; i < NS; ++i) res.state_names.push_back(fmt::format("x{}", i));
    const int free_params = NP + (s.estimate_delay ? 1 : 0) + static_cast<int>(ex.size()) * ne;
    const ProcessModel model = M::Unpack(p.data(), delay);
    const FitNoise fn = AnalyseFit(judged, TimeScale(model), delay, free_params, o, &res);
    ReadAsExternalExcitation(&res.residuals);
    // Covariances over the plant's parameters and delay (the nuisances marginalised by the inverse).
    const int nrep = NP + (s.estimate_delay ? 1 : 0);
    Eigen::MatrixXd cov = Eigen::MatrixXd::Constant(nrep, nrep, std::numeric_limits<double>::quiet_NaN());
    Eigen::MatrixXd cov_white = cov;
    {
      Eigen::MatrixXd H, Bz;
      Eigen::VectorXd g;
      if (joint) {
        // The joint input-output method's: each residual's rows filtered by its own noise model, weighted
        // by its weight and innovation variance (covariance.h: C B C).
        std::vector<std::vector<double>> eu;
        for (std::size_t j = 0; j < ex.size(); ++j) {
          eu.emplace_back();
          for (std::size_t i = 0; i < sims[j].u.size(); ++i)
            eu.back().push_back(ex[j].data.u[i] - sims[j].u[i]);
        }
        std::vector<const std::vector<double>*> segs;
        for (const auto& v : eu) segs.push_back(&v);
        const NoiseModel nu = FitNoiseModel(segs);
        pr.Linearize(x, &H, &g);
        Bz = pr.Scores(x, fn.noise.a, nu.a, kScoreLags);
      } else {
        pr.Accumulate(x, fn.noise.order() > 0 ? &fn.noise.a : nullptr, &H, &g, &Bz);
      }
      // The delay's row and column are dropped when it is fixed; the model's parameters come first.
      std::vector<bool> fixed(static_cast<std::size_t>(pr.size()), false);
      fixed[NP] = !s.estimate_delay;
      bool ok = false;
      const Eigen::MatrixXd unscaled = UnscaledCovariance(H, fixed, nrep, &ok);
      if (ok) {
        cov_white = unscaled * (joint ? 1.0 : fn.sigma2);
        cov = joint                   ? ColouredCovariance(H, Bz, fixed, nrep, 1.0)
              : fn.noise.order() == 0 ? Eigen::MatrixXd(unscaled * fn.innovation)
                                      : ColouredCovariance(H, Bz, fixed, nrep, fn.innovation);
      } else {
        res.warnings.push_back(
            {FitWarning::Kind::kNoCovariance,
             "the covariance could not be computed (the parameters are not all identifiable "
             "from this data): no uncertainties",
             "", ""});
      }
    }
    if constexpr (M::kInterchangeablePoles) SortPolesSlowestFirst(vm, &p, &cov, &cov_white);
    SetEstimates(vm, p, delay, cov, cov_white, o, &res);
    std::vector<double> sd, sdw;
    for (const ParameterEstimate& pe : res.parameters) {
      sd.push_back(pe.std);
      sdw.push_back(pe.std_white);
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    res.model = M::Unpack(p.data(), delay);
    res.model_std = M::Unpack(sd.data(), s.estimate_delay ? sd.back() : nan);
    res.model_std_white = M::Unpack(sdw.data(), s.estimate_delay ? sdw.back() : nan);
    AddVerdict(vm, delay, o, &res);
  };
  judge(best, prob, false, out.fit);
  if (cl.joint_input_output) {
    // The joint input-output method: the command's residual beside the output's, each weighted by the
    // inverse of its variance at the indirect fit (then at the joint one's), from the indirect estimate.
    out.indirect = out.fit;
    LevenbergMarquardtSummary joint = best;
    double wy = 1, wu = 0;
    for (int pass = 0; pass < 2; ++pass) {
      const std::vector<ClosedLoopSimulation> at = prob.Simulate(joint.x);
      double sy = 0, su = 0, n = 0;
      for (std::size_t j = 0; j < ex.size(); ++j)
        for (std::size_t i = 0; i < at[j].y.size(); ++i, ++n) {
          sy += (ex[j].data.y[i] - at[j].y[i]) * (ex[j].data.y[i] - at[j].y[i]);
          su += (ex[j].data.u[i] - at[j].u[i]) * (ex[j].data.u[i] - at[j].u[i]);
        }
      if (!(sy > 0) || !(su > 0)) break;
      wy = n / sy;
      wu = n / su;
      const ClosedLoopProblem<S> jp(ex, c, wy, wu);
      const LevenbergMarquardtSummary next = SolveLevenbergMarquardt(jp, joint.x, box, lo);
      if (!std::isfinite(next.final_cost)) break;
      joint = next;
    }
    out.joint = wu > 0;
    if (!out.joint)
      out.joint_note = "the output's or the command's residual is zero: no weights, the indirect fit kept";
    if (out.joint) {
      out.fit = FitResult{};
      out.command_weight = wu / wy;
      judge(joint, ClosedLoopProblem<S>(ex, c, wy, wu), true, out.fit);
      // Both methods are consistent when the controller's model is the one that flew; where the command
      // tells another plant than the output (a controller read from another signal than its own, an
      // operating point), the joint estimate leaves the indirect one: the indirect fit is kept.
      for (std::size_t i = 0; i < out.fit.parameters.size() && i < out.indirect.parameters.size(); ++i) {
        const ParameterEstimate& a = out.fit.parameters[i];
        const ParameterEstimate& b = out.indirect.parameters[i];
        // Significant and material: more than 3 standard deviations and 5 % apart (a model's small
        // mismatch moves both methods' estimates by a few of their standard deviations, not by 5 %).
        const double z = std::abs(a.value - b.value) / b.std;
        const double relative = std::abs(a.value - b.value) / std::max(std::abs(a.value), std::abs(b.value));
        if (!(z <= 3 || relative <= 0.05) || (out.indirect.IsUsable() && !out.fit.IsUsable())) {
          out.joint_note = fmt::format(
              "the joint fit's {} {:.6g} is {:.3g} of the indirect fit's standard deviations from its "
              "{:.6g}{}: the "
              "logged command is not the simulated controller's answer (its model is not the one that flew, "
              "or reads another signal); the indirect fit kept",
              a.name, a.value, z, b.value, out.fit.IsUsable() ? "" : ", and it is not usable");
          out.fit = out.indirect;
          out.joint = false;
          break;
        }
      }
    }
  }
  return out;
}

}  // namespace

void ReadAsExternalExcitation(ResidualAnalysis* r) {
  if (!r->feedback) return;
  static const std::string said =
      "the input reacts to the output, i.e. feedback (a pilot or controller correcting); expect some bias";
  const std::size_t at = r->reading.find(said);
  if (at != std::string::npos)
    r->reading.replace(
        at, said.size(),
        "the excitation is external to the loop (the reference or an injected sweep), so this is "
        "its own colour left by the prewhitening, not feedback");
  r->feedback = false;
}

ClosedLoopResult FitClosedLoop(const std::vector<ClosedLoopExperiment>& experiments,
                               const LinearLoopController& controller, const ModelStructure& structure,
                               const FitOptions& options, const ClosedLoopOptions& cl) {
  return FitClosedLoop(experiments, std::vector<LinearLoopController>{controller}, structure, options, cl);
}

ClosedLoopResult FitClosedLoop(const std::vector<ClosedLoopExperiment>& experiments,
                               const std::vector<LinearLoopController>& controllers,
                               const ModelStructure& structure, const FitOptions& options,
                               const ClosedLoopOptions& cl) {
  if (experiments.empty()) throw Error("no closed-loop records to fit");
  if (controllers.size() != 1 && controllers.size() != experiments.size())
    throw Error("internal: one controller per closed-loop record, or one for all");
  for (std::size_t j = 0; j < experiments.size(); ++j) {
    const ClosedLoopExperiment& e = experiments[j];
    const std::size_t n = e.data.y.size();
    if (std::abs(e.data.h - experiments[0].data.h) > 1e-9 * e.data.h)
      throw Error(e.data.source, "the records are not all at one sample rate");
    CheckRecord(e, controllers.size() == 1 ? controllers[0] : controllers[j]);
    if (n < 20) throw Error(e.data.source, "too few samples for a closed-loop fit");
    RequireCompleteSamples(e.data);
    for (const auto& [v, name] :
         {std::pair{&e.reference, &e.reference_name}, std::pair{&e.injection, &e.injection_name}}) {
      const auto bad = std::find_if(v->begin(), v->end(), [](double x) { return !std::isfinite(x); });
      if (bad != v->end())
        throw Error(e.data.source,
                    fmt::format("{} is not finite at {:.3f} s: the loop cannot be simulated through it "
                                "(choose a --range without it)",
                                *name, e.data.t0 + static_cast<double>(bad - v->begin()) * e.data.h));
    }
  }
  ModelStructure s = structure;
  s.zero_order_hold = true;  // the controller holds its command over the loop
  const auto ofKind = [&](ProcessStructure p) { return ProcessKind(p) == s.kind; };
  if (ofKind(ProcessStructure::kP1))
    return Fit<ProcessStructure::kP1>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP2))
    return Fit<ProcessStructure::kP2>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP3))
    return Fit<ProcessStructure::kP3>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP1I))
    return Fit<ProcessStructure::kP1I>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP2I))
    return Fit<ProcessStructure::kP2I>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP0I))
    return Fit<ProcessStructure::kP0I>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP2U))
    return Fit<ProcessStructure::kP2U>(experiments, controllers, s, options, cl);
  if (ofKind(ProcessStructure::kP2Z))
    return Fit<ProcessStructure::kP2Z>(experiments, controllers, s, options, cl);
  throw Error(
      "the closed-loop fit takes a process model with a lag or an integrator (P1, P2, P3, P1I, P2I, P0I, "
      "P2U, "
      "P2Z): a gain alone closes an algebraic loop with the controller");
}

namespace {
template <ProcessStructure S>
ClosedLoopSimulation SimulateWithFreeStates(const ClosedLoopExperiment& e, const LinearLoopController& c,
                                            const Process<double, S>& m, std::vector<double>* free_out) {
  constexpr int NP = Process<double, S>::kShape, NS = Process<double, S>::kStates;
  const std::vector<ClosedLoopExperiment> one{e};
  const std::vector<LinearLoopController> cs{c};
  const ClosedLoopProblem<S> prob(one, cs);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(prob.size());
  m.Pack(x.data());
  x(NP) = m.Td;
  x(NP + 1 + prob.nuisances() - NS) = e.data.y[0];
  SolveNuisances<S>(prob, &x);
  if (free_out) free_out->assign(x.data() + NP + 1, x.data() + NP + 1 + c.free_states());
  return prob.Simulate(x).front();
}
}  // namespace

ClosedLoopSimulation SimulateClosedLoopWithEstimatedInitialState(const ClosedLoopExperiment& e,
                                                                 const LinearLoopController& controller,
                                                                 const ProcessModel& model,
                                                                 std::vector<double>* free_initial) {
  CheckRecord(e, controller);
  std::optional<ClosedLoopSimulation> out;
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        if constexpr (requires { M::kStructure; }) {
          if constexpr (M::kStructure != ProcessStructure::kP0)
            out = SimulateWithFreeStates(e, controller, m, free_initial);
        }
      },
      Reduced(model));
  if (!out) throw Error("the closed loop is simulated with a process model with a lag or an integrator");
  return *out;
}

}  // namespace crossid
