#include "fit/levenberg_marquardt.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace crossid {
namespace {

// Takes parameter i out of a step: no gradient, decoupled from the others.
void Hold(Eigen::MatrixXd* H, Eigen::VectorXd* g, int i) {
  H->row(i).setZero();
  H->col(i).setZero();
  (*H)(i, i) = 1;
  (*g)(i) = 0;
}

// The cost, J^T J and J^T r at v, the fixed parameters held.
double Linearize(const NormalEquationProblem& problem, const BoxConstraints& box, const Eigen::VectorXd& v,
                 Eigen::MatrixXd* H, Eigen::VectorXd* g) {
  const double c = problem.Linearize(v, H, g);
  for (int i = 0; i < problem.size(); ++i)
    if (box.fixed[static_cast<std::size_t>(i)]) Hold(H, g, i);
  return c;
}

// The Levenberg-Marquardt step at x: parameters held at a bound by the gradient take no part in it
// (an active set), so the others move as they would with those fixed.
Eigen::VectorXd Step(const Eigen::VectorXd& x, const Eigen::MatrixXd& H, const Eigen::VectorXd& g,
                     const BoxConstraints& box, const Eigen::VectorXd& scale, double radius) {
  const auto m = x.size();
  Eigen::MatrixXd Ha = H;
  Eigen::VectorXd ga = g;
  for (Eigen::Index i = 0; i < m; ++i)
    if ((x(i) <= box.lower(i) && g(i) > 0) || (x(i) >= box.upper(i) && g(i) < 0))
      Hold(&Ha, &ga, static_cast<int>(i));
  const Eigen::MatrixXd Hs = scale.asDiagonal() * Ha * scale.asDiagonal();
  const Eigen::VectorXd gs = scale.cwiseProduct(ga);
  Eigen::MatrixXd A = Hs;
  for (Eigen::Index i = 0; i < m; ++i) A(i, i) += std::clamp(Hs(i, i), 1e-6, 1e32) / radius;
  const Eigen::VectorXd step = scale.cwiseProduct(A.ldlt().solve(-gs));
  Eigen::VectorXd xn = box.Project(x + step);
  for (Eigen::Index i = 0; i < m; ++i)
    if (box.fixed[static_cast<std::size_t>(i)]) xn(i) = x(i);
  return xn;
}

}  // namespace

BoxConstraints BoxConstraints::Free(int m) {
  BoxConstraints b;
  b.lower = Eigen::VectorXd::Constant(m, -std::numeric_limits<double>::infinity());
  b.upper = Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity());
  b.fixed.assign(static_cast<std::size_t>(m), false);
  return b;
}

Eigen::VectorXd BoxConstraints::Project(Eigen::VectorXd v) const {
  for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = std::clamp(v(i), lower(i), upper(i));
  return v;
}

std::string LevenbergMarquardtSummary::BriefReport() const {
  return fmt::format("Streaming Levenberg-Marquardt: {} iterations, cost {:.6g} -> {:.6g}, {}", iterations,
                     initial_cost, final_cost, message);
}

LevenbergMarquardtSummary SolveLevenbergMarquardt(const NormalEquationProblem& problem, Eigen::VectorXd x,
                                                  const BoxConstraints& box,
                                                  const LevenbergMarquardtOptions& o) {
  const int m = problem.size();
  Eigen::MatrixXd H, Hn;
  Eigen::VectorXd g, gn;
  double cost = Linearize(problem, box, x, &H, &g);
  LevenbergMarquardtSummary out;
  out.initial_cost = cost;
  // Jacobi scaling of the columns, fixed at the start (Ceres: 1 / (1 + |J_j|)).
  Eigen::VectorXd scale(m);
  for (int i = 0; i < m; ++i) scale(i) = 1.0 / (1.0 + std::sqrt(std::max(0.0, H(i, i))));
  double radius = 1e4, decrease = 2;
  int iterations = 1;  // Ceres counts the evaluation at the start as iteration 0
  const char* why = "maximum number of iterations reached";
  bool converged = false;
  for (int it = 0; it < o.max_iterations; ++it) {
    // Projected gradient (Ceres' gradient tolerance).
    if ((x - box.Project(x - g)).lpNorm<Eigen::Infinity>() <= o.gradient_tolerance) {
      converged = true;
      why = "gradient tolerance reached";
      break;
    }
    const Eigen::VectorXd xn = Step(x, H, g, box, scale, radius);
    const Eigen::VectorXd dx = xn - x;
    ++iterations;
    if (dx.norm() <= (x.norm() + o.parameter_tolerance) * o.parameter_tolerance) {
      converged = true;
      why = "parameter tolerance reached";
      break;
    }
    const double model_change = -(g.dot(dx) + 0.5 * dx.dot(H * dx));
    // The trial point linearised at once (from a start near the optimum nearly every step is
    // taken, and a separate cost pass would then repeat the simulation).
    const double cost_new = Linearize(problem, box, xn, &Hn, &gn);
    const auto take = [&] {
      x = xn;
      cost = cost_new;
      H.swap(Hn);
      g.swap(gn);
    };
    if (std::isfinite(cost_new) && std::abs(cost - cost_new) <= o.function_tolerance * cost) {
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
  out.x = std::move(x);
  out.H = std::move(H);
  out.iterations = iterations;
  out.converged = converged;
  out.final_cost = cost;
  out.message = why;
  return out;
}

}  // namespace crossid
