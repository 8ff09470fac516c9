// The one Ceres translation unit of the identification stage: every model's residual is
// instantiated here, so the heavy autodiff templates compile once.
#include "fit/estimator.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <type_traits>

#include "common/dot.h"
#include "common/error.h"
#include "common/memory.h"
#include "common/numbers.h"
#include "fit/solver.h"
#include "model/lti.h"
#include "model/models.h"

// The streaming passes inline every call (the Jet arithmetic was left as calls: 2x slower). Not in
// sanitizer builds, where the flattened, instrumented passes take many minutes to compile.
#if defined(__SANITIZE_ADDRESS__) || !defined(__OPTIMIZE__)
#define CROSSID_FLATTEN
#else
#define CROSSID_FLATTEN [[gnu::flatten]]
#endif

namespace crossid {
namespace {

// How each ModelKind's model (lib/model/models.h) is packed for the optimiser, and its nuisance
// parameters: an output offset (or the yaw model's input offset) and the initial state.
template <template <typename> class M, template <typename> class Packing = M>
struct ModelTraits {
  static constexpr int NP = Packing<double>::kShape, NS = M<double>::kStates, NU = M<double>::kInputs;
  using Shape = Packing<double>;
  static std::vector<std::string> Names() {
    std::vector<std::string> n;
    for (const ParameterInfo& p : Packing<double>::kParameters) n.emplace_back(p.name);
    return n;
  }
  static std::string DelayName() {
    if constexpr (requires { M<double>::kDelayName; }) {
      return std::string(M<double>::kDelayName);
    } else {
      return "delay";
    }
  }
  static constexpr auto TimeConstants() { return Packing<double>::kTimeConstants; }
  /// Bounds of packed parameters other than the time constants: {index, lower, upper}.
  static std::vector<std::array<double, 3>> OtherBounds() {
    if constexpr (requires { M<double>::kStructure; }) {
      if constexpr (M<double>::kStructure == ProcessStructure::kP2U) return {{2, 0.01, 10.0}};  // Zeta
    }
    return {};
  }
  /// Whether a nuisance parameter offsets the input (else it offsets the output).
  static constexpr bool kInputOffset = false;
  /// The model of packed parameters p and delay.
  template <typename T>
  static M<T> Unpacked(const T* p, const T& delay, const ModelStructure& s) {
    M<T> m = Packing<T>::Unpack(p, delay);
    if constexpr (requires { m.known; }) m.known = s.yaw;
    return m;
  }
  template <typename T>
  static void Matrices(const T* p, const ModelStructure& s, Eigen::Matrix<T, NS, NS>* A,
                       Eigen::Matrix<T, NS, NU>* B) {
    Unpacked(p, T(0.0), s).StateSpace(A, B);
  }
  // Default nuisance layout: [y0, initial state...].
  template <typename T>
  static void Initial(const T* e, Eigen::Matrix<T, NS, 1>* x0, T* y0, T* u_off) {
    for (int i = 0; i < NS; ++i) (*x0)(i) = e[1 + i];
    *y0 = e[0];
    *u_off = T(0.0);
  }
};

template <ModelKind Kind>
struct Traits;

template <>
struct Traits<ModelKind::kFirstOrder> : ModelTraits<FirstOrderRate> {
  static constexpr int NE = 2;
  static std::vector<std::string> NuisanceNames() { return {"y0", "x0"}; }
};

template <>
struct Traits<ModelKind::kThrust> : ModelTraits<RotorThrust> {
  static constexpr int NE = 2;
  static std::vector<std::string> NuisanceNames() { return {"y0", "x0"}; }
};

template <>
struct Traits<ModelKind::kSecondOrder> : ModelTraits<GyroHover> {
  static constexpr int NE = 3;
  static std::vector<std::string> NuisanceNames() { return {"y0", "x0", "xdot0"}; }
};

template <>
struct Traits<ModelKind::kSecondOrderTied> : ModelTraits<GyroHover, GyroHoverTied> {
  static constexpr int NE = 3;
  static std::vector<std::string> NuisanceNames() { return {"y0", "x0", "xdot0"}; }
};

// The process models: nuisance [y0, x0, x1, ...] (y0 fixed at 0 for an integrating one, whose
// initial state is the offset).
template <template <typename> class M>
struct ProcessTraits : ModelTraits<M> {
  static constexpr int NE = 1 + M<double>::kStates;
  static std::vector<std::string> NuisanceNames() {
    std::vector<std::string> n{"y0"};
    for (int i = 0; i < M<double>::kStates; ++i) n.push_back(fmt::format("x{}", i));
    return n;
  }
};
template <>
struct Traits<ModelKind::kP1> : ProcessTraits<ProcessP1> {};
template <>
struct Traits<ModelKind::kP2> : ProcessTraits<ProcessP2> {};
template <>
struct Traits<ModelKind::kP3> : ProcessTraits<ProcessP3> {};
template <>
struct Traits<ModelKind::kP1I> : ProcessTraits<ProcessP1I> {};
template <>
struct Traits<ModelKind::kP2I> : ProcessTraits<ProcessP2I> {};
template <>
struct Traits<ModelKind::kP2Z> : ProcessTraits<ProcessP2Z> {};
template <>
struct Traits<ModelKind::kP2U> : ProcessTraits<ProcessP2U> {};

// Calls f(std::integral_constant<ModelKind, k>) for the kind k: the one switch over the kinds.
template <typename F>
decltype(auto) Dispatch(ModelKind k, F&& f) {
  using K = ModelKind;
  switch (k) {
    case K::kFirstOrder:
      return f(std::integral_constant<K, K::kFirstOrder>{});
    case K::kSecondOrder:
      return f(std::integral_constant<K, K::kSecondOrder>{});
    case K::kSecondOrderTied:
      return f(std::integral_constant<K, K::kSecondOrderTied>{});
    case K::kYaw:
      return f(std::integral_constant<K, K::kYaw>{});
    case K::kThrust:
      return f(std::integral_constant<K, K::kThrust>{});
    case K::kP1:
      return f(std::integral_constant<K, K::kP1>{});
    case K::kP2:
      return f(std::integral_constant<K, K::kP2>{});
    case K::kP3:
      return f(std::integral_constant<K, K::kP3>{});
    case K::kP1I:
      return f(std::integral_constant<K, K::kP1I>{});
    case K::kP2I:
      return f(std::integral_constant<K, K::kP2I>{});
    case K::kP2Z:
      return f(std::integral_constant<K, K::kP2Z>{});
    case K::kP2U:
      return f(std::integral_constant<K, K::kP2U>{});
  }
  throw Error("internal: unknown model kind");
}

template <>
struct Traits<ModelKind::kYaw> : ModelTraits<YawTorque> {
  static constexpr int NE = 3;
  static constexpr bool kInputOffset = true;
  static std::vector<std::string> NuisanceNames() { return {"input_offset", "r0", "Omega0"}; }
  template <typename T>
  static void Initial(const T* e, Eigen::Matrix<T, NS, 1>* x0, T* y0, T* u_off) {
    (*x0)(0) = e[1];
    (*x0)(1) = e[2];
    *y0 = T(0.0);
    *u_off = e[0];
  }
};

// J^T J, J^T r and r^T r accumulated row by row: rows [dr/dx (D), r] are gathered in a block
// that fits the L1 cache and each block's [J r]^T [J r] added by vectorised dot products of its
// columns (summed sample by sample, every accumulator would be one long dependency chain).
template <int D>
class NormalEquations {
 public:
  static constexpr int kBlock = 128, kDim = D;
  /// Entry a of the current row (a = D: the residual).
  double& operator()(int a) { return rows_(filled_, a); }
  /// The current row is complete.
  void Next() {
    if (++filled_ == kBlock) Flush();
  }
  /// A row from a residual Jet: its derivatives, then its value.
  template <typename J>
  void Add(const J& r) {
    for (int a = 0; a < D; ++a) rows_(filled_, a) = r.v(a);
    rows_(filled_, D) = r.a;
    Next();
  }
  /// [J r]^T [J r] of every row so far (its lower triangle is complete; the upper is not kept).
  Eigen::Matrix<double, D + 1, D + 1> Sum() {
    Flush();
    return hh_.template selfadjointView<Eigen::Lower>();
  }

