// The models of the identification campaign (thesis sections 3.3.2.6 and 3.4), each written
// once: named parameters with units, continuous-time state-space matrices for any scalar type
// (double for simulation, ceres::Jet for the estimator's automatic differentiation), one packing
// to and from the optimiser's parameter vector, and the frequency response H(jw) derived from
// those same matrices. The estimator (lib/fit), the gyro-in-the-loop plant (lib/flight), validate
// and the report all use these; lib/vehicle reads and writes them as vehicle-file sections.
//
//   FirstOrderRate  rate  = K / (1 + tau s) e^(-delay s) u                   eqs. 3.26-3.29
//   GyroHover       angle = K / ((1 + tau1 s)(1 + tau2 s)) e^(-delay s) u    eqs. 3.24, 3.25 (corrected)
//   RotorThrust     sum f = K_f / (1 + tau_f s) e^(-delay_f s) sum v         eqs. 3.19, 3.22
//   YawTorque       dr/dt = (Jxx - Jyy)/Jzz p q + (d / Jzz) Omega,
//                   Omega = K_v / (1 + tau_f s) (m1 - m2 + m3 - m4 - b)       eq. 3.23
//
// State x, input u; the output is the first state, y = x(0). Every model's delay (the yaw model
// has none) shifts its first input.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <complex>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "model/lti.h"

