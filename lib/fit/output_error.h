// The output error of one experiment for each model kind: the model of lib/model/models.h packed
// for the optimiser (Traits), simulated from its initial state on the recorded input with the
// exact first-order-hold discretisation (lib/model/lti.h), as Jets for automatic differentiation
// or as forward sensitivities in plain doubles for the streaming solver. Header-only templates,
// instantiated once per model kind in lib/fit/kinds/.
#pragma once

#include <ceres/jet.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "common/memory.h"
#include "fit/estimator.h"
#include "model/lti.h"
#include "model/models.h"

// The streaming passes inline every call (the Jet arithmetic was left as calls: 2x slower). Not in
// sanitizer builds, where the flattened, instrumented passes take many minutes to compile.
#if defined(__SANITIZE_ADDRESS__) || !defined(__OPTIMIZE__)
#define CROSSID_FLATTEN
#else
#define CROSSID_FLATTEN [[gnu::flatten]]
#endif

namespace crossid::fit_detail {

// How a kind's model (lib/model/models.h, MD its instance for double) is packed for the optimiser,
// and its nuisance parameters, [offset, initial state...]: the offset is the output's, or the
// input's for a model that declares kInputOffset (yaw's motor differential b); the states are
// named as the model declares (kStateNames) or x0, x1, ...
template <typename MD, bool kTied>
struct PackingOf {
  template <typename T>
  using type = WithScalar<MD, T>;
};
template <typename MD>
struct PackingOf<MD, true> {
  template <typename T>
  using type = typename WithScalar<MD, T>::template Tied<T>;
};

template <typename MD, bool kTied>
struct ModelTraits {
  template <typename T>
  using M = WithScalar<MD, T>;
  template <typename T>
  using Packing = typename PackingOf<MD, kTied>::template type<T>;
  static constexpr int NP = Packing<double>::kShape, NS = MD::kStates, NU = MD::kInputs, NE = 1 + NS;
  using Shape = Packing<double>;
  static std::vector<std::string> Names() {
    std::vector<std::string> n;
    for (const ParameterInfo& p : Packing<double>::kParameters) n.emplace_back(p.name);
    return n;
  }
  static std::string DelayName() {
    if constexpr (requires { MD::kDelayName; }) {
      return std::string(MD::kDelayName);
    } else {
      return "delay";
    }
  }
  static constexpr auto TimeConstants() { return TimeConstantsOf<Packing<double>>(); }
  /// Poles that may be listed in any order (reported slowest first), as the packing declares.
  static constexpr bool kInterchangeablePoles = InterchangeablePoles<Packing<double>>();
  /// The packed parameters' declarations (names, roles, bounds).
  static std::vector<ParameterInfo> Declared() {
    return {Packing<double>::kParameters.begin(), Packing<double>::kParameters.end()};
  }
  /// Whether the offset is the input's (else the output's).
  static constexpr bool kInputOffset = [] {
    if constexpr (requires { MD::kInputOffset; }) {
      return MD::kInputOffset;
    } else {
      return false;
    }
  }();
  /// Whether the output has a direct feedthrough of the input (y = x(0) + D u: a pure gain).
  static constexpr bool kFeedthrough = requires(const MD& m) { m.Feedthrough(); };
  static std::vector<std::string> NuisanceNames() {
    std::vector<std::string> n{kInputOffset ? "input_offset" : "y0"};
    for (int i = 0; i < NS; ++i) {
      if constexpr (requires { MD::kStateNames; }) {
        n.emplace_back(MD::kStateNames[static_cast<std::size_t>(i)]);
      } else {
        n.push_back(fmt::format("x{}", i));
      }
    }
    return n;
  }
  /// The model of packed parameters p and delay.
  template <typename T>
  static M<T> Unpacked(const T* p, const T& delay, const ModelStructure& s) {
    M<T> m = Packing<T>::Unpack(p, delay);
    if constexpr (requires { m.known; }) m.known = s.yaw;
    return m;
  }
  /// The packed parameters of the model m.
  static void Pack(const MD& m, double* p) {
    if constexpr (kTied) {
      Packing<double>::Pack(m, p);
    } else {
      m.Pack(p);
    }
  }
  template <typename T>
  static void Matrices(const T* p, const ModelStructure& s, Eigen::Matrix<T, NS, NS>* A,
                       Eigen::Matrix<T, NS, NU>* B, T* D) {
    const M<T> m = Unpacked(p, T(0.0), s);
    m.StateSpace(A, B);
    *D = FeedthroughOf<T>(m);
  }
  // The nuisance e = [offset, initial state...].
  template <typename T>
  static void Initial(const T* e, Eigen::Matrix<T, NS, 1>* x0, T* y0, T* u_off) {
    for (int i = 0; i < NS; ++i) (*x0)(i) = e[1 + i];
    *y0 = kInputOffset ? T(0.0) : e[0];
    *u_off = kInputOffset ? e[0] : T(0.0);
  }
};

template <ModelKind Kind>
struct Traits
    : ModelTraits<std::variant_alternative_t<static_cast<std::size_t>(Kind.model), ProcessModel>, Kind.tied> {
};

// Output error of one experiment: y[k] - yhat[k], yhat simulated from the experiment's
// initial state (the models of lib/model/models.h, discretised by lib/model/lti.h).
template <ModelKind Kind>
struct OutputError {
  using Tr = Traits<Kind>;
  static constexpr int NS = Tr::NS, NU = Tr::NU;
  OutputError(const Experiment& e, const ModelStructure& s) : e_(e), u_(e.u), w_(e.w), y_(e.y), s_(s) {}