 private:
  void Flush() {
    if (filled_ == kBlock) {
      for (int a = 0; a <= D; ++a)
        for (int b = 0; b <= a; ++b) hh_(a, b) += rows_.col(a).dot(rows_.col(b));
    } else {
      for (int a = 0; a <= D; ++a)
        for (int b = 0; b <= a; ++b) hh_(a, b) += rows_.col(a).head(filled_).dot(rows_.col(b).head(filled_));
    }
    filled_ = 0;
  }
  Eigen::Matrix<double, kBlock, D + 1> rows_;
  Eigen::Matrix<double, D + 1, D + 1> hh_ = Eigen::Matrix<double, D + 1, D + 1>::Zero();
  int filled_ = 0;
};

// The rows of a pass as they are (J^T J) and filtered by the residual's noise model 1 / A(q)
// (Z^T Z, Z = A(q)^-1 J): with e = w / A(q), J^T Cov(e) J = sigma_w^2 J^T A^-1 A^-T J, which is
// Z^T Z up to the record's ends (A^-1 and A^-T commute but for the first and last few correlation
// times). Morelli and Klein's correction of the Cramer-Rao bound for coloured residuals, the
// double sum over the residual's autocorrelation done by a recursion.
template <int D>
class ColouredRows {
 public:
  static constexpr int kDim = D;
  explicit ColouredRows(const std::vector<double>& a) : a_(a), past_(a.size()) {}
  double& operator()(int i) { return row_(i); }
  template <typename J>
  void Add(const J& r) {
    for (int i = 0; i < D; ++i) row_(i) = r.v(i);
    row_(D) = r.a;
    Next();
  }
  void Next() {
    Eigen::Matrix<double, D + 1, 1> z = row_;
    const std::size_t na = a_.size();
    for (std::size_t i = 0; i < na && i < seen_; ++i) z -= a_[i] * past_[(head_ + na - 1 - i) % na];
    for (int i = 0; i <= D; ++i) {
      raw(i) = row_(i);
      filtered(i) = z(i);
    }
    raw.Next();
    filtered.Next();
    if (na) {
      past_[head_] = z;
      head_ = (head_ + 1) % na;
    }
    ++seen_;
  }
  NormalEquations<D> raw, filtered;

 private:
  const std::vector<double>& a_;
  std::vector<Eigen::Matrix<double, D + 1, 1>> past_;
  Eigen::Matrix<double, D + 1, 1> row_ = Eigen::Matrix<double, D + 1, 1>::Zero();
  std::size_t head_ = 0, seen_ = 0;
};

// Output error of one experiment: y[k] - yhat[k], yhat simulated from the experiment's
// initial state (the models of lib/model/models.h, discretised by lib/model/lti.h).
template <ModelKind Kind>
struct OutputError {
  using Tr = Traits<Kind>;
  static constexpr int NS = Tr::NS, NU = Tr::NU;
  OutputError(const Experiment& e, const ModelStructure& s) : e_(e), s_(s) {}

  template <typename T, typename TD>
  void Simulate(const T* p, const TD* delay, const T* nu, T* out) const {
    Trajectory(p, delay, nu, [out](std::size_t k, const T& yhat) { out[k] = yhat; });
  }

  // Streams the residual r[k] = y[k] - yhat[k] to each(k, r), storing nothing.
  template <typename T, typename TD, typename F>
  void Run(const T* p, const TD* delay, const T* nu, F&& each) const {
    Trajectory(p, delay, nu, [&](std::size_t k, const T& yhat) { each(k, T(e_.y[k]) - yhat); });
  }

  // The simulated output, sample by sample: each(k, yhat[k]). The delay may be a plain double
  // (held fixed) while the rest carries derivatives: the input is then plain doubles too, unless
  // an input offset (yaw) enters it, and each step multiplies by it as by a constant.
  template <typename T, typename TD, typename F>
  void Trajectory(const T* p, const TD* delay, const T* nu, F&& each) const {
    using TU = std::conditional_t<std::is_same_v<TD, double> && !Tr::kInputOffset, double, T>;
    Eigen::Matrix<T, NS, NS> A;
    Eigen::Matrix<T, NS, NU> B;
    Tr::Matrices(p, s_, &A, &B);
    const FohDiscrete<T, NS, NU> d = DiscretiseFoh<T, NS, NU>(A, B, e_.h);
    Eigen::Matrix<T, NS, 1> x;
    T y0, uoff;
    Tr::Initial(nu, &x, &y0, &uoff);
    const std::size_t n = e_.y.size();
    // u(t_k - delay), linear between samples and held at u[0] before the first (consistent with
    // the first-order hold), the delay split once into whole samples and a fraction that carries
    // its derivative.
    const long whole = WholeSamples(ScalarValue(delay[0]));
    const TD frac = delay[0] / e_.h - static_cast<double>(whole);
    const auto input = [&](std::size_t k) {
      Eigen::Matrix<TU, NU, 1> v;
      double u0, u1;
      Bracket(k, whole, &u0, &u1);
      v(0) = TU(u0) + frac * (u1 - u0);
      if constexpr (Tr::kInputOffset) v(0) -= uoff;
      if constexpr (NU == 2) v(1) = TU(e_.w[k]);
      return v;
    };
    if constexpr (NS == 1 && NU == 1) {
      // One state, one input: the same recursion on scalars (Eigen's 1 x 1 products of Jets
      // cost more than the arithmetic).
      const T phi = d.phi(0, 0), g0 = d.g0(0, 0), g1 = s_.zero_order_hold ? T(0.0) : d.g1(0, 0);
      T xs = x(0);
      TU uks = input(0)(0);
      for (std::size_t k = 0; k < n; ++k) {
        each(k, xs + y0);
        if (k + 1 < n) {
          const TU uk1s = input(k + 1)(0);
          xs = phi * xs + g0 * uks + g1 * (uk1s - uks);
          uks = uk1s;
        }
      }
      return;
    }
    Eigen::Matrix<TU, NU, 1> uk = input(0), uk1;
    for (std::size_t k = 0; k < n; ++k) {
      each(k, x(0) + y0);
      if (k + 1 < n) {
        uk1 = input(k + 1);
        if (s_.zero_order_hold) {
          x = d.phi * x + d.g0 * uk;
        } else {
          x = d.phi * x + d.g0 * uk + d.g1 * (uk1 - uk);
        }
        uk = uk1;
      }
    }
  }

  // The residual and its derivatives with respect to [p, the delay (when kDelay), nu], sample by
  // sample, as Run with Jets in all of them gives, into `acc` (rows of [dr/dx, r]), by forward
  // sensitivities in plain doubles: the discretised matrices' derivatives are taken once, then
  // each parameter's state sensitivity follows the recursion's derivative
  // S' = Phi S + (dPhi) x + (dG0) u + (dG1) du, the delay's through the input's slope
  // (u(t_k - delay) is linear between samples), the initial state's S' = Phi S, and the output
  // offset's is 1. The Jets would also multiply every zero derivative of the input, and keep the
  // state in memory; this is the streaming solver's pass for the output-offset models (all but
  // yaw), on scalars for one state.
  // With kModel false, only the nuisance parameters' derivatives (and the delay's when kDelay).
  template <bool kModel, bool kDelay, typename Acc>
  void RunSensitivities(const double* p, double delay, const double* nu, Acc* acc) const {
    constexpr int D = Acc::kDim;
    constexpr int NP = kModel ? Tr::NP : 0, ND = kDelay ? 1 : 0, NQ = NP + ND;
    static_assert(!Tr::kInputOffset && NU == 1 && Tr::NE == 1 + NS && D == NQ + 1 + NS);
    using JP = ceres::Jet<double, Tr::NP>;
    std::array<JP, Tr::NP> pj;
    for (int i = 0; i < Tr::NP; ++i) pj[static_cast<std::size_t>(i)] = JP(p[i], i);
    Eigen::Matrix<JP, NS, NS> A;
    Eigen::Matrix<JP, NS, NU> B;
    Tr::Matrices(pj.data(), s_, &A, &B);
    const FohDiscrete<JP, NS, NU> d = DiscretiseFoh<JP, NS, NU>(A, B, e_.h);
    using Vec = Eigen::Matrix<double, NS, 1>;
    using Mat = Eigen::Matrix<double, NS, NS>;
    Mat phi;
    Vec g0, g1 = Vec::Zero();
    std::array<Mat, NP> dphi;
    std::array<Vec, NP> dg0, dg1;
    for (int i = 0; i < NP; ++i) dg1[static_cast<std::size_t>(i)].setZero();
    for (int a = 0; a < NS; ++a) {
      g0(a) = d.g0(a, 0).a;
      if (!s_.zero_order_hold) g1(a) = d.g1(a, 0).a;
      for (int b = 0; b < NS; ++b) phi(a, b) = d.phi(a, b).a;
      for (int i = 0; i < NP; ++i) {
        const auto u = static_cast<std::size_t>(i);
        dg0[u](a) = d.g0(a, 0).v(i);
        if (!s_.zero_order_hold) dg1[u](a) = d.g1(a, 0).v(i);
        for (int b = 0; b < NS; ++b) dphi[u](a, b) = d.phi(a, b).v(i);
      }
    }
    Vec x;
    double y0, uoff;
    Tr::Initial(nu, &x, &y0, &uoff);
    // The delayed input u0 + frac (u1 - u0) and its derivative with respect to the delay, for
    // k = 0, 1, ... in turn: u1 at k is u0 at k - 1, so one load per sample.
    const long whole = WholeSamples(delay);
    const double frac = delay / e_.h - static_cast<double>(whole);
    double before = InputAt(-whole - 1);
    const auto input = [&](std::size_t k, double* u, double* du_dd) {
      const double u0 = InputAt(static_cast<long>(k) - whole);
      *u = u0 + frac * (before - u0);
      *du_dd = (before - u0) / e_.h;
      before = u0;
    };
    const std::size_t n = e_.y.size();
    double uk, dk;
    input(0, &uk, &dk);
    if constexpr (NS == 1) {
      // One state: every sensitivity a scalar, each recursion's own term added last (its
      // dependency chain one product and one sum).
      const double ph = phi(0, 0), a0 = g0(0), a1 = g1(0);
      std::array<double, NP> dph, dg0s, dg1s;
      for (int i = 0; i < NP; ++i) {
        const auto u = static_cast<std::size_t>(i);
        dph[u] = dphi[u](0, 0);
        dg0s[u] = dg0[u](0);
        dg1s[u] = dg1[u](0);
      }
      double xs = x(0), sx = 1;
      std::array<double, NQ> sv{};
      for (std::size_t k = 0; k < n; ++k) {
        for (int i = 0; i < NQ; ++i) (*acc)(i) = -sv[static_cast<std::size_t>(i)];
        (*acc)(NQ) = -1;
        (*acc)(NQ + 1) = -sx;
        (*acc)(D) = e_.y[k] - (xs + y0);
        acc->Next();
        if (k + 1 < n) {
          double uk1, dk1;
          input(k + 1, &uk1, &dk1);
          const double du = uk1 - uk;
          for (int i = 0; i < NP; ++i) {
            const auto u = static_cast<std::size_t>(i);
            sv[u] = ph * sv[u] + (dph[u] * xs + (dg0s[u] * uk + dg1s[u] * du));
          }
          if constexpr (kDelay) sv[NP] = ph * sv[NP] + (a0 * dk + a1 * (dk1 - dk));
          sx *= ph;
          xs = ph * xs + (a0 * uk + a1 * du);
          uk = uk1;
          dk = dk1;
        }
      }
    } else {
      Eigen::Matrix<double, NS, NQ> S = Eigen::Matrix<double, NS, NQ>::Zero();
      Mat Sx = Mat::Identity();
      for (std::size_t k = 0; k < n; ++k) {
        for (int i = 0; i < NQ; ++i) (*acc)(i) = -S(0, i);
        (*acc)(NQ) = -1;
        for (int i = 0; i < NS; ++i) (*acc)(NQ + 1 + i) = -Sx(0, i);
        (*acc)(D) = e_.y[k] - (x(0) + y0);
        acc->Next();
        if (k + 1 < n) {
          double uk1, dk1;
          input(k + 1, &uk1, &dk1);
          const double du = uk1 - uk;
          if constexpr (NQ > 0) {
            Eigen::Matrix<double, NS, NQ> Sn;
            for (int i = 0; i < NP; ++i) {
              const auto u = static_cast<std::size_t>(i);
              const Vec drive = dphi[u] * x + (dg0[u] * uk + dg1[u] * du);
              Sn.col(i) = (phi * S.col(i)).eval() + drive;
            }
            if constexpr (kDelay) {
              const Vec drive = g0 * dk + g1 * (dk1 - dk);
              Sn.col(NP) = (phi * S.col(NP)).eval() + drive;
            }
            S = Sn;
          }
          Sx = (phi * Sx).eval();
          const Vec drive = g0 * uk + g1 * du;
          x = (phi * x).eval() + drive;
          uk = uk1;
          dk = dk1;
        }
      }
    }
  }

