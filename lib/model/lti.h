// Continuous-time linear models, discretised exactly, for any scalar type (double for
// simulation, ceres::Jet for automatic differentiation in the estimator).
//
//   dx/dt = A x + B u,   y = C x
//
// with the input u treated as a sampled continuous signal: linear between samples (a
// first-order hold, MATLAB's InterSample 'foh'). Over one sample interval h,
//   x[k+1] = Phi x[k] + G0 u[k] + G1 (u[k+1] - u[k]),
// where Phi, G0 and G1 are blocks of exp(M h) for the augmented matrix
//   M = [A B 0; 0 0 I/h; 0 0 0]
// (the input and its slope appended to the state). No Euler step, no zero-order hold.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <type_traits>
#include <vector>

namespace crossid {

/// The value of a scalar: the number itself, or the value part of an autodiff Jet (any
/// type with a member `a`), without naming Ceres here.
template <typename T>
double ScalarValue(const T& x) {
  if constexpr (std::is_arithmetic_v<T>) {
    return static_cast<double>(x);
  } else {
    return ScalarValue(x.a);
  }
}

/// Matrix exponential by scaling and squaring with a 16-term Taylor series, templated so
/// it differentiates through Jets. The scaling makes the scaled matrix's norm at most 1/4,
/// where the truncation error is below 1e-20; the choice of scaling uses only the value
/// part, so derivatives are those of one smooth approximant. (Eigen's MatrixFunctions
/// module does not take autodiff scalars.) Meant for the small matrices of process models.
template <typename T, int N>
Eigen::Matrix<T, N, N> Expm(const Eigen::Matrix<T, N, N>& m) {
  const int n = static_cast<int>(m.rows());
  double norm = 0;
  for (int i = 0; i < n; ++i) {
    double row = 0;
    for (int j = 0; j < n; ++j) row += std::abs(ScalarValue(m(i, j)));
    norm = std::max(norm, row);
  }
  int s = 0;
  if (norm > 0.25) s = static_cast<int>(std::ceil(std::log2(norm / 0.25)));
  const Eigen::Matrix<T, N, N> a = m * T(std::ldexp(1.0, -s));
  Eigen::Matrix<T, N, N> e = Eigen::Matrix<T, N, N>::Identity(n, n);
  Eigen::Matrix<T, N, N> term = e;
  for (int k = 1; k <= 16; ++k) {
    term = (term * a) * T(1.0 / k);
    e += term;
  }
  for (int i = 0; i < s; ++i) e = e * e;
  return e;
}

/// Exact first-order-hold discretisation of (A, B) over h.
template <typename T, int N, int M>
struct FohDiscrete {
  Eigen::Matrix<T, N, N> phi;
  Eigen::Matrix<T, N, M> g0;  ///< multiplies u[k]
  Eigen::Matrix<T, N, M> g1;  ///< multiplies u[k+1] - u[k]
};

template <typename T, int N, int M>
FohDiscrete<T, N, M> DiscretiseFoh(const Eigen::Matrix<T, N, N>& A, const Eigen::Matrix<T, N, M>& B,
                                   double h) {
  constexpr int S = N + 2 * M;
  Eigen::Matrix<T, S, S> aug = Eigen::Matrix<T, S, S>::Zero();
  aug.template block<N, N>(0, 0) = A * T(h);
  aug.template block<N, M>(0, N) = B * T(h);
  for (int i = 0; i < M; ++i) aug(N + i, N + M + i) = T(1.0);  // d(u)/d(t/h) = slope: (u[k+1]-u[k])
  const Eigen::Matrix<T, S, S> e = Expm<T, S>(aug);
  FohDiscrete<T, N, M> d;
  d.phi = e.template block<N, N>(0, 0);
  d.g0 = e.template block<N, M>(0, N);
  d.g1 = e.template block<N, M>(0, N + M);
  return d;
}

}  // namespace crossid