  template <typename T, typename TD>
  void Simulate(const T* p, const TD* delay, const T* nu, T* out) const {
    Trajectory(p, delay, nu, [out](std::size_t k, const T& yhat) { out[k] = yhat; });
  }

  // Streams the residual r[k] = y[k] - yhat[k] to each(k, r), storing nothing.
  template <typename T, typename TD, typename F>
  void Run(const T* p, const TD* delay, const T* nu, F&& each) const {
    Trajectory(p, delay, nu, [&](std::size_t k, const T& yhat) { each(k, T(y_[k]) - yhat); });
  }

  // The simulated output, sample by sample: each(k, yhat[k]). The delay may be a plain double
  // (held fixed) while the rest carries derivatives: the input is then plain doubles too, unless
  // an input offset (yaw) enters it, and each step multiplies by it as by a constant.
  template <typename T, typename TD, typename F>
  void Trajectory(const T* p, const TD* delay, const T* nu, F&& each) const {
    using TU = std::conditional_t<std::is_same_v<TD, double> && !Tr::kInputOffset, double, T>;
    Eigen::Matrix<T, NS, NS> A;
    Eigen::Matrix<T, NS, NU> B;
    T D;
    Tr::Matrices(p, s_, &A, &B, &D);
    const FohDiscrete<T, NS, NU> d = DiscretiseFoh<T, NS, NU>(A, B, e_.h);
    Eigen::Matrix<T, NS, 1> x;
    T y0, uoff;
    Tr::Initial(nu, &x, &y0, &uoff);
    // y[k] = x[k](0) + y0, plus D u[k] with a feedthrough.
    const auto output = [&](const T& x0, const auto& u) {
      if constexpr (Tr::kFeedthrough) {
        return T(x0 + y0 + D * u);
      } else {
        return T(x0 + y0);
      }
    };
    const std::size_t n = y_.size();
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
      if constexpr (NU == 2) v(1) = TU(w_[k]);
      return v;
    };
    if constexpr (NS == 1 && NU == 1) {
      // One state, one input: the same recursion on scalars (Eigen's 1 x 1 products of Jets
      // cost more than the arithmetic).
      const T phi = d.phi(0, 0), g0 = d.g0(0, 0), g1 = s_.zero_order_hold ? T(0.0) : d.g1(0, 0);
      T xs = x(0);
      TU uks = input(0)(0);
      for (std::size_t k = 0; k < n; ++k) {
        each(k, output(xs, uks));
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
      each(k, output(x(0), uk(0)));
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

  // The discretised model (Phi, G0, G1 and the feedthrough D) and their derivatives with respect to
  // the first NP packed parameters (none: the values alone), taken once by Jets.
  template <int NP>
  struct Linearised {
    Eigen::Matrix<double, NS, NS> phi;
    Eigen::Matrix<double, NS, 1> g0, g1 = Eigen::Matrix<double, NS, 1>::Zero();
    std::array<Eigen::Matrix<double, NS, NS>, NP> dphi;
    std::array<Eigen::Matrix<double, NS, 1>, NP> dg0, dg1;
    double D = 0;
    std::array<double, NP> dD{};
  };
  template <int NP>
  Linearised<NP> Linearise(const double* p) const {
    using JP = ceres::Jet<double, Tr::NP>;
    std::array<JP, Tr::NP> pj;
    for (int i = 0; i < Tr::NP; ++i) pj[static_cast<std::size_t>(i)] = JP(p[i], i);
    Eigen::Matrix<JP, NS, NS> A;
    Eigen::Matrix<JP, NS, NU> B;
    JP Dj;
    Tr::Matrices(pj.data(), s_, &A, &B, &Dj);
    const FohDiscrete<JP, NS, NU> d = DiscretiseFoh<JP, NS, NU>(A, B, e_.h);
    Linearised<NP> L;
    for (int i = 0; i < NP; ++i) L.dg1[static_cast<std::size_t>(i)].setZero();
    for (int a = 0; a < NS; ++a) {
      L.g0(a) = d.g0(a, 0).a;
      if (!s_.zero_order_hold) L.g1(a) = d.g1(a, 0).a;
      for (int b = 0; b < NS; ++b) L.phi(a, b) = d.phi(a, b).a;
      for (int i = 0; i < NP; ++i) {
        const auto u = static_cast<std::size_t>(i);
        L.dg0[u](a) = d.g0(a, 0).v(i);
        if (!s_.zero_order_hold) L.dg1[u](a) = d.g1(a, 0).v(i);
        for (int b = 0; b < NS; ++b) L.dphi[u](a, b) = d.phi(a, b).v(i);
      }
    }
    L.D = Dj.a;
    for (int i = 0; i < NP; ++i) L.dD[static_cast<std::size_t>(i)] = Dj.v(i);
    return L;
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
    const Linearised<NP> L = Linearise<NP>(p);
    using Vec = Eigen::Matrix<double, NS, 1>;
    using Mat = Eigen::Matrix<double, NS, NS>;
    const Mat& phi = L.phi;
    const Vec &g0 = L.g0, &g1 = L.g1;
    const auto &dphi = L.dphi, &dg0 = L.dg0, &dg1 = L.dg1;
    Vec x;
    double y0, uoff;
    Tr::Initial(nu, &x, &y0, &uoff);
    // A feedthrough D u[k] adds to the output D u[k], to its parameters' sensitivities dD u[k], to
    // the delay's D du[k]/d delay.
    const double Dv = L.D;
    const std::array<double, NP>& dD = L.dD;
    const auto rows = [&](auto sens, double xk, double uk, double dk, std::size_t k) {
      for (int i = 0; i < NQ; ++i) {
        double si = sens(i);
        if constexpr (Tr::kFeedthrough) si += i < NP ? dD[static_cast<std::size_t>(i)] * uk : Dv * dk;
        (*acc)(i) = -si;
      }
      (*acc)(NQ) = -1;
      if constexpr (Tr::kFeedthrough) {
        (*acc)(D) = y_[k] - (xk + y0 + Dv * uk);
      } else {
        (*acc)(D) = y_[k] - (xk + y0);
      }
    };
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
    const std::size_t n = y_.size();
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
        rows([&](int i) { return sv[static_cast<std::size_t>(i)]; }, xs, uk, dk, k);
        (*acc)(NQ + 1) = -sx;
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
        rows([&](int i) { return S(0, i); }, x(0), uk, dk, k);
        for (int i = 0; i < NS; ++i) (*acc)(NQ + 1 + i) = -Sx(0, i);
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
    return u_[static_cast<std::size_t>(std::clamp(i, 0L, static_cast<long>(u_.size()) - 1))];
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
    for (std::size_t k = 0; k < y_.size(); ++k) r[k] = T(y_[k]) - r[k];
    return true;
  }

  const Experiment& e_;
  // The experiment's signals, read a sample at a time in the simulation's loops.
  std::span<const double> u_, w_, y_;
  const ModelStructure& s_;
};

template <ModelKind Kind>
std::vector<double> SimT(const Experiment& e, const ModelStructure& s, const double* p, double delay,
                         const double* nu) {
  std::vector<double> out;
  ReserveLarge(out, e.y.size());  // a record-long buffer: its pages mapped at once, not fault by fault
  out.resize(e.y.size());
  OutputError<Kind>(e, s).Simulate(p, &delay, nu, out.data());
  return out;
}

}  // namespace crossid::fit_detail