  // The delay in whole samples (the rest is the fraction that interpolates the input).
  long WholeSamples(double delay) const { return static_cast<long>(std::floor(delay / e_.h)); }
  // u[i], held at u[0] before the first sample and at the last after it.
  double InputAt(long i) const {
    return e_.u[static_cast<std::size_t>(std::clamp(i, 0L, static_cast<long>(e_.u.size()) - 1))];
  }
  // u[k - whole] and u[k - whole - 1]: u(t_k - delay) is u0 + frac (u1 - u0).
  void Bracket(std::size_t k, long whole, double* u0, double* u1) const {
    const long i0 = static_cast<long>(k) - whole;
    *u0 = InputAt(i0);
    *u1 = InputAt(i0 - 1);
  }

  template <typename T>
  bool operator()(const T* p, const T* delay, const T* nu, T* r) const {
    Simulate(p, delay, nu, r);
    for (std::size_t k = 0; k < e_.y.size(); ++k) r[k] = T(e_.y[k]) - r[k];
    return true;
  }

  const Experiment& e_;
  const ModelStructure& s_;
};

std::vector<double> Sim(const Experiment& e, const ModelStructure& s, ModelKind kind, const double* p,
                        double delay, const double* nu);

template <ModelKind Kind>
std::vector<double> SimT(const Experiment& e, const ModelStructure& s, const double* p, double delay,
                         const double* nu) {
  std::vector<double> out;
  ReserveLarge(out, e.y.size());  // a record-long buffer: its pages mapped at once, not fault by fault
  out.resize(e.y.size());
  OutputError<Kind>(e, s).Simulate(p, &delay, nu, out.data());
  return out;
}

std::vector<double> Sim(const Experiment& e, const ModelStructure& s, ModelKind kind, const double* p,
                        double delay, const double* nu) {
  return Dispatch(kind, [&](auto k) { return SimT<decltype(k)::value>(e, s, p, delay, nu); });
}

// A starting point: shape parameters on a grid, the delay on whole samples, and for each
// the parameters that enter linearly (gain, offsets, initial state) by least squares.
struct Start {
  std::vector<double> p;
  double delay = 0;
  std::vector<std::vector<double>> nu;
  double cost = std::numeric_limits<double>::infinity();
};

template <ModelKind Kind>
Start GridStart(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                double tau_min, int* delays_searched, const std::vector<double>& delay_grid = {}) {
  using Tr = Traits<Kind>;
  constexpr int NS = Tr::NS, NP = Tr::NP, NE = Tr::NE;
  const double h = ex[0].h;
  std::vector<double> taus;
  if constexpr (Kind != ModelKind::kYaw) {
    const double lo = std::max(tau_min, h / 4), hi = std::min(o.tau_max_s, 4.0);
    const int m = 24;
    for (int i = 0; i < m; ++i) taus.push_back(lo * std::pow(hi / lo, i / (m - 1.0)));
  } else {
    taus.push_back(0);  // no shape parameter: tau_f is known
  }
  std::vector<double> delays = delay_grid;
  if (!delays.empty()) {
    // given by the caller (the refinement of a coarse search)
  } else if (s.estimate_delay) {
    const int nmax = static_cast<int>(std::floor(o.max_delay_s / h + 1e-9));
    for (int n = 0; n <= nmax; ++n) delays.push_back(n * h);
  } else {
    delays.push_back(s.fixed_delay);
  }
  *delays_searched = static_cast<int>(delays.size());
  const std::size_t E = ex.size();
  std::size_t total = 0;
  for (const auto& e : ex) total += e.y.size();
  // Columns: the gain's response, then per experiment its initial-state responses and
  // (when estimated) its offset.
  const int per_exp = (Kind == ModelKind::kYaw ? 2 : NS) + (s.estimate_offsets ? 1 : 0);
  const int cols = 1 + static_cast<int>(E) * per_exp;
  Start best;
  // Keeps (p with gain beta(0), delay, the experiments' linear parameters) when it is the best
  // start so far. The columns are [gain, per experiment: free responses..., offset].
  const auto consider = [&](const std::vector<double>& p, double delay, const Eigen::VectorXd& beta,
                            double cost) {
    if (!(cost < best.cost) || !beta.allFinite()) return;
    best.cost = cost;
    best.p = p;
    best.p[0] = beta(0);
    best.delay = delay;
    best.nu.assign(E, std::vector<double>(NE, 0.0));
    for (std::size_t j = 0; j < E; ++j) {
      const int c0 = 1 + static_cast<int>(j) * per_exp;
      auto& n = best.nu[j];
      if constexpr (Kind == ModelKind::kYaw) {
        const double d = beta(0);
        const double safe = std::abs(d) > 1e-12 ? d : 1e-12;
        n[1] = beta(c0);                                        // r0
        n[2] = beta(c0 + 1) / safe;                             // (d Omega0) / d
        n[0] = s.estimate_offsets ? beta(c0 + 2) / safe : 0.0;  // (d b) / d
      } else {
        for (int i = 0; i < NS; ++i) n[static_cast<std::size_t>(1 + i)] = beta(c0 + i);
        n[0] = s.estimate_offsets ? beta(c0 + NS) : 0.0;
      }
    }
  };
  // Buffers reused for every time constant (fresh big allocations cost page faults), and the
  // inputs of the shifted-response trick, made once: u - u[0] and the constant u[0].
  const auto sim_into = [&](const Experiment& e, const std::vector<double>& pp, double dl,
                            const std::vector<double>& nn, std::vector<double>* out) {
    out->resize(e.y.size());
    OutputError<Kind>(e, s).Simulate(pp.data(), &dl, nn.data(), out->data());
  };
  std::vector<std::vector<std::vector<double>>> free(E);
  std::vector<std::vector<double>> base(E), offset(E), resp(E), step(E);
  std::vector<Experiment> deviation, constant;
  if constexpr (Kind != ModelKind::kYaw) {
    for (std::size_t j = 0; j < E; ++j) {
      base[j].assign(ex[j].y.size(), 0.0);
      offset[j].assign(ex[j].y.size(), 1.0);
    }
    if (s.estimate_delay || s.fixed_delay == 0) {
      for (std::size_t j = 0; j < E; ++j) {
        Experiment v;
        v.h = ex[j].h;
        v.y.assign(ex[j].y.size(), 0.0);
        v.u = ex[j].u;
        const double u0 = v.u[0];
        for (double& x : v.u) x -= u0;
        deviation.push_back(v);
        std::fill(v.u.begin(), v.u.end(), u0);
        constant.push_back(std::move(v));
      }
    }
  }
  for (double tau : taus) {
    std::vector<double> p(NP, 0.0);
    if constexpr (requires { Tr::Shape::GridShape(0.0, p.data()); }) {
      Tr::Shape::GridShape(tau, p.data());
    } else if constexpr (Kind == ModelKind::kSecondOrder) {
      p[1] = p[2] = tau;
    } else if constexpr (Kind != ModelKind::kYaw) {
      p[1] = tau;
    }
    // Responses that do not depend on the delay: free responses of the initial state.
    for (std::size_t j = 0; j < E; ++j) {
      std::vector<double> p0 = p, nu(NE, 0.0);
      if constexpr (Kind == ModelKind::kYaw) {
        // base: d = 0 (only the known coupling); free: d = 1 with r0 = 1 or Omega0 = 1;
        // offset: d = 1, input offset 1 (its coefficient is -d b).
        p0[0] = 0;
        base[j] = Sim(ex[j], s, Kind, p0.data(), 0, nu.data());
        p0[0] = 1;
        std::vector<double> ref = Sim(ex[j], s, Kind, p0.data(), 0, nu.data());
        free[j].clear();
        for (int i = 1; i <= 2; ++i) {
          std::vector<double> n1 = nu;
          n1[static_cast<std::size_t>(i)] = 1;
          std::vector<double> r = Sim(ex[j], s, Kind, p0.data(), 0, n1.data());
          for (std::size_t k = 0; k < r.size(); ++k) r[k] -= ref[k];
          free[j].push_back(r);
        }
        std::vector<double> n1 = nu;
        n1[0] = 1;
        offset[j] = Sim(ex[j], s, Kind, p0.data(), 0, n1.data());
        for (std::size_t k = 0; k < offset[j].size(); ++k) offset[j][k] -= ref[k];
      } else {
        p0[0] = 0;  // zero gain: the input has no effect
        free[j].resize(NS);
        for (int i = 0; i < NS; ++i) {
          std::vector<double> n1 = nu;
          n1[static_cast<std::size_t>(1 + i)] = 1;
          sim_into(ex[j], p0, 0, n1, &free[j][static_cast<std::size_t>(i)]);
        }
      }
    }
    if constexpr (Kind != ModelKind::kYaw) {
      // The unit-gain response to the input delayed by n whole samples is, by linearity and
      // time invariance, u[0] times the step response plus the response to u - u[0] shifted
      // by n samples: two simulations per time constant serve every delay. Only the gain's
      // column depends on the delay, so the rest of the normal equations is formed once.
      if (s.estimate_delay || s.fixed_delay == 0) {
        const int nf = NS;
        for (std::size_t j = 0; j < E; ++j) {
          std::vector<double> p1 = p, nu(NE, 0.0);
          p1[0] = 1;
          sim_into(deviation[j], p1, 0, nu, &resp[j]);
          sim_into(constant[j], p1, 0, nu, &step[j]);
        }
        // Delay-independent blocks.
        Eigen::MatrixXd G0 = Eigen::MatrixXd::Zero(cols, cols);
        Eigen::VectorXd b0 = Eigen::VectorXd::Zero(cols);
        double yy = 0;
        std::vector<std::vector<const double*>> colp(E);
        for (std::size_t j = 0; j < E; ++j) {
          const int c0 = 1 + static_cast<int>(j) * per_exp;
          for (int i = 0; i < nf; ++i) colp[j].push_back(free[j][static_cast<std::size_t>(i)].data());
          if (s.estimate_offsets) colp[j].push_back(offset[j].data());
          const std::size_t n = ex[j].y.size();
          for (std::size_t a = 0; a < colp[j].size(); ++a) {
            b0(c0 + static_cast<int>(a)) = Dot(colp[j][a], ex[j].y.data(), n);
            for (std::size_t b = 0; b <= a; ++b) {
              const double g = Dot(colp[j][a], colp[j][b], n);
              G0(c0 + static_cast<int>(a), c0 + static_cast<int>(b)) =
                  G0(c0 + static_cast<int>(b), c0 + static_cast<int>(a)) = g;
            }
          }
          yy += Dot(ex[j].y.data(), ex[j].y.data(), ex[j].y.size());
        }
        std::vector<double> g;
        for (double delay : delays) {
          const auto shift = static_cast<std::size_t>(std::lround(delay / h));
          Eigen::MatrixXd G = G0;
          Eigen::VectorXd bv = b0;
          double gg = 0, gy = 0;
          for (std::size_t j = 0; j < E; ++j) {
            const std::size_t n = ex[j].y.size();
            g.resize(n);
            for (std::size_t k = 0; k < n; ++k) g[k] = step[j][k] + (k >= shift ? resp[j][k - shift] : 0.0);
            const int c0 = 1 + static_cast<int>(j) * per_exp;
            for (std::size_t a = 0; a < colp[j].size(); ++a) {
              G(0, c0 + static_cast<int>(a)) = G(c0 + static_cast<int>(a), 0) = Dot(g.data(), colp[j][a], n);
            }
            gg += Dot(g.data(), g.data(), n);
            gy += Dot(g.data(), ex[j].y.data(), n);
          }
          G(0, 0) = gg;
          bv(0) = gy;
          Eigen::VectorXd dsc = G.diagonal().cwiseSqrt();
          for (Eigen::Index a = 0; a < dsc.size(); ++a) dsc(a) = dsc(a) > 0 ? 1.0 / dsc(a) : 1.0;
          const Eigen::MatrixXd Gs = dsc.asDiagonal() * G * dsc.asDiagonal();
          const Eigen::VectorXd beta = dsc.asDiagonal() * Gs.ldlt().solve(dsc.asDiagonal() * bv);
          consider(p, delay, beta, yy - 2 * beta.dot(bv) + beta.dot(G * beta));
        }
        continue;  // next time constant
      }
    }
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(total), cols);
    Eigen::VectorXd Y(static_cast<Eigen::Index>(total));
    for (double delay : delays) {
      std::size_t row = 0;
      for (std::size_t j = 0; j < E; ++j) {
        std::vector<double> p1 = p, nu(NE, 0.0);
        p1[0] = 1;
        std::vector<double> g = Sim(ex[j], s, Kind, p1.data(), delay, nu.data());
        const int c0 = 1 + static_cast<int>(j) * per_exp;
        for (std::size_t k = 0; k < g.size(); ++k, ++row) {
          const auto r = static_cast<Eigen::Index>(row);
          X(r, 0) = g[k] - base[j][k];
          for (std::size_t i = 0; i < free[j].size(); ++i) X(r, c0 + static_cast<int>(i)) = free[j][i][k];
          if (s.estimate_offsets) X(r, c0 + static_cast<int>(free[j].size())) = offset[j][k];
          Y(r) = ex[j].y[k] - base[j][k];
        }
      }
      const Eigen::VectorXd beta = X.colPivHouseholderQr().solve(Y);
      consider(p, delay, beta, (Y - X * beta).squaredNorm());
    }
  }
  // Break the symmetry of a start with equal poles so they can separate.
  if constexpr (Kind == ModelKind::kSecondOrder) {
    best.p[1] *= 1.25;
    best.p[2] *= 0.8;
  } else if constexpr (requires { Tr::Shape::kInterchangeablePoles; }) {
    if (Tr::Shape::kInterchangeablePoles && !best.p.empty()) {
      constexpr std::array<double, 3> spread{1.25, 0.8, 0.64};
      std::size_t n = 0;
      for (int i : Tr::TimeConstants()) best.p[static_cast<std::size_t>(i)] *= spread[n++];
    }
  }
  return best;
}

// Where a long experiment is best excited, for the start: in each of `parts` equal stretches of
// it, the window of cap / parts samples in which the input moves most (the largest sum of squared
// steps). One window alone would be the fastest part of a sweep, a narrow band in which a gain, a
// lag and a delay trade off (a hover flight's start came out with tau 3.5x and K 8x the truth);
// windows from across the record see the whole band. Short experiments are kept whole.
std::vector<Experiment> StartWindows(const Experiment& e, std::size_t cap, std::size_t parts) {
  if (e.y.size() <= cap) return {e};
  const std::size_t len = cap / parts, stretch = e.y.size() / parts;
  const auto step2 = [&](std::size_t k) { return k ? (e.u[k] - e.u[k - 1]) * (e.u[k] - e.u[k - 1]) : 0.0; };
  std::vector<Experiment> out;
  for (std::size_t part = 0; part < parts; ++part) {
    const std::size_t lo = part * stretch, hi = part + 1 == parts ? e.y.size() : lo + stretch;
    double moved = 0, best = -1;
    std::size_t at = lo;
    for (std::size_t k = lo; k < hi; ++k) {
      moved += step2(k);
      if (k >= lo + len) moved -= step2(k - len);
      if (k + 1 >= lo + len && moved > best) {
        best = moved;
        at = k + 1 - len;
      }
    }
    Experiment w;
    w.source = e.source;
    w.h = e.h;
    w.t0 = e.t0 + static_cast<double>(at) * e.h;
    w.t1 = w.t0 + static_cast<double>(len - 1) * e.h;
    const auto a = static_cast<std::ptrdiff_t>(at), b = static_cast<std::ptrdiff_t>(at + len);
    w.u.assign(e.u.begin() + a, e.u.begin() + b);
    w.y.assign(e.y.begin() + a, e.y.begin() + b);
    if (!e.w.empty()) w.w.assign(e.w.begin() + a, e.w.begin() + b);
    out.push_back(std::move(w));
  }
  return out;
}

// Each experiment's offsets and initial state that fit it best with the model (p, delay) fixed:
// they enter the output linearly, so one streamed pass and a small least squares give them
// exactly (a long experiment's start, next to the optimum), storing nothing of length N.
template <ModelKind Kind>
std::vector<std::vector<double>> LinearNuisance(const std::vector<Experiment>& ex, const ModelStructure& s,
                                                const std::vector<double>& p, double delay) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  // One pass from nu = 0 with the derivatives in the nuisance parameters only: r = r(0) + J nu
  // exactly (they enter linearly), so the normal equations J^T J nu = -J^T r(0) accumulate as the
  // pass streams (the output-offset models by their sensitivity pass, yaw by Jets).
  std::vector<std::vector<double>> out;
  for (const Experiment& e : ex) {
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
    const Eigen::VectorXd beta = G.completeOrthogonalDecomposition().solve(b);
    std::vector<double> nu(NE, 0.0);
    for (int c = 0; c < m; ++c) nu[static_cast<std::size_t>(first + c)] = beta.allFinite() ? beta(c) : 0.0;
    out.push_back(std::move(nu));
  }
  return out;
}

