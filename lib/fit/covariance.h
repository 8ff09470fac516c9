// The estimates' covariance from the normal equations: the classical sigma^2 (J^T J)^-1 and the one
// corrected for the residual's colour (Morelli and Klein: C (sigma_w^2 Z^T Z) C with C = (J^T J)^+
// and Z = J / A(q), the rows filtered by the residual's noise model). Over the free parameters only,
// with the pseudo-inverse of Ceres' DENSE_SVD covariance.
#pragma once

#include <Eigen/Dense>
#include <vector>

namespace crossid {

/// The pseudo-inverse of a symmetric positive semi-definite H, eigenvalues below 1e-14 of the
/// largest dropped (as Ceres' DENSE_SVD covariance); *ok false when H is zero or not decomposed.
Eigen::MatrixXd PseudoInverse(const Eigen::MatrixXd& H, bool* ok);

/// The rows and columns of M whose parameters are not fixed.
Eigen::MatrixXd FreeBlock(const Eigen::MatrixXd& M, const std::vector<bool>& fixed);

/// (J^T J)^+ over the free parameters, its leading `leading` x `leading` block (the model's
/// parameters and delay come first, free). NaN-free; *ok false when singular.
Eigen::MatrixXd UnscaledCovariance(const Eigen::MatrixXd& H, const std::vector<bool>& fixed, int leading,
                                   bool* ok);

/// innovation C B C over the free parameters (C = (J^T J)^+, B = Z^T Z), its leading block; NaN
/// when J^T J is singular.
Eigen::MatrixXd ColouredCovariance(const Eigen::MatrixXd& H, const Eigen::MatrixXd& B,
                                   const std::vector<bool>& fixed, int leading, double innovation_variance);

}  // namespace crossid
