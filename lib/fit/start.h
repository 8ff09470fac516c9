// The output-error fit's starting point, the parts that do not depend on the model kind: where a
// long record is best excited (windows for the start), the grid of time constants, the delays to
// try in whole samples, and a coarse-then-fine search over many delays. The per-kind grid itself
// (linear parameters by least squares at each grid point) is in lib/fit/kind_fit.h.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <limits>
#include <vector>

#include "fit/estimator.h"

namespace crossid {

/// A starting point: packed model parameters, the delay, and each experiment's nuisance
/// parameters (offsets and initial state), with the cost there.
struct StartPoint {
  std::vector<double> p;
  double delay = 0;
  std::vector<std::vector<double>> nu;
  double cost = std::numeric_limits<double>::infinity();
};

/// The start sees at most this many samples of each experiment (kStartParts windows of it).
constexpr std::size_t kStartSamples = 20000, kStartParts = 4;
/// Over more delays than this the search is coarse first, then refined about its best.
constexpr int kCoarseDelays = 48;

/// In each of `parts` equal stretches of `e`, the window of cap / parts samples in which the input
/// moves most (the largest sum of squared steps); `e` itself when it has at most `cap` samples.
std::vector<Experiment> StartWindows(const Experiment& e, std::size_t cap, std::size_t parts);

/// 24 time constants spaced logarithmically from max(tau_min, h / 4) to min(tau_max, 4 s).
std::vector<double> TimeConstantGrid(double tau_min, double tau_max, double h);

/// The delays a start tries: every whole sample up to the search range when the delay is
/// estimated, else the fixed delay alone.
std::vector<double> DelayGrid(const ModelStructure& s, const FitOptions& o, double h);

/// The best start over the whole-sample delays 0..nmax: `grid` at every one of them, or, over more
/// than kCoarseDelays, at a coarse grid and then at whole samples about its best. `searched`
/// receives the number of delays tried.
StartPoint SearchDelays(int nmax, double h, const std::function<StartPoint(const std::vector<double>&)>& grid,
                        int* searched);

/// The linear least squares of the grid, compiled once rather than in every kind's unit: the
/// normal equations G beta = b solved after scaling G to a unit diagonal (LDLT; a zero column is
/// left unscaled), ...
Eigen::VectorXd SolveScaledNormalEquations(const Eigen::MatrixXd& G, const Eigen::VectorXd& b);
/// ... min |Y - X beta| by column-pivoting QR, its residual sum of squares in `cost`, ...
Eigen::VectorXd SolveLeastSquares(const Eigen::MatrixXd& X, const Eigen::VectorXd& Y, double* cost);
/// ... and the minimum-norm solution of G beta = b (a complete orthogonal decomposition) for a
/// G that may be singular.
Eigen::VectorXd SolveMinimumNorm(const Eigen::MatrixXd& G, const Eigen::VectorXd& b);

}  // namespace crossid