// The starting point of the fit. Its shape parameters and delay come from the grid of GridStart,
// on at most kStartSamples of each experiment (its best-excited windows in kStartParts stretches
// of it: a start needs seconds of a sweep, not a 20-minute log) and, over more than kCoarseDelays delays, on
// a coarse delay grid refined at whole samples about its best; the cost stays independent of N and of the
// delay range. Experiments cut to a window get their offsets and initial state by LinearNuisance.
constexpr std::size_t kStartSamples = 20000, kStartParts = 4;
constexpr int kCoarseDelays = 48;

template <ModelKind Kind>
Start StartingPoint(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                    double tau_min, int* delays_searched) {
  bool cut = false;
  std::vector<Experiment> win;
  for (const auto& e : ex) {
    cut = cut || e.y.size() > kStartSamples;
    for (Experiment& w : StartWindows(e, kStartSamples, kStartParts)) win.push_back(std::move(w));
  }
  const double h = ex[0].h;
  const int nmax = s.estimate_delay ? static_cast<int>(std::floor(o.max_delay_s / h + 1e-9)) : 0;
  Start st;
  if (nmax + 1 > kCoarseDelays) {
    const int step = (nmax + kCoarseDelays - 1) / kCoarseDelays;
    std::vector<double> coarse;
    for (int n = 0; n <= nmax; n += step) coarse.push_back(n * h);
    int searched = 0;
    const Start c = GridStart<Kind>(win, s, o, tau_min, &searched, coarse);
    const int best = static_cast<int>(std::lround(c.delay / h));
    std::vector<double> fine;
    for (int n = std::max(0, best - step); n <= std::min(nmax, best + step); ++n) fine.push_back(n * h);
    int searched_fine = 0;
    st = GridStart<Kind>(win, s, o, tau_min, &searched_fine, fine);
    if (!(st.cost <= c.cost)) st = c;
    *delays_searched = searched + searched_fine;
  } else {
    st = GridStart<Kind>(win, s, o, tau_min, delays_searched);
  }
  // The windows' initial states do not belong to the whole experiments: fit those linearly.
  if (cut) st.nu = LinearNuisance<Kind>(ex, s, st.p, st.delay);
  return st;
}

