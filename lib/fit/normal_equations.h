// The streaming solver's accumulators: J^T J, J^T r and r^T r summed row by row without storing
// the N x p Jacobian, raw and filtered by the residual's noise model (Morelli and Klein's colour
// correction of the Cramer-Rao bound). Header-only: each model kind's pass fills them inline.
#pragma once

#include <Eigen/Dense>
#include <cstddef>
#include <vector>

#include "common/dot.h"

namespace crossid::fit_detail {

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
  // By Dot (built for AVX2 and FMA as well as the baseline, which Eigen's dot here is not): the
  // sums are a third of a pass.
  void Flush() {
    const auto n = static_cast<std::size_t>(filled_);
    for (int a = 0; a <= D; ++a)
      for (int b = 0; b <= a; ++b) hh_(a, b) += Dot(rows_.col(a).data(), rows_.col(b).data(), n);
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

}  // namespace crossid::fit_detail
