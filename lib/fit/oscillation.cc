#include "fit/oscillation.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/error.h"
#include "fit/estimator.h"
#include "fit/solver.h"

namespace crossid {
namespace {

struct DampedResidual {
  DampedResidual(const std::vector<double>& t, std::span<const double> y) : t_(t), y_(y) {}
  template <typename T>
  bool operator()(const T* p, T* r) const {  // p: A, sigma, wd, phi, c
    for (std::size_t i = 0; i < t_.size(); ++i) {
      r[i] = T(y_[i]) - (p[4] + p[0] * exp(-p[1] * T(t_[i])) * sin(p[2] * T(t_[i]) + p[3]));
    }
    return true;
  }
  const std::vector<double>& t_;
  std::span<const double> y_;
};

}  // namespace

DampedSine FitDampedSine(std::span<const double> t0, std::span<const double> y) {
  if (t0.size() != y.size() || t0.size() < 20) throw Error("the oscillation record is too short to fit");
  std::vector<double> t(t0.size());
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = t0[i] - t0[0];
  double mean = 0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(y.size());
  // Zero crossings give the period; the first samples give amplitude and phase.
  std::vector<double> cross;
  for (std::size_t i = 1; i < y.size(); ++i) {
    const double a = y[i - 1] - mean, b = y[i] - mean;
    if ((a < 0) != (b < 0)) cross.push_back(t[i - 1] + a / (a - b) * (t[i] - t[i - 1]));
  }
  if (cross.size() < 3)
    throw Error(fmt::format("{} zero crossings: the record holds no oscillation", cross.size()));
  const double half = (cross.back() - cross.front()) / static_cast<double>(cross.size() - 1);
  const double wd0 = std::numbers::pi / half;
  double amp0 = 0;
  for (std::size_t i = 0; i < y.size() && t[i] < 2 * half; ++i) amp0 = std::max(amp0, std::abs(y[i] - mean));
  double p[5] = {amp0, 0.01, wd0, 0, mean};
  // The phase: y(0) - mean = A sin(phi), rising or falling.
  const double s0 = std::clamp((y[0] - mean) / amp0, -1.0, 1.0);
  p[3] = (y[1] >= y[0]) ? std::asin(s0) : std::numbers::pi - std::asin(s0);
  ceres::Problem problem;
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DampedResidual, ceres::DYNAMIC, 5>(
                               new DampedResidual(t, y), static_cast<int>(t.size())),
                           nullptr, p);
  problem.SetParameterLowerBound(p, 1, 0.0);
  ceres::Solver::Options so = QuietSolverOptions();
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  if (!sum.IsSolutionUsable()) throw Error("the damped-sinusoid fit did not converge");
  DampedSine d;
  d.amplitude = std::abs(p[0]);
  d.wd = std::abs(p[2]);
  d.wn = std::sqrt(d.wd * d.wd + p[1] * p[1]);
  d.zeta = p[1] / d.wn;
  d.phase = p[3];
  d.offset = p[4];
  d.period_damped = 2 * std::numbers::pi / d.wd;
  d.period_undamped = 2 * std::numbers::pi / d.wn;
  std::vector<double> yhat(y.size());
  for (std::size_t i = 0; i < y.size(); ++i)
    yhat[i] = p[4] + p[0] * std::exp(-p[1] * t[i]) * std::sin(p[2] * t[i] + p[3]);
  d.fit_percent = FitPercent(y, yhat);
  return d;
}

}  // namespace crossid