std::string Fmt(double v) { return fmt::format("{:.4g}", v); }

// Both solvers stop on the same tolerances (Ceres' meanings): tight enough that the optimum is
// found to 6 digits whichever path finds it; the iterations near the optimum are cheap.
constexpr double kFunctionTolerance = 1e-14, kGradientTolerance = 1e-14, kParameterTolerance = 1e-12;

// The pseudo-inverse of a symmetric positive semi-definite H, eigenvalues below 1e-14 of the
// largest dropped (as Ceres' DENSE_SVD covariance); *ok false when H is zero or not decomposed.
Eigen::MatrixXd PseudoInverse(const Eigen::MatrixXd& H, bool* ok) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  const double top = H.size() ? eig.eigenvalues().cwiseAbs().maxCoeff() : 0.0;
  Eigen::VectorXd inv = eig.eigenvalues();
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv(i) = inv(i) > 1e-14 * top ? 1.0 / inv(i) : 0.0;
  *ok = eig.info() == Eigen::Success && top > 0;
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

// What a solver returns: the optimum, how it got there, and the unscaled covariance
// (J^T J)^-1 of the model parameters and the delay (when estimated), NaN when not computable.
struct Solution {
  std::vector<double> p;
  double delay = 0;
  std::vector<std::vector<double>> nu;
  int iterations = 0;
  bool converged = false;
  std::string message, report;
  Eigen::MatrixXd cov;  // (NP + estimated delay)^2
  bool cov_ok = false;
};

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
  for (int i : Tr::TimeConstants()) {
    problem.SetParameterLowerBound(p.data(), i, tau_min);
    problem.SetParameterUpperBound(p.data(), i, o.tau_max_s);
  }
  for (const auto& [i, lo, hi] : Tr::OtherBounds()) {
    problem.SetParameterLowerBound(p.data(), static_cast<int>(i), lo);
    problem.SetParameterUpperBound(p.data(), static_cast<int>(i), hi);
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
  if (covariance.Compute(blocks, &problem)) {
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
  return st;
}

// The streaming path: Levenberg-Marquardt on the normal equations, J^T J and J^T r accumulated
// sample by sample from forward sensitivities (the trajectory simulated once with Jets that
// carry the derivatives with respect to the model, its delay and the experiment's nuisance
// parameters), so no N x p Jacobian is ever stored: memory is the log's own, the cost linear in
// N. The trust region follows Ceres' LM (Jacobi scaling, the same tolerances), the covariance is
// the pseudo-inverse of J^T J (eigenvalues below 1e-14 of the largest dropped, as Ceres' DENSE_SVD).
// The Jets carry the delay's derivative only when it is estimated (kDelay); a fixed delay is a
// plain double, and so, through it, is the input.
template <ModelKind Kind, bool kDelay>
class StreamingProblem {
 public:
  using Tr = Traits<Kind>;
  static constexpr int NP = Tr::NP, NE = Tr::NE, ND = kDelay ? 1 : 0, D = NP + ND + NE;
  using Jet = ceres::Jet<double, D>;

  StreamingProblem(const std::vector<Experiment>& ex, const ModelStructure& s) : ex_(ex), s_(s) {}
  int size() const { return NP + 1 + static_cast<int>(ex_.size()) * NE; }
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

  // The cost, J^T J and J^T r at x (J = dr/dx).
  CROSSID_FLATTEN double Linearize(const Eigen::VectorXd& x, Eigen::MatrixXd* H, Eigen::VectorXd* g) const {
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

template <ModelKind Kind, bool kDelay>
Solution SolveStreaming(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o,
                        double tau_min, Solution st) {
  using Tr = Traits<Kind>;
  using SP = StreamingProblem<Kind, kDelay>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  const SP prob(ex, s);
  const int m = prob.size();
  Eigen::VectorXd x(m), lo = Eigen::VectorXd::Constant(m, -std::numeric_limits<double>::infinity()),
                        hi = Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
  for (int i = 0; i < NP; ++i) x(i) = st.p[static_cast<std::size_t>(i)];
  x(NP) = st.delay;
  for (std::size_t j = 0; j < ex.size(); ++j)
    for (int l = 0; l < NE; ++l) x(SP::NuIndex(j, l)) = st.nu[j][static_cast<std::size_t>(l)];
  for (int i : Tr::TimeConstants()) {
    lo(i) = tau_min;
    hi(i) = o.tau_max_s;
  }
  for (const auto& [i, l, u] : Tr::OtherBounds()) {
    lo(static_cast<Eigen::Index>(i)) = l;
    hi(static_cast<Eigen::Index>(i)) = u;
  }
  // Fixed parameters: the delay unless estimated, the offsets unless estimated.
  std::vector<bool> fixed(static_cast<std::size_t>(m), false);
  if (s.estimate_delay) {
    lo(NP) = 0;
    hi(NP) = o.max_delay_s;
  } else {
    fixed[static_cast<std::size_t>(NP)] = true;
  }
  if (!s.estimate_offsets) {
    for (std::size_t j = 0; j < ex.size(); ++j) fixed[static_cast<std::size_t>(SP::NuIndex(j, 0))] = true;
  }
  const auto project = [&](Eigen::VectorXd v) {
    for (int i = 0; i < m; ++i) v(i) = std::clamp(v(i), lo(i), hi(i));
    return v;
  };
  // Takes parameter i out of a step: no gradient, decoupled from the others.
  const auto hold = [](Eigen::MatrixXd* H, Eigen::VectorXd* g, int i) {
    H->row(i).setZero();
    H->col(i).setZero();
    (*H)(i, i) = 1;
    (*g)(i) = 0;
  };
  // The cost, J^T J and J^T r at v, the fixed parameters held.
  const auto linearize = [&](const Eigen::VectorXd& v, Eigen::MatrixXd* Hv, Eigen::VectorXd* gv) {
    const double c = prob.Linearize(v, Hv, gv);
    for (int i = 0; i < m; ++i)
      if (fixed[static_cast<std::size_t>(i)]) hold(Hv, gv, i);
    return c;
  };
  Eigen::MatrixXd H, Hn;
  Eigen::VectorXd g, gn;
  double cost = linearize(x, &H, &g);
  const double cost0 = cost;
  // Jacobi scaling of the columns, fixed at the start (Ceres: 1 / (1 + |J_j|)).
  Eigen::VectorXd scale(m);
  for (int i = 0; i < m; ++i) scale(i) = 1.0 / (1.0 + std::sqrt(std::max(0.0, H(i, i))));
  double radius = 1e4, decrease = 2;
  int iterations = 1;  // Ceres counts the evaluation at the start as iteration 0
  const char* why = "maximum number of iterations reached";
  bool converged = false;
  for (int it = 0; it < o.max_iterations; ++it) {
    // Projected gradient (Ceres' gradient tolerance).
    const Eigen::VectorXd projected_gradient = x - project(x - g);
    if (projected_gradient.lpNorm<Eigen::Infinity>() <= kGradientTolerance) {
      converged = true;
      why = "gradient tolerance reached";
      break;
    }
    // Parameters held at a bound by the gradient take no part in the step (an active set), so
    // the others move as they would with those fixed.
    Eigen::MatrixXd Ha = H;
    Eigen::VectorXd ga = g;
    for (int i = 0; i < m; ++i)
      if ((x(i) <= lo(i) && g(i) > 0) || (x(i) >= hi(i) && g(i) < 0)) hold(&Ha, &ga, i);
    const Eigen::MatrixXd Hs = scale.asDiagonal() * Ha * scale.asDiagonal();
    const Eigen::VectorXd gs = scale.cwiseProduct(ga);
    Eigen::MatrixXd A = Hs;
    for (int i = 0; i < m; ++i) A(i, i) += std::clamp(Hs(i, i), 1e-6, 1e32) / radius;
    const Eigen::VectorXd step = scale.cwiseProduct(A.ldlt().solve(-gs));
    Eigen::VectorXd xn = project(x + step);
    for (int i = 0; i < m; ++i)
      if (fixed[static_cast<std::size_t>(i)]) xn(i) = x(i);
    const Eigen::VectorXd dx = xn - x;
    ++iterations;
    if (dx.norm() <= (x.norm() + kParameterTolerance) * kParameterTolerance) {
      converged = true;
      why = "parameter tolerance reached";
      break;
    }
    const double model_change = -(g.dot(dx) + 0.5 * dx.dot(H * dx));
    // The trial point linearised at once (from a start near the optimum nearly every step is
    // taken, and a separate cost pass would then repeat the simulation).
    const double cost_new = linearize(xn, &Hn, &gn);
    const auto take = [&] {
      x = xn;
      cost = cost_new;
      H.swap(Hn);
      g.swap(gn);
    };
    if (std::isfinite(cost_new) && std::abs(cost - cost_new) <= kFunctionTolerance * cost) {
      // The cost no longer changes beyond its rounding: converged (keep the better point).
      if (cost_new < cost) take();
      converged = true;
      why = "function tolerance reached";
      break;
    }
    const double rho = model_change > 0 ? (cost - cost_new) / model_change : -1;
    if (std::isfinite(cost_new) && rho > 1e-3) {
      take();
      radius = std::min(1e16, radius / std::max(1.0 / 3.0, 1.0 - std::pow(2 * rho - 1, 3)));
      decrease = 2;
    } else {
      radius /= decrease;
      decrease *= 2;
      if (radius < 1e-32) {
        converged = true;  // Ceres: the trust region shrank below its minimum
        why = "minimum trust region radius reached";
        break;
      }
    }
  }
  for (int i = 0; i < NP; ++i) st.p[static_cast<std::size_t>(i)] = x(i);
  st.delay = x(NP);
  for (std::size_t j = 0; j < ex.size(); ++j)
    for (int l = 0; l < NE; ++l) st.nu[j][static_cast<std::size_t>(l)] = x(SP::NuIndex(j, l));
  st.iterations = iterations;
  st.converged = converged;
  st.message = why;
  st.report = fmt::format("Streaming Levenberg-Marquardt: {} iterations, cost {:.6g} -> {:.6g}, {}",
                          iterations, cost0, cost, why);
  // Covariance: the pseudo-inverse of J^T J over the free parameters, its model and delay block.
  std::vector<int> free_index;
  for (int i = 0; i < m; ++i)
    if (!fixed[static_cast<std::size_t>(i)]) free_index.push_back(i);
  const int nf = static_cast<int>(free_index.size());
  Eigen::MatrixXd Hf(nf, nf);
  for (int a = 0; a < nf; ++a)
    for (int b = 0; b < nf; ++b)
      Hf(a, b) = H(free_index[static_cast<std::size_t>(a)], free_index[static_cast<std::size_t>(b)]);
  const Eigen::MatrixXd C = PseudoInverse(Hf, &st.cov_ok);
  const int nrep = NP + (s.estimate_delay ? 1 : 0);
  st.cov = C.topLeftCorner(nrep, nrep);  // p and the delay are free_index 0..nrep-1
  return st;
}

// The covariance of the model parameters and the delay (when estimated) with the residual's
// colour: C (sigma_w^2 Z^T Z) C, C = (J^T J)^+ over the free parameters, Z = J / A(q) (see
// ColouredRows), at the solution (p, delay, nu). NaN when J^T J is singular.
template <ModelKind Kind, bool kDelay>
Eigen::MatrixXd ColouredCovariance(const std::vector<Experiment>& ex, const ModelStructure& s,
                                   const std::vector<double>& p, double delay,
                                   const std::vector<std::vector<double>>& nu, const NoiseModel& noise,
                                   double innovation_variance) {
  using SP = StreamingProblem<Kind, kDelay>;
  constexpr int NP = Traits<Kind>::NP, NE = Traits<Kind>::NE;
  const SP prob(ex, s);
  const int m = prob.size();
  Eigen::VectorXd x(m);
  for (int i = 0; i < NP; ++i) x(i) = p[static_cast<std::size_t>(i)];
  x(NP) = delay;
  for (std::size_t j = 0; j < ex.size(); ++j)
    for (int l = 0; l < NE; ++l) x(SP::NuIndex(j, l)) = nu[j][static_cast<std::size_t>(l)];
  Eigen::MatrixXd H, B;
  prob.ColouredGram(x, noise.a, &H, &B);
  std::vector<int> free_index;
  for (int i = 0; i < m; ++i) {
    const bool fixed_delay = i == NP && !kDelay;
    bool fixed_offset = false;
    for (std::size_t j = 0; j < ex.size(); ++j) fixed_offset |= !s.estimate_offsets && i == SP::NuIndex(j, 0);
    if (!fixed_delay && !fixed_offset) free_index.push_back(i);
  }
  const auto nf = static_cast<Eigen::Index>(free_index.size());
  Eigen::MatrixXd Hf(nf, nf), Bf(nf, nf);
  for (Eigen::Index a = 0; a < nf; ++a) {
    for (Eigen::Index b = 0; b < nf; ++b) {
      Hf(a, b) = H(free_index[static_cast<std::size_t>(a)], free_index[static_cast<std::size_t>(b)]);
      Bf(a, b) = B(free_index[static_cast<std::size_t>(a)], free_index[static_cast<std::size_t>(b)]);
    }
  }
  bool ok = false;
  const Eigen::MatrixXd C = PseudoInverse(Hf, &ok);
  const int nrep = NP + (kDelay ? 1 : 0);
  if (!ok) return Eigen::MatrixXd::Constant(nrep, nrep, std::numeric_limits<double>::quiet_NaN());
  return (innovation_variance * C * Bf * C).topLeftCorner(nrep, nrep);
}

template <ModelKind Kind>
FitResult Fit(const std::vector<Experiment>& ex, const ModelStructure& s, const FitOptions& o) {
  using Tr = Traits<Kind>;
  constexpr int NP = Tr::NP, NE = Tr::NE;
  const double h = ex[0].h;
  const double tau_min = o.tau_min_s > 0 ? o.tau_min_s : h / 20;
  FitResult res;
  Start st = StartingPoint<Kind>(ex, s, o, tau_min, &res.delay_samples_searched);
  if (!std::isfinite(st.cost))
    throw Error(ex[0].source, "no starting point for the fit: the data holds NaN or Inf");
  std::vector<double> p = st.p;
  double delay = st.delay;
  std::vector<std::vector<double>> nu = st.nu;
  for (int i : Tr::TimeConstants()) {
    p[static_cast<std::size_t>(i)] =
        std::clamp(p[static_cast<std::size_t>(i)], tau_min * 1.01, o.tau_max_s * 0.99);
  }
  for (const auto& [i, lo, hi] : Tr::OtherBounds()) {
    double& v = p[static_cast<std::size_t>(i)];
    v = std::clamp(v, lo * 1.01, hi * 0.99);
  }

  std::size_t total = 0;
  for (const auto& e : ex) total += e.y.size();
  Solution start;
  start.p = p;
  start.delay = delay;
  start.nu = nu;
  Solution sol = o.solver == FitSolver::kDense ? SolveDense<Kind>(ex, s, o, tau_min, std::move(start))
                 : s.estimate_delay ? SolveStreaming<Kind, true>(ex, s, o, tau_min, std::move(start))
                                    : SolveStreaming<Kind, false>(ex, s, o, tau_min, std::move(start));
  p = sol.p;
  delay = sol.delay;
  nu = sol.nu;
  res.iterations = sol.iterations;
  res.solver_report = sol.report;
  using Problem = FitProblem::Kind;
  if (!sol.converged) {
    res.problems.push_back(
        {Problem::kNotConverged,
         fmt::format("the fit did not converge in {} iterations ({})", res.iterations, sol.message)});
  }
  // Parameters at a bound are answers the data cannot give.
  const auto names = Tr::Names();
  for (int i : Tr::TimeConstants()) {
    const double v = p[static_cast<std::size_t>(i)];
    const std::string& name = names[static_cast<std::size_t>(i)];
    // Below one sample the lag is an answer, not a failure (judged with the uncertainties below).
    if (v <= tau_min * 1.001 && tau_min >= h) {
      res.problems.push_back({Problem::kAtLowerBound,
                              fmt::format("{} ended at its lower bound ({} s): the data cannot resolve it",
                                          name, Fmt(tau_min))});
    }
    if (v >= o.tau_max_s * 0.999) {
      res.problems.push_back(
          {Problem::kAtUpperBound,
           fmt::format("{} ended at its upper bound ({} s): the output does not follow the input "
                       "(wrong channel or mode, or no excitation of this axis)",
                       name, Fmt(o.tau_max_s))});
    }
  }
  for (const auto& [i, lo, hi] : Tr::OtherBounds()) {
    const double v = p[static_cast<std::size_t>(i)];
    if (v <= lo * 1.001 || v >= hi * 0.999) {
      res.problems.push_back({v <= lo * 1.001 ? Problem::kAtLowerBound : Problem::kAtUpperBound,
                              fmt::format("{} ended at its bound ({} to {}): the data cannot resolve it",
                                          names[static_cast<std::size_t>(i)], Fmt(lo), Fmt(hi))});
    }
  }
  if (s.estimate_delay && delay >= o.max_delay_s * 0.999) {
    res.problems.push_back(
        {Problem::kDelayAtRangeEnd,
         fmt::format("the delay ended at the top of its search range ({} s)", Fmt(o.max_delay_s))});
  }
  res.nuisance_names = Tr::NuisanceNames();
  res.nuisance = nu;
  // The fit over all experiments (MATLAB compare's NRMSE on them joined), without joining them.
  double sq = 0, ysum = 0, yy = 0;
  for (std::size_t j = 0; j < ex.size(); ++j) {
    std::vector<double> yhat = Sim(ex[j], s, Kind, p.data(), delay, nu[j].data());
    res.fit_per_experiment.push_back(FitPercent(ex[j].y, yhat));
    for (std::size_t k = 0; k < yhat.size(); ++k) {
      sq += (ex[j].y[k] - yhat[k]) * (ex[j].y[k] - yhat[k]);
      ysum += ex[j].y[k];
    }
    res.simulated.push_back(std::move(yhat));
  }
  const double ymean = ysum / static_cast<double>(total);
  for (const auto& e : ex)
    for (double v : e.y) yy += (v - ymean) * (v - ymean);
  res.fit_percent = yy > 0 ? 100.0 * (1.0 - std::sqrt(sq / yy)) : -std::numeric_limits<double>::infinity();
  res.rmse = std::sqrt(sq / static_cast<double>(total));
  int free_params =
      NP + (s.estimate_delay ? 1 : 0) + static_cast<int>(ex.size()) * (NE - (s.estimate_offsets ? 0 : 1));
  const double dof = std::max(1.0, static_cast<double>(total) - free_params);
  const double sigma2 = sq / dof;
  res.noise_std = std::sqrt(sigma2);
  // The residual tests (fit/residuals.h): the noise model, the fit the noise allows, the
  // dependence on the input. Short records get only the noise model, for the covariance.
  NoiseModel noise;
  if (total >= 200) {
    std::vector<ResidualSegment> segs;
    for (std::size_t j = 0; j < ex.size(); ++j) segs.push_back({&ex[j].y, &res.simulated[j], &ex[j].u});
    ResidualTestOptions ro;
    ro.confidence = o.confidence;
    ro.max_model_error = o.max_model_error;
    ro.h = h;
    ro.time_scale_s = TimeScale(Tr::Unpacked(p.data(), delay, s));
    ro.delay_s = delay;
    res.residuals = AnalyseResiduals(segs, ro);
    res.analysed = true;
    noise = res.residuals.noise;
  } else {
    std::vector<std::vector<double>> e(ex.size());
    std::vector<const std::vector<double>*> ep;
    for (std::size_t j = 0; j < ex.size(); ++j) {
      for (std::size_t k = 0; k < ex[j].y.size(); ++k) e[j].push_back(ex[j].y[k] - res.simulated[j][k]);
      ep.push_back(&e[j]);
    }
    noise = FitNoiseModel(ep, 5);
  }
  // Covariance of the model parameters (and the delay): the classical sigma^2 (J^T J)^-1, and
  // the one corrected for the residual's colour, whose innovation variance has the same degrees
  // of freedom.
  const int nrep = NP + (s.estimate_delay ? 1 : 0);
  Eigen::MatrixXd cov_white = Eigen::MatrixXd::Constant(nrep, nrep, std::numeric_limits<double>::quiet_NaN());
  Eigen::MatrixXd cov = cov_white;
  if (sol.cov_ok) {
    cov_white = sol.cov * sigma2;
    const double innovation = noise.innovation_variance * static_cast<double>(total) / dof;
    // White residuals (order 0): Z = J, the correction is the variance's alone.
    cov = noise.order() == 0 ? Eigen::MatrixXd(sol.cov * innovation)
          : s.estimate_delay ? ColouredCovariance<Kind, true>(ex, s, p, delay, nu, noise, innovation)
                             : ColouredCovariance<Kind, false>(ex, s, p, delay, nu, noise, innovation);
  } else {
    res.warnings.push_back({FitWarning::Kind::kNoCovariance,
                            "the covariance could not be computed (the parameters are not all identifiable "
                            "from this data): no uncertainties",
                            "", ""});
  }
  // Poles that may be listed in any order are reported slowest first (tau1 the slower pole of
  // the hover model; Tp1 >= Tp2 >= Tp3): the response is symmetric in them.
  constexpr bool kInterchangeable = [] {
    if constexpr (Kind == ModelKind::kSecondOrder) {
      return true;
    } else if constexpr (requires { Tr::Shape::kInterchangeablePoles; }) {
      return Tr::Shape::kInterchangeablePoles;
    } else {
      return false;
    }
  }();
  if constexpr (kInterchangeable) {
    const auto tc = Tr::TimeConstants();
    std::vector<int> order(tc.begin(), tc.end());
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return p[static_cast<std::size_t>(a)] > p[static_cast<std::size_t>(b)];
    });
    Eigen::VectorXi perm = Eigen::VectorXi::LinSpaced(nrep, 0, nrep - 1);
    for (std::size_t k = 0; k < order.size(); ++k) perm(tc[k]) = order[k];
    std::vector<double> q = p;
    for (int a = 0; a < NP; ++a) q[static_cast<std::size_t>(a)] = p[static_cast<std::size_t>(perm(a))];
    p = q;
    for (Eigen::MatrixXd* c : {&cov, &cov_white}) {
      Eigen::MatrixXd m(nrep, nrep);
      for (int a = 0; a < nrep; ++a)
        for (int b = 0; b < nrep; ++b) m(a, b) = (*c)(perm(a), perm(b));
      *c = m;
    }
  }
  std::vector<double> sd(static_cast<std::size_t>(nrep)), sdw(sd.size());
  for (int a = 0; a < nrep; ++a) {
    sd[static_cast<std::size_t>(a)] = std::sqrt(cov(a, a));
    sdw[static_cast<std::size_t>(a)] = std::sqrt(cov_white(a, a));
  }
  res.model = Tr::Unpacked(p.data(), delay, s);
  res.model_std = Tr::Unpacked(sd.data(), s.estimate_delay ? sd.back() : std::nan(""), s);
  res.model_std_white = Tr::Unpacked(sdw.data(), s.estimate_delay ? sdw.back() : std::nan(""), s);
  for (int a = 0; a < NP; ++a) {
    const auto u = static_cast<std::size_t>(a);
    res.parameters.push_back({names[u], p[u], sd[u], sdw[u]});
  }
  if (s.estimate_delay) res.parameters.push_back({Tr::DelayName(), delay, sd.back(), sdw.back()});
  res.correlation = Eigen::MatrixXd::Identity(nrep, nrep);
  for (int a = 0; a < nrep; ++a) {
    for (int b = 0; b < nrep; ++b) {
      if (a != b)
        res.correlation(a, b) =
            cov(a, b) / (sd[static_cast<std::size_t>(a)] * sd[static_cast<std::size_t>(b)]);
    }
  }
  for (int a = 0; a < nrep; ++a) {
    for (int b = a + 1; b < nrep; ++b) {
      const double c = res.correlation(a, b);
      if (std::isfinite(c) && std::abs(c) > o.correlation_warning) {
        const std::string& na = res.parameters[static_cast<std::size_t>(a)].name;
        const std::string& nb = res.parameters[static_cast<std::size_t>(b)].name;
        res.warnings.push_back(
            {FitWarning::Kind::kCorrelated,
             fmt::format("{} and {} are nearly indistinguishable (correlation {:.3f}): the "
                         "data cannot separate them",
                         na, nb, c),
             na, nb});
      }
    }
  }
  if constexpr (Kind == ModelKind::kYaw) {
    if (!(p[0] > 0)) {
      res.problems.push_back(
          {Problem::kWrongSign,
           fmt::format("d came out {:.4g}, not positive: the motor differential m1 - m2 + m3 - "
                       "m4 has the opposite sign to the yaw rate; check the rotor numbering "
                       "(docs/log-format.md)",
                       p[0])});
    }
  }
  // The verdict on what the data allows: the residuals independent of the input (the model
  // misses no more of its effect than the bar), every model parameter determined.
  if (res.analysed && !res.residuals.independent) {
    res.problems.push_back(
        {Problem::kInputDependent,
         res.residuals.DependenceReason() + " (wrong gyro mode or axis, a missing delay or pole)"});
  }
  // A time constant below one sample (at its lower bound, or not told from zero): the output
  // follows the input within a sample, and the model is read as one with fewer lags.
  std::vector<bool> below_sample(NP, false);
  for (int i : Tr::TimeConstants()) {
    const ParameterEstimate& pe = res.parameters[static_cast<std::size_t>(i)];
    if (!(pe.value < h)) continue;
    if (!(pe.value <= tau_min * 1.001 || !(pe.std <= o.max_relative_std * pe.value))) continue;
    below_sample[static_cast<std::size_t>(i)] = true;
    const ParameterEstimate& k = res.parameters[0];
    const std::string reduced =
        NP == 2 ? fmt::format(
                      "the output follows the input within a sample: the model reduces to a gain "
                      "{} = {:.4g} +- {:.2g}{}",
                      k.name, k.value, k.std,
                      s.estimate_delay ? fmt::format(" with a delay of {:.3g} ms", 1000 * delay) : "")
                : std::string("the model reduces to one pole (or try --tie-poles)");
    res.warnings.push_back({FitWarning::Kind::kBelowOneSample,
                            fmt::format("{} = {:.3g} ms is below one sample ({:.3g} ms) here: {}", pe.name,
                                        1000 * pe.value, 1000 * h, reduced),
                            pe.name, ""});
  }
  for (int a = 0; a < NP; ++a) {
    const ParameterEstimate& pe = res.parameters[static_cast<std::size_t>(a)];
    if (below_sample[static_cast<std::size_t>(a)]) continue;
    if (std::isfinite(pe.std) && pe.std > o.max_relative_std * std::abs(pe.value)) {
      res.problems.push_back(
          {Problem::kUndetermined,
           fmt::format("{} is not determined by this data: {:.4g} +- {:.3g} ({:.0f} %, bar {:.0f} %)",
                       pe.name, pe.value, pe.std, 100 * pe.std / std::abs(pe.value),
                       100 * o.max_relative_std)});
    }
  }
  if (o.min_fit_percent && !(res.fit_percent >= *o.min_fit_percent)) {
    res.problems.push_back(
        {Problem::kBelowMinimumFit,
         res.analysed ? fmt::format("fit {:.1f} % is below the minimum {:g} % (--min-fit), of an attainable "
                                    "{:.1f} % with this noise",
                                    res.fit_percent, *o.min_fit_percent, res.residuals.attainable_fit)
                      : fmt::format("fit {:.1f} % is below the minimum {:g} % (--min-fit)", res.fit_percent,
                                    *o.min_fit_percent)});
  }
  return res;
}

void CheckExcitation(const Experiment& e, const FitOptions& o) {
  double mean = 0;
  for (double v : e.u) mean += v;
  mean /= static_cast<double>(e.u.size());
  double sq = 0, dsq = 0;
  for (std::size_t k = 0; k < e.u.size(); ++k) {
    sq += (e.u[k] - mean) * (e.u[k] - mean);
    if (k) dsq += (e.u[k] - e.u[k - 1]) * (e.u[k] - e.u[k - 1]);
  }
  const double rms = std::sqrt(sq / static_cast<double>(e.u.size()));
  // White noise of std s has first differences of std s sqrt(2): an upper bound of the noise.
  const double noise = std::sqrt(dsq / std::max<double>(1.0, static_cast<double>(e.u.size() - 1)) / 2.0);
  if (rms < o.min_excitation || rms < 2.0 * noise) {
    throw Error(e.source,
                fmt::format("{}: {:.4f} RMS, below the noise: no {} excitation in {:.1f}-{:.1f} s (fly a "
                            "sweep on this channel, or choose a window that holds one)",
                            e.input_name, rms, e.excitation, e.t0, e.t1));
  }
}

// The optimiser's vector of `model` as `Kind` packs it.
template <ModelKind Kind>
std::vector<double> Packed(const ProcessModel& model) {
  using Tr = Traits<Kind>;
  using M = decltype(Tr::Unpacked(static_cast<const double*>(nullptr), 0.0, ModelStructure{}));
  const M* m = std::get_if<M>(&model);
  if (!m) throw Error("internal: the model is not of the structure's kind");
  std::vector<double> p(Tr::NP);
  if constexpr (Kind == ModelKind::kSecondOrderTied) {
    p = {m->K, m->tau1};
  } else {
    m->Pack(p.data());
  }
  return p;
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
  const double c = s.estimate_delay ? StreamingProblem<Kind, true>(ex, s).Linearize(x, &H, &g)
                                    : StreamingProblem<Kind, false>(ex, s).Linearize(x, &H, &g);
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
std::vector<double> NuisanceOnly(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                                 std::vector<double>* nu_out) {
  using Tr = Traits<Kind>;
  std::vector<double> p = Packed<Kind>(model);
  double delay = DelayOf(model);
  std::vector<double> nu(Tr::NE, 0.0);
  // Start from the measured first output, at rest.
  if constexpr (Kind != ModelKind::kYaw) {
    const bool integrates = Integrates(Kind);
    nu[0] = s.estimate_offsets && !integrates ? e.y[0] - p[0] * e.u[0] : 0.0;
    nu[1] = s.estimate_offsets && !integrates ? p[0] * e.u[0] : e.y[0];
  } else {
    nu[1] = e.y[0];
  }
  ceres::Problem problem;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<OutputError<Kind>, ceres::DYNAMIC, Tr::NP, 1, Tr::NE>(
          new OutputError<Kind>(e, s), static_cast<int>(e.y.size())),
      nullptr, p.data(), &delay, nu.data());
  problem.SetParameterBlockConstant(p.data());
  problem.SetParameterBlockConstant(&delay);
  if (!s.estimate_offsets) problem.SetManifold(nu.data(), new ceres::SubsetManifold(Tr::NE, {0}));
  ceres::Solver::Options so = QuietSolverOptions();
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 50;
  so.num_threads = 1;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  if (nu_out) *nu_out = nu;
  return Sim(e, s, Kind, p.data(), delay, nu.data());
}

}  // namespace