namespace crossid {

/// The commercial gyro's two modes (thesis section 3.4): hover holds angles, cruise holds rates.
enum class GyroMode { kHover, kCruise };

/// A body axis.
enum class Axis { kRoll, kPitch, kYaw };

/// "hover" / "cruise"; "roll" / "pitch" / "yaw": the names the logs, the vehicle file and the
/// command line use.
constexpr const char* Name(GyroMode m) { return m == GyroMode::kHover ? "hover" : "cruise"; }
constexpr const char* Name(Axis a) { return a == Axis::kRoll ? "roll" : a == Axis::kPitch ? "pitch" : "yaw"; }

/// What a parameter is to the estimators, the verdict and the vehicle file: each model declares
/// its parameters' roles once (kParameters) and every stage reads them from there.
enum class ParameterRole {
  kGain,          ///< enters the output linearly; any sign
  kTimeConstant,  ///< s, bounded by the fit's time-constant range; may fall below one sample
  kDelay,         ///< s, bounded by the delay search range; may be 0 (no relative std)
  kDamping,       ///< dimensionless damping ratio, within its declared bounds
  kZero,          ///< s, a zero's time constant; any sign (negative: non-minimum phase)
  kCoefficient,   ///< a physical coefficient (the yaw model's d)
};

/// One estimated parameter: its name (as in the vehicle file), unit, role, the bounds the fit
/// keeps it within beyond its role's own (a damping ratio's range), and, when the physics fixes its
/// sign, what a value at or below zero means (it is then a problem, not an answer).
struct ParameterInfo {
  std::string_view name;
  std::string_view unit;
  ParameterRole role = ParameterRole::kGain;
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  std::string_view if_not_positive = {};
  constexpr bool HasBounds() const {
    return lower > -std::numeric_limits<double>::infinity() ||
           upper < std::numeric_limits<double>::infinity();
  }
};

/// The packed indices of a model's time constants, from its declared roles.
template <typename M>
constexpr auto TimeConstantsOf() {
  constexpr std::size_t n = [] {
    std::size_t c = 0;
    for (const ParameterInfo& p : M::kParameters) c += p.role == ParameterRole::kTimeConstant ? 1 : 0;
    return c;
  }();
  std::array<int, n> out{};
  std::size_t j = 0;
  for (std::size_t i = 0; i < M::kParameters.size(); ++i)
    if (M::kParameters[i].role == ParameterRole::kTimeConstant) out[j++] = static_cast<int>(i);
  return out;
}

template <typename T>
struct GyroHoverTied;

/// Whether M's poles may be listed in any order (reported slowest first): what M declares as
/// kInterchangeablePoles, false when it declares nothing.
template <typename M>
constexpr bool InterchangeablePoles() {
  if constexpr (requires { M::kInterchangeablePoles; }) {
    return M::kInterchangeablePoles;
  } else {
    return false;
  }
}

/// y = K / (1 + tau s) u with state x = y (the thesis's first-order lag).
template <typename T>
void FirstOrderMatrices(const T& K, const T& tau, Eigen::Matrix<T, 1, 1>* A, Eigen::Matrix<T, 1, 1>* B) {
  (*A)(0, 0) = T(-1.0) / tau;
  (*B)(0, 0) = K / tau;
}

/// y = K / ((1 + tau1 s)(1 + tau2 s)) u with state x = (y, dy/dt), controllable canonical form.
template <typename T>
void SecondOrderMatrices(const T& K, const T& tau1, const T& tau2, Eigen::Matrix<T, 2, 2>* A,
                         Eigen::Matrix<T, 2, 1>* B) {
  const T p = tau1 * tau2;
  *A << T(0.0), T(1.0), T(-1.0) / p, -(tau1 + tau2) / p;
  *B << T(0.0), K / p;
}

/// Closed-loop body rate with the gyro in the loop, cruise mode (eqs. 3.27-3.29) and the hover
/// mode's yaw rate (eq. 3.26): rate = K / (1 + tau s) e^(-delay s) u.
template <typename T = double>
struct FirstOrderRate {
  T K{0.0};                                                   ///< rad/s per unit input
  T tau{0.0};                                                 ///< s
  T delay{0.0};                                               ///< s
  static constexpr int kStates = 1, kInputs = 1, kShape = 2;  ///< kShape: parameters packed (delay apart)
  static constexpr std::array<ParameterInfo, 2> kParameters{
      {{"K", "rad/s per unit input"}, {"tau", "s", ParameterRole::kTimeConstant}}};
  static constexpr std::string_view kDelayName = "delay";
  static FirstOrderRate Unpack(const T* p, const T& delay) { return {p[0], p[1], delay}; }
  void Pack(T* p) const {
    p[0] = K;
    p[1] = tau;
  }
  void StateSpace(Eigen::Matrix<T, 1, 1>* A, Eigen::Matrix<T, 1, 1>* B) const {
    FirstOrderMatrices(K, tau, A, B);
  }
};

/// Closed-loop attitude angle with the gyro in the loop, hover mode (eqs. 3.24, 3.25 as
/// corrected in the ERRATA): angle = K / ((1 + tau1 s)(1 + tau2 s)) e^(-delay s) u. tau1 is the
/// slower pole.
template <typename T = double>
struct GyroHover {
  T K{0.0};      ///< rad per unit input
  T tau1{0.0};   ///< s
  T tau2{0.0};   ///< s
  T delay{0.0};  ///< s
  static constexpr int kStates = 2, kInputs = 1, kShape = 3;
  static constexpr std::array<ParameterInfo, 3> kParameters{{{"K", "rad per unit input"},
                                                             {"tau1", "s", ParameterRole::kTimeConstant},
                                                             {"tau2", "s", ParameterRole::kTimeConstant}}};
  static constexpr std::string_view kDelayName = "delay";
  /// The states' names (the fit's initial state per experiment): the angle and its rate.
  static constexpr std::array<std::string_view, 2> kStateNames{"x0", "xdot0"};
  /// The two poles may be listed in any order (reported slowest first).
  static constexpr bool kInterchangeablePoles = true;
  /// The packing with one time constant for both poles (Table 3.7's tau1 = tau2).
  template <typename U>
  using Tied = GyroHoverTied<U>;
  static GyroHover Unpack(const T* p, const T& delay) { return {p[0], p[1], p[2], delay}; }
  void Pack(T* p) const {
    p[0] = K;
    p[1] = tau1;
    p[2] = tau2;
  }
  void StateSpace(Eigen::Matrix<T, 2, 2>* A, Eigen::Matrix<T, 2, 1>* B) const {
    SecondOrderMatrices(K, tau1, tau2, A, B);
  }
};

/// GyroHover with one time constant for both poles (tau1 = tau2, as Table 3.7 gives it): the
/// same model, packed as {K, tau1}.
template <typename T = double>
struct GyroHoverTied {
  static constexpr int kStates = 2, kInputs = 1, kShape = 2;
  static constexpr std::array<ParameterInfo, 2> kParameters{
      {{"K", "rad per unit input"}, {"tau1", "s", ParameterRole::kTimeConstant}}};
  static GyroHover<T> Unpack(const T* p, const T& delay) { return {p[0], p[1], p[1], delay}; }
  static void Pack(const GyroHover<T>& m, T* p) {
    p[0] = m.K;
    p[1] = m.tau1;
  }
};

/// Total rotor thrust against the motors' summed input (eqs. 3.19, 3.22):
/// sum f = K_f / (1 + tau_f s) e^(-delay_f s) sum v.
template <typename T = double>
struct RotorThrust {
  T K_f{0.0};      ///< N per unit motor input
  T tau_f{0.0};    ///< s
  T delay_f{0.0};  ///< s (a crossid extension; 0 in the thesis)
  static constexpr int kStates = 1, kInputs = 1, kShape = 2;
  static constexpr std::array<ParameterInfo, 2> kParameters{
      {{"K_f", "N per unit input"}, {"tau_f", "s", ParameterRole::kTimeConstant}}};
  static constexpr std::string_view kDelayName = "delay_f";
  static RotorThrust Unpack(const T* p, const T& delay) { return {p[0], p[1], delay}; }
  void Pack(T* p) const {
    p[0] = K_f;
    p[1] = tau_f;
  }
  void StateSpace(Eigen::Matrix<T, 1, 1>* A, Eigen::Matrix<T, 1, 1>* B) const {
    FirstOrderMatrices(K_f, tau_f, A, B);
  }
};

/// The yaw model's known numbers (the vehicle file): Jzz, the rotor's K_v and tau_f, and the
/// coupling coefficient c = (Jxx - Jyy) / Jzz.
struct YawConstants {
  double Jzz = 0, K_v = 0, tau_f = 0, coupling = 0;
};

/// Eq. 3.23 with state x = (r, Omega) and inputs (u_d = m1 - m2 + m3 - m4, w = p q); the
/// reactive-torque coefficient d (Q = d Omega) is the unknown.
template <typename T = double>
struct YawTorque {
  T d{0.0};  ///< N m per rad/s
  YawConstants known;
  static constexpr int kStates = 2, kInputs = 2, kShape = 1;
  static constexpr std::array<ParameterInfo, 1> kParameters{
      {{"d", "N m s/rad", ParameterRole::kCoefficient, -std::numeric_limits<double>::infinity(),
        std::numeric_limits<double>::infinity(),
        "the motor differential m1 - m2 + m3 - m4 has the opposite sign "
        "to the yaw rate; check the rotor numbering (docs/log-format.md)"}}};
  /// The states' names: the yaw rate and the rotors' speed differential.
  static constexpr std::array<std::string_view, 2> kStateNames{"r0", "Omega0"};
  /// The offset estimated beside d is the motor differential's (b), not the output's.
  static constexpr bool kInputOffset = true;
  static YawTorque Unpack(const T* p, const T& /*delay*/) { return {p[0], {}}; }
  void Pack(T* p) const { p[0] = d; }
  void StateSpace(Eigen::Matrix<T, 2, 2>* A, Eigen::Matrix<T, 2, 2>* B) const {
    *A << T(0.0), d / T(known.Jzz), T(0.0), T(-1.0 / known.tau_f);
    *B << T(0.0), T(known.coupling), T(known.K_v / known.tau_f), T(0.0);
  }
};

/// MATLAB procest's process-model structures (System Identification Toolbox, `idproc`): the
/// number of real poles, an integrator (I), a zero (Z), or a pair of underdamped poles (U); a
/// delay (D) is the estimator's option (ModelStructure::estimate_delay), not a structure.
///   P0   y = K e^(-Td s) u  (a pure gain; its one state is the output's constant offset)
///   P0I  y = K / s e^(-Td s) u  (an integrator: a bare airframe's torque to rate where its lag
///        lies below the band; its state is the output, its initial value the offset)
///   P1   y = K / (1 + Tp1 s) e^(-Td s) u
///   P2   y = K / ((1 + Tp1 s)(1 + Tp2 s)) e^(-Td s) u
///   P3   y = K / ((1 + Tp1 s)(1 + Tp2 s)(1 + Tp3 s)) e^(-Td s) u
///   P1I  y = K / (s (1 + Tp1 s)) e^(-Td s) u
///   P2I  y = K / (s (1 + Tp1 s)(1 + Tp2 s)) e^(-Td s) u
///   P2Z  y = K (1 + Tz s) / ((1 + Tp1 s)(1 + Tp2 s)) e^(-Td s) u
///   P2U  y = K / (1 + 2 Zeta Tw s + (Tw s)^2) e^(-Td s) u
/// An ArduPilot SystemID mixer-axis sweep's plant b e^(-Td s) / ((tau_m s + 1)(s + d)) is P2D
/// with K = b / d, Tp1 = 1 / d, Tp2 = tau_m.
enum class ProcessStructure { kP0, kP1, kP2, kP3, kP1I, kP2I, kP2Z, kP2U, kP0I };

/// The structure's name without the delay letter ("P2I"), as procest spells it.
constexpr const char* Name(ProcessStructure s) {
  switch (s) {
    case ProcessStructure::kP0:
      return "P0";
    case ProcessStructure::kP1:
      return "P1";
    case ProcessStructure::kP2:
      return "P2";
    case ProcessStructure::kP3:
      return "P3";
    case ProcessStructure::kP1I:
      return "P1I";
    case ProcessStructure::kP2I:
      return "P2I";
    case ProcessStructure::kP2Z:
      return "P2Z";
    case ProcessStructure::kP0I:
      return "P0I";
    case ProcessStructure::kP2U:
      return "P2U";
  }
  return "?";
}

/// A structure's name as the command line gives it: P, the number of poles, then D, I, Z or U in any
/// order ("P2D", "P2DI", "P1ID", "P2ZD", "P2DU"); `delay` is set when it holds D. Nothing for a
/// structure crossid has not (P3I, P3Z, P1Z, an underdamped pair with I or Z, a letter twice).
std::optional<ProcessStructure> ParseProcessStructure(std::string_view name, bool* delay);
/// What ParseProcessStructure takes, for messages.
const char* ProcessStructureSyntax();

/// The parameters of each structure, in the optimiser's order (the gain first), with their roles,
/// and the states of its canonical form.
template <ProcessStructure S>
struct ProcessLayout;
template <>
struct ProcessLayout<ProcessStructure::kP0> {
  static constexpr int kStates = 1;
  static constexpr std::array<ParameterInfo, 1> kParameters{{{"K", "output per unit input"}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP0I> {
  static constexpr int kStates = 1;
  static constexpr std::array<ParameterInfo, 1> kParameters{{{"K", "output per second per unit input"}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP1> {
  static constexpr int kStates = 1;
  static constexpr std::array<ParameterInfo, 2> kParameters{
      {{"K", "output per unit input"}, {"Tp1", "s", ParameterRole::kTimeConstant}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP2> {
  static constexpr int kStates = 2;
  static constexpr std::array<ParameterInfo, 3> kParameters{{{"K", "output per unit input"},
                                                             {"Tp1", "s", ParameterRole::kTimeConstant},
                                                             {"Tp2", "s", ParameterRole::kTimeConstant}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP3> {
  static constexpr int kStates = 3;
  static constexpr std::array<ParameterInfo, 4> kParameters{{{"K", "output per unit input"},
                                                             {"Tp1", "s", ParameterRole::kTimeConstant},
                                                             {"Tp2", "s", ParameterRole::kTimeConstant},
                                                             {"Tp3", "s", ParameterRole::kTimeConstant}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP1I> {
  static constexpr int kStates = 2;
  static constexpr std::array<ParameterInfo, 2> kParameters{
      {{"K", "output/s per unit input"}, {"Tp1", "s", ParameterRole::kTimeConstant}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP2I> {
  static constexpr int kStates = 3;
  static constexpr std::array<ParameterInfo, 3> kParameters{{{"K", "output/s per unit input"},
                                                             {"Tp1", "s", ParameterRole::kTimeConstant},
                                                             {"Tp2", "s", ParameterRole::kTimeConstant}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP2Z> {
  static constexpr int kStates = 2;
  static constexpr std::array<ParameterInfo, 4> kParameters{{{"K", "output per unit input"},
                                                             {"Tp1", "s", ParameterRole::kTimeConstant},
                                                             {"Tp2", "s", ParameterRole::kTimeConstant},
                                                             {"Tz", "s", ParameterRole::kZero}}};
};
template <>
struct ProcessLayout<ProcessStructure::kP2U> {
  static constexpr int kStates = 2;
  static constexpr std::array<ParameterInfo, 3> kParameters{
      {{"K", "output per unit input"},
       {"Tw", "s", ParameterRole::kTimeConstant},
       {"Zeta", "1", ParameterRole::kDamping, 0.01, 10.0}}};
};

/// A process model of structure S (see ProcessStructure). The output is the first state: the
/// pole-only structures in controllable canonical form (y, dy/dt, ...), P2Z in observable form.
template <typename T, ProcessStructure S>
struct Process {
  T K{0.0};     ///< output (per s, with an integrator) per unit input
  T Tp1{0.0};   ///< s
  T Tp2{0.0};   ///< s
  T Tp3{0.0};   ///< s
  T Tz{0.0};    ///< s (P2Z; negative: a non-minimum-phase zero)
  T Tw{0.0};    ///< s (P2U: 1 / natural frequency)
  T Zeta{0.0};  ///< P2U damping ratio
  T Td{0.0};    ///< s
  using Layout = ProcessLayout<S>;
  static constexpr ProcessStructure kStructure = S;
  static constexpr int kStates = Layout::kStates, kInputs = 1;
  static constexpr int kShape = static_cast<int>(Layout::kParameters.size());
  static constexpr auto kParameters = Layout::kParameters;
  static constexpr std::string_view kDelayName = "Td";
  /// Structures whose poles may be listed in any order (reported slowest first).
  static constexpr bool kInterchangeablePoles = S != ProcessStructure::kP0 && S != ProcessStructure::kP0I &&
                                                S != ProcessStructure::kP1 && S != ProcessStructure::kP1I &&
                                                S != ProcessStructure::kP2U;
  /// An integrator: the residual tests' time scale is at least a second (as for yaw).
  static constexpr bool kIntegrates =
      S == ProcessStructure::kP0I || S == ProcessStructure::kP1I || S == ProcessStructure::kP2I;
  /// The initial state carries the output's offset (an integrator's): no separate offset is fitted.
  /// P0's one state is constant: the offset too.
  static constexpr bool kOffsetInState = kIntegrates || S == ProcessStructure::kP0;
  /// P0: the output follows the input through K alone (y = x + K u).
  T Feedthrough() const requires(S == ProcessStructure::kP0) { return K; }
  /// A start for the fit's grid over one time constant tau: every pole at tau, no zero, damping 0.7.
  static void GridShape(double tau, double* p) {
    for (int i = 1; i < kShape; ++i) p[i] = tau;
    if constexpr (S == ProcessStructure::kP2Z) p[3] = 0.0;
    if constexpr (S == ProcessStructure::kP2U) p[2] = 0.7;
  }
  static Process Unpack(const T* p, const T& delay) {
    Process m;
    m.K = p[0];
    if constexpr (S == ProcessStructure::kP2U) {
      m.Tw = p[1];
      m.Zeta = p[2];
    } else if constexpr (kShape > 1) {
      m.Tp1 = p[1];
      if constexpr (kShape > 2) m.Tp2 = p[2];
      if constexpr (S == ProcessStructure::kP3) m.Tp3 = p[3];
      if constexpr (S == ProcessStructure::kP2Z) m.Tz = p[3];
    }
    m.Td = delay;
    return m;
  }
  void Pack(T* p) const {
    p[0] = K;
    if constexpr (S == ProcessStructure::kP2U) {
      p[1] = Tw;
      p[2] = Zeta;
    } else if constexpr (kShape > 1) {
      p[1] = Tp1;
      if constexpr (kShape > 2) p[2] = Tp2;
      if constexpr (S == ProcessStructure::kP3) p[3] = Tp3;
      if constexpr (S == ProcessStructure::kP2Z) p[3] = Tz;
    }
  }
  void StateSpace(Eigen::Matrix<T, kStates, kStates>* A, Eigen::Matrix<T, kStates, 1>* B) const {
    if constexpr (S == ProcessStructure::kP0) {
      *A << T(0.0);  // the offset, constant; the input reaches the output by Feedthrough
      *B << T(0.0);
    } else if constexpr (S == ProcessStructure::kP0I) {
      *A << T(0.0);  // y' = K u
      *B << K;
    } else if constexpr (S == ProcessStructure::kP1) {
      FirstOrderMatrices(K, Tp1, A, B);
    } else if constexpr (S == ProcessStructure::kP2) {
      SecondOrderMatrices(K, Tp1, Tp2, A, B);
    } else if constexpr (S == ProcessStructure::kP3) {
      // (1 + Tp1 s)(1 + Tp2 s)(1 + Tp3 s) = a3 s^3 + a2 s^2 + a1 s + 1
      const T a3 = Tp1 * Tp2 * Tp3, a2 = Tp1 * Tp2 + Tp1 * Tp3 + Tp2 * Tp3, a1 = Tp1 + Tp2 + Tp3;
      *A << T(0.0), T(1.0), T(0.0), T(0.0), T(0.0), T(1.0), T(-1.0) / a3, -a1 / a3, -a2 / a3;
      *B << T(0.0), T(0.0), K / a3;
    } else if constexpr (S == ProcessStructure::kP1I) {
      *A << T(0.0), T(1.0), T(0.0), T(-1.0) / Tp1;
      *B << T(0.0), K / Tp1;
    } else if constexpr (S == ProcessStructure::kP2I) {
      const T p = Tp1 * Tp2;
      *A << T(0.0), T(1.0), T(0.0), T(0.0), T(0.0), T(1.0), T(0.0), T(-1.0) / p, -(Tp1 + Tp2) / p;
      *B << T(0.0), T(0.0), K / p;
    } else if constexpr (S == ProcessStructure::kP2Z) {
      // (b1 s + b0) / (s^2 + a1 s + a0) in observable form: x1' = -a1 x1 + x2 + b1 u,
      // x2' = -a0 x1 + b0 u, y = x1.
      const T p = Tp1 * Tp2;
      *A << -(Tp1 + Tp2) / p, T(1.0), T(-1.0) / p, T(0.0);
      *B << K * Tz / p, K / p;
    } else {
      const T w2 = Tw * Tw;
      *A << T(0.0), T(1.0), T(-1.0) / w2, T(-2.0) * Zeta / Tw;
      *B << T(0.0), K / w2;
    }
  }
};

template <typename T = double>
using ProcessP0 = Process<T, ProcessStructure::kP0>;
template <typename T = double>
using ProcessP0I = Process<T, ProcessStructure::kP0I>;
template <typename T = double>
using ProcessP1 = Process<T, ProcessStructure::kP1>;
template <typename T = double>
using ProcessP2 = Process<T, ProcessStructure::kP2>;
template <typename T = double>
using ProcessP3 = Process<T, ProcessStructure::kP3>;
template <typename T = double>
using ProcessP1I = Process<T, ProcessStructure::kP1I>;
template <typename T = double>
using ProcessP2I = Process<T, ProcessStructure::kP2I>;
template <typename T = double>
using ProcessP2Z = Process<T, ProcessStructure::kP2Z>;
template <typename T = double>
using ProcessP2U = Process<T, ProcessStructure::kP2U>;

/// The model family of M (a model for double) on the scalar T: FirstOrderRate<double> -> FirstOrderRate<T>.
template <typename M, typename T>
struct Rebind;
template <template <typename> class M, typename U, typename T>
struct Rebind<M<U>, T> {
  using type = M<T>;
};
template <typename U, ProcessStructure S, typename T>
struct Rebind<Process<U, S>, T> {
  using type = Process<T, S>;
};
template <typename M, typename T>
using WithScalar = typename Rebind<M, T>::type;

/// The output's direct feedthrough of the first input, y = x(0) + D u (0 for a model without one).
template <typename T, typename Model>
T FeedthroughOf(const Model& m) {
  if constexpr (requires { m.Feedthrough(); }) {
    return m.Feedthrough();
  } else {
    return T(0.0);
  }
}

/// The model's state derivative A x + B u, the one place a simulation evaluates its dynamics.
template <typename Model, typename T, int N, int M>
Eigen::Matrix<T, N, 1> Derivative(const Model& m, const Eigen::Matrix<T, N, 1>& x,
                                  const Eigen::Matrix<T, M, 1>& u) {
  Eigen::Matrix<T, N, N> A;
  Eigen::Matrix<T, N, M> B;
  m.StateSpace(&A, &B);
  return A * x + B * u;
}

/// The model's delay (0 for models without one).
template <typename Model>
double DelayOf(const Model& m) {
  if constexpr (requires { m.delay; }) {
    return m.delay;
  } else if constexpr (requires { m.delay_f; }) {
    return m.delay_f;
  } else if constexpr (requires { m.Td; }) {
    return m.Td;
  } else {
    return 0.0;
  }
}

/// H(j w) from the first input to the output, from the model's own state-space matrices:
/// C (j w I - A)^-1 B e^(-j w delay) with C = [1 0 ...]. w in rad/s.
template <typename Model>
std::complex<double> FrequencyResponse(const Model& m, double w) {
  constexpr int N = Model::kStates, M = Model::kInputs;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, M> B;
  m.StateSpace(&A, &B);
  using C = std::complex<double>;
  const Eigen::Matrix<C, N, N> sIA = C(0, w) * Eigen::Matrix<C, N, N>::Identity() - A.template cast<C>();
  // An input that reaches no state (a pure gain's) has no response through them, at w = 0 too.
  const C through = B.col(0).isZero() ? C(0.0) : C(sIA.partialPivLu().solve(B.template cast<C>().col(0))(0));
  return (through + FeedthroughOf<double>(m)) * std::exp(C(0, -w * DelayOf(m)));
}

/// H(e^jwh) from the first input to the output of the model as the time-domain fit simulates it
/// at the sample interval h: discretised exactly (DiscretiseFoh: the input interpolated linearly
/// between samples, or held when `zero_order_hold`), x[k+1] = Phi x[k] + G0 u[k] + G1 (u[k+1] -
/// u[k]), so C (zI - Phi)^-1 (G0 + G1 (z - 1)); its delay as the fit applies it, whole samples and
/// the fraction f between two, z^-n (1 - f + f z^-1). Below about a tenth of the sample rate it is
/// the continuous FrequencyResponse; towards the Nyquist frequency the hold's phase (half a sample)
/// and the interpolation's gain set it apart.
template <typename Model>
std::vector<std::complex<double>> DiscreteFrequencyResponses(const Model& m, std::span<const double> w,
                                                             double h, bool zero_order_hold) {
  constexpr int N = Model::kStates, M = Model::kInputs;
  using C = std::complex<double>;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, M> B;
  m.StateSpace(&A, &B);
  const FohDiscrete<double, N, M> d = DiscretiseFoh<double, N, M>(A, B, h);  // once for every w
  const double samples = DelayOf(m) / h;
  const double whole = std::floor(samples), f = samples - whole;
  std::vector<C> out;
  out.reserve(w.size());
  for (const double wk : w) {
    const C z = std::exp(C(0.0, wk * h));
    Eigen::Matrix<C, N, 1> g = d.g0.template cast<C>().col(0);
    if (!zero_order_hold) g += (z - 1.0) * d.g1.template cast<C>().col(0);
    const Eigen::Matrix<C, N, N> zI = z * Eigen::Matrix<C, N, N>::Identity() - d.phi.template cast<C>();
    const C through = g.isZero() ? C(0.0) : C(zI.partialPivLu().solve(g)(0));
    out.push_back((through + FeedthroughOf<double>(m)) * std::pow(z, -whole) * (1.0 - f + f / z));
  }
  return out;
}

/// One frequency of DiscreteFrequencyResponses.
template <typename Model>
std::complex<double> DiscreteFrequencyResponse(const Model& m, double w, double h, bool zero_order_hold) {
  return DiscreteFrequencyResponses(m, std::span<const double>(&w, 1), h, zero_order_hold).front();
}

/// Any identified model, as the estimator returns it and validate and the report take it.
using ProcessModel = std::variant<FirstOrderRate<>, GyroHover<>, RotorThrust<>, YawTorque<>, ProcessP1<>,
                                  ProcessP2<>, ProcessP3<>, ProcessP1I<>, ProcessP2I<>, ProcessP2Z<>,
                                  ProcessP2U<>, ProcessP0<>, ProcessP0I<>>;

/// The model's declared parameters (kParameters), its delay last (role kDelay, unit s) when it has
/// one: what every stage reads of a parameter's name, unit, role and bounds.
std::vector<ParameterInfo> DeclaredParameters(const ProcessModel& m);

/// The model's parameters in order, its delay last when it has one: names, and values read
/// from or written into a flat vector (the report's Monte Carlo band perturbs them).
std::vector<std::string> ParameterNames(const ProcessModel& m);
std::vector<double> ParameterValues(const ProcessModel& m);
/// `like` with its parameters replaced by `values` (ParameterNames' order); the yaw model's
/// known constants are kept. Throws std::invalid_argument for a vector of the wrong size.
ProcessModel WithParameterValues(const ProcessModel& like, const std::vector<double>& values);

/// A one-pole model (FirstOrderRate, P1) whose time constant is 0 is the gain with a delay it
/// reduces to: the P0 with that gain and delay (how identify writes a lag below one sample that the
/// data cannot determine, docs/identification.md). Every other model is returned as it is. What
/// simulates or evaluates a model read from a vehicle file goes through it.
ProcessModel Reduced(const ProcessModel& m);
/// Whether Reduced(m) is another model than m.
bool IsReduced(const ProcessModel& m);

/// The model's delay and its frequency response, whichever model it is.
double DelayOf(const ProcessModel& m);
/// The model's slowest time constant, s (the residual tests' time scale): the largest of its
/// time constants; for the yaw model, whose rate integrates the torque, 1 s (an integrator's
/// error builds up over seconds, not over its rotor lag tau_f).
double TimeScale(const ProcessModel& m);
std::complex<double> FrequencyResponse(const ProcessModel& m, double w);
std::complex<double> DiscreteFrequencyResponse(const ProcessModel& m, double w, double h,
                                               bool zero_order_hold);
std::vector<std::complex<double>> DiscreteFrequencyResponses(const ProcessModel& m, std::span<const double> w,
                                                             double h, bool zero_order_hold);

}  // namespace crossid
