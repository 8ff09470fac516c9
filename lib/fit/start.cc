#include "fit/start.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace crossid {

// One window alone would be the fastest part of a sweep, a narrow band in which a gain, a lag and a
// delay trade off (a hover flight's start came out with tau 3.5x and K 8x the truth); windows from
// across the record see the whole band.
std::vector<Experiment> StartWindows(const Experiment& e, std::size_t cap, std::size_t parts) {
  if (e.y.size() <= cap) return {e};
  const std::size_t len = cap / parts, stretch = e.y.size() / parts;
  const auto step2 = [&](std::size_t k) { return k ? (e.u[k] - e.u[k - 1]) * (e.u[k] - e.u[k - 1]) : 0.0; };
  std::vector<Experiment> out;
  for (std::size_t part = 0; part < parts; ++part) {
    const std::size_t lo = part * stretch, hi = part + 1 == parts ? e.y.size() : lo + stretch;
    double moved = 0, best = -1;
    std::size_t at = lo;
    for (std::size_t k = lo; k < hi; ++k) {
      moved += step2(k);
      if (k >= lo + len) moved -= step2(k - len);
      if (k + 1 >= lo + len && moved > best) {
        best = moved;
        at = k + 1 - len;
      }
    }
    Experiment w;
    w.source = e.source;
    w.h = e.h;
    w.t0 = e.t0 + static_cast<double>(at) * e.h;
    w.t1 = w.t0 + static_cast<double>(len - 1) * e.h;
    w.u = e.u.Sub(at, len);  // windows of the record, not copies
    w.y = e.y.Sub(at, len);
    if (!e.w.empty()) w.w = e.w.Sub(at, len);
    out.push_back(std::move(w));
  }
  return out;
}

std::vector<double> TimeConstantGrid(double tau_min, double tau_max, double h) {
  const double lo = std::max(tau_min, h / 4), hi = std::min(tau_max, 4.0);
  const int m = 24;
  std::vector<double> taus;
  for (int i = 0; i < m; ++i) taus.push_back(lo * std::pow(hi / lo, i / (m - 1.0)));
  return taus;
}

std::vector<double> DelayGrid(const ModelStructure& s, const FitOptions& o, double h) {
  if (!s.estimate_delay) return {s.fixed_delay};
  std::vector<double> delays;
  const int nmax = static_cast<int>(std::floor(o.max_delay_s / h + 1e-9));
  for (int n = 0; n <= nmax; ++n) delays.push_back(n * h);
  return delays;
}

StartPoint SearchDelays(int nmax, double h, const std::function<StartPoint(const std::vector<double>&)>& grid,
                        int* searched) {
  if (nmax + 1 <= kCoarseDelays) {
    std::vector<double> all;
    for (int n = 0; n <= nmax; ++n) all.push_back(n * h);
    *searched = static_cast<int>(all.size());
    return grid(all);
  }
  const int step = (nmax + kCoarseDelays - 1) / kCoarseDelays;
  std::vector<double> coarse;
  for (int n = 0; n <= nmax; n += step) coarse.push_back(n * h);
  const StartPoint c = grid(coarse);
  const int best = static_cast<int>(std::lround(c.delay / h));
  std::vector<double> fine;
  for (int n = std::max(0, best - step); n <= std::min(nmax, best + step); ++n) fine.push_back(n * h);
  StartPoint st = grid(fine);
  *searched = static_cast<int>(coarse.size() + fine.size());
  return st.cost <= c.cost ? st : c;
}

Eigen::VectorXd SolveScaledNormalEquations(const Eigen::MatrixXd& G, const Eigen::VectorXd& b) {
  Eigen::VectorXd dsc = G.diagonal().cwiseSqrt();
  for (Eigen::Index a = 0; a < dsc.size(); ++a) dsc(a) = dsc(a) > 0 ? 1.0 / dsc(a) : 1.0;
  const Eigen::MatrixXd Gs = dsc.asDiagonal() * G * dsc.asDiagonal();
  return dsc.asDiagonal() * Gs.ldlt().solve(dsc.asDiagonal() * b);
}

Eigen::VectorXd SolveLeastSquares(const Eigen::MatrixXd& X, const Eigen::VectorXd& Y, double* cost) {
  const Eigen::VectorXd beta = X.colPivHouseholderQr().solve(Y);
  *cost = (Y - X * beta).squaredNorm();
  return beta;
}

Eigen::VectorXd SolveMinimumNorm(const Eigen::MatrixXd& G, const Eigen::VectorXd& b) {
  return G.completeOrthogonalDecomposition().solve(b);
}

}  // namespace crossid