std::vector<double> SimulateWithEstimatedInitialState(const Experiment& e, const ModelStructure& s,
                                                      const ProcessModel& model, std::vector<double>* nu) {
  if (Integrates(s.kind) && s.estimate_offsets) {
    ModelStructure without = s;
    without.estimate_offsets = false;
    return SimulateWithEstimatedInitialState(e, without, model, nu);
  }
  return Dispatch(s.kind, [&](auto k) { return NuisanceOnly<decltype(k)::value>(e, s, model, nu); });
}

bool CheckResidualJacobians(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                            double delay, const std::vector<double>& nuisance, double* err) {
  return Dispatch(
      s.kind, [&](auto k) { return CheckJacobians<decltype(k)::value>(e, s, model, delay, nuisance, err); });
}

bool CheckStreamingNormalEquations(const Experiment& e, const ModelStructure& s, const ProcessModel& model,
                                   double delay, const std::vector<double>& nuisance, double* err) {
  return Dispatch(s.kind, [&](auto k) {
    return CheckNormalEquations<decltype(k)::value>(e, s, model, delay, nuisance, err);
  });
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

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? 0 : std::sqrt(s / static_cast<double>(v.size()));
}

double FitPercent(const std::vector<double>& y, const std::vector<double>& yhat) {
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
  if (Integrates(s.kind) && s.estimate_offsets) {
    ModelStructure without = s;  // the integrator's initial state is the output's offset
    without.estimate_offsets = false;
    return FitProcessModel(ex, without, o);
  }
  return Dispatch(s.kind, [&](auto k) { return Fit<decltype(k)::value>(ex, s, o); });
}

ModelKind ProcessKind(ProcessStructure s) {
  switch (s) {
    case ProcessStructure::kP1:
      return ModelKind::kP1;
    case ProcessStructure::kP2:
      return ModelKind::kP2;
    case ProcessStructure::kP3:
      return ModelKind::kP3;
    case ProcessStructure::kP1I:
      return ModelKind::kP1I;
    case ProcessStructure::kP2I:
      return ModelKind::kP2I;
    case ProcessStructure::kP2Z:
      return ModelKind::kP2Z;
    case ProcessStructure::kP2U:
      return ModelKind::kP2U;
  }
  throw Error("internal: unknown process structure");
}

bool Integrates(ModelKind k) { return k == ModelKind::kP1I || k == ModelKind::kP2I; }

}  // namespace crossid
