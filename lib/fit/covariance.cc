#include "fit/covariance.h"

#include <limits>

namespace crossid {

Eigen::MatrixXd PseudoInverse(const Eigen::MatrixXd& H, bool* ok) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  const double top = H.size() ? eig.eigenvalues().cwiseAbs().maxCoeff() : 0.0;
  Eigen::VectorXd inv = eig.eigenvalues();
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv(i) = inv(i) > 1e-14 * top ? 1.0 / inv(i) : 0.0;
  *ok = eig.info() == Eigen::Success && top > 0;
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

Eigen::MatrixXd FreeBlock(const Eigen::MatrixXd& M, const std::vector<bool>& fixed) {
  std::vector<Eigen::Index> free_index;
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    if (!fixed[static_cast<std::size_t>(i)]) free_index.push_back(i);
  const auto nf = static_cast<Eigen::Index>(free_index.size());
  Eigen::MatrixXd F(nf, nf);
  for (Eigen::Index a = 0; a < nf; ++a)
    for (Eigen::Index b = 0; b < nf; ++b)
      F(a, b) = M(free_index[static_cast<std::size_t>(a)], free_index[static_cast<std::size_t>(b)]);
  return F;
}

Eigen::MatrixXd UnscaledCovariance(const Eigen::MatrixXd& H, const std::vector<bool>& fixed, int leading,
                                   bool* ok) {
  return PseudoInverse(FreeBlock(H, fixed), ok).topLeftCorner(leading, leading);
}

Eigen::MatrixXd ColouredCovariance(const Eigen::MatrixXd& H, const Eigen::MatrixXd& B,
                                   const std::vector<bool>& fixed, int leading, double innovation_variance) {
  bool ok = false;
  const Eigen::MatrixXd C = PseudoInverse(FreeBlock(H, fixed), &ok);
  if (!ok) return Eigen::MatrixXd::Constant(leading, leading, std::numeric_limits<double>::quiet_NaN());
  return (innovation_variance * C * FreeBlock(B, fixed) * C).topLeftCorner(leading, leading);
}

}  // namespace crossid
