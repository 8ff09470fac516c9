// Levenberg-Marquardt on normal equations that a problem streams (J^T J and J^T r summed sample by
// sample, never the N x p Jacobian), with box constraints, fixed parameters and an active set: the
// streaming path of the output-error fit. Non-template: the model kinds feed it through
// NormalEquationProblem. The trust region follows Ceres' LM (Jacobi scaling fixed at the start,
// the same step acceptance and radius update, Ceres' meanings of the three tolerances).
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

namespace crossid {

/// A least-squares problem 0.5 |r(x)|^2 by its normal equations.
class NormalEquationProblem {
 public:
  virtual ~NormalEquationProblem() = default;
  virtual int size() const = 0;
  /// The cost 0.5 r^T r, H = J^T J and g = J^T r at x (J = dr/dx).
  virtual double Linearize(const Eigen::VectorXd& x, Eigen::MatrixXd* H, Eigen::VectorXd* g) const = 0;
};

/// Bounds of each parameter (infinite where free) and the parameters held at their start.
struct BoxConstraints {
  Eigen::VectorXd lower, upper;
  std::vector<bool> fixed;
  /// Unbounded and free, for m parameters.
  static BoxConstraints Free(int m);
  /// v with every entry clamped to its bounds.
  Eigen::VectorXd Project(Eigen::VectorXd v) const;
};

struct LevenbergMarquardtOptions {
  int max_iterations = 100;
  double function_tolerance = 1e-14, gradient_tolerance = 1e-14, parameter_tolerance = 1e-12;
};

struct LevenbergMarquardtSummary {
  Eigen::VectorXd x;   ///< the solution
  Eigen::MatrixXd H;   ///< J^T J at x, the fixed parameters decoupled (unit diagonal, zero rows)
  int iterations = 0;  ///< as Ceres counts them: the evaluation at the start is iteration 0
  bool converged = false;
  double initial_cost = 0, final_cost = 0;
  std::string message;  ///< why it stopped ("function tolerance reached", ...)
  std::string BriefReport() const;
};

/// Minimises problem's cost from x0 within the constraints.
LevenbergMarquardtSummary SolveLevenbergMarquardt(const NormalEquationProblem& problem, Eigen::VectorXd x0,
                                                  const BoxConstraints& box,
                                                  const LevenbergMarquardtOptions& options);

}  // namespace crossid
