// Seeded synthetic flights for the estimator tests: the process models integrated with RK4
// at 1 kHz on an analytic input (a pilot-like chirp), then sampled, with sensor noise. The
// path is independent of the estimator's exact FOH discretisation.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>

#include "fit/estimator.h"
#include "model/models.h"

namespace crossid::test {

struct SweepInput {
  double f0 = 0.2, f1 = 3.0, duration = 40, amplitude = 0.12, offset = 0.0, lead = 3;
  double wander = 0.15;
  double operator()(double t) const {
    const double s = t - lead;
    if (s < 0 || s > duration) return offset;
    const double k = (f1 - f0) / duration;
    double amp = amplitude * (1 + wander * std::sin(2 * std::numbers::pi * 0.07 * t + 0.3));
    const double edge = std::min(s, duration - s);  // the pilot eases in and out: no jump
    if (edge < 1.0) amp *= 0.5 - 0.5 * std::cos(std::numbers::pi * edge);
    return offset + amp * std::sin(2 * std::numbers::pi * (f0 + 0.5 * k * s) * s);
  }
  double Total() const { return duration + 2 * lead; }
};

/// dx/dt = A x + B [u(t - delay); w(t)], y = x(0) + noise, sampled at `rate`.
template <int N>
Experiment Synthesize(const Eigen::Matrix<double, N, N>& A, const Eigen::Matrix<double, N, Eigen::Dynamic>& B,
                      const std::function<double(double)>& u, const std::function<double(double)>& w,
                      double delay, double rate, double duration, double noise_std, std::uint64_t seed,
                      Eigen::Matrix<double, N, 1> x0 = Eigen::Matrix<double, N, 1>::Zero(),
                      double y_offset = 0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, noise_std);
  // RK4 at 1 ms, or at the sample interval when that is shorter (a 2 kHz log).
  double dt = 1e-3;
  auto in = [&](double t) {
    Eigen::VectorXd v(B.cols());
    v(0) = u(t - delay);
    if (B.cols() > 1) v(1) = w(t);
    return v;
  };
  auto f = [&](double t, const Eigen::Matrix<double, N, 1>& x) -> Eigen::Matrix<double, N, 1> {
    return A * x + B * in(t);
  };
  Experiment e;
  e.source = "synthetic.log";
  e.h = 1.0 / rate;
  Eigen::Matrix<double, N, 1> x = x0;
  double t = 0;
  const auto n = static_cast<std::size_t>(std::floor(duration * rate)) + 1;
  const int sub = std::max(1, static_cast<int>(std::lround(e.h / dt)));
  dt = e.h / sub;
  for (std::size_t k = 0; k < n; ++k) {
    const double tk = static_cast<double>(k) * e.h;
    e.u.Mutable().push_back(u(tk));
    if (B.cols() > 1) e.w.Mutable().push_back(w(tk));
    e.y.Mutable().push_back(x(0) + y_offset + g(rng));
    for (int s = 0; s < sub; ++s) {
      const auto k1 = f(t, x), k2 = f(t + dt / 2, x + dt / 2 * k1), k3 = f(t + dt / 2, x + dt / 2 * k2),
                 k4 = f(t + dt, x + dt * k3);
      x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      t += dt;
    }
  }
  e.t0 = 0;
  e.t1 = static_cast<double>(n - 1) * e.h;
  return e;
}

/// A single-input model's open-loop sweep: `in` through M's own state-space matrices with its delay,
/// sampled at `rate` with white output noise of std `noise`, seeded.
template <typename M>
Experiment ModelSweep(const M& m, const SweepInput& in, double rate, double noise, std::uint64_t seed) {
  constexpr int N = M::kStates;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, 1> B1;
  m.StateSpace(&A, &B1);
  const Eigen::Matrix<double, N, Eigen::Dynamic> B = B1;
  return Synthesize<N>(A, B, in, nullptr, DelayOf(m), rate, in.Total(), noise, seed,
                       Eigen::Matrix<double, N, 1>::Zero(), 0.0);
}

/// The hover roll-angle flight of `make_synthetic_log hover-roll` (eqs. 3.24, 3.25: the thesis's
/// K and tied poles, a 0.1 s delay, a sweep about 0.066 from trim).
inline Experiment HoverRollFlight(double rate, double duration, double noise_std = 0.01,
                                  std::uint64_t seed = 1, double amplitude = 0.1) {
  Eigen::Matrix<double, 2, 2> A;
  Eigen::Matrix<double, 2, 1> B1;
  GyroHover<>{-0.8628, 0.076615, 0.076615, 0.0}.StateSpace(&A, &B1);
  const Eigen::Matrix<double, 2, Eigen::Dynamic> B = B1;
  SweepInput in;
  in.lead = 5;
  in.duration = duration - 10;
  in.offset = 0.066;
  in.amplitude = amplitude;
  const Eigen::Matrix<double, 2, 1> x0(-0.8628 * 0.066, 0);
  return Synthesize<2>(A, B, in, nullptr, 0.1, rate, duration, noise_std, seed, x0, -0.0381);
}

/// The cruise roll-rate flight of `make_synthetic_log cruise-roll` (eq. 3.27 with the thesis's
/// K and tau, a 0.2-3 Hz sweep about 0.066), so a benchmark fits in memory the very flight whose
/// log a SciPy reference reads.
inline Experiment CruiseRollFlight(double rate, double duration, double noise_std = 0.03,
                                   std::uint64_t seed = 1, double delay = 0, double tau = 0.033855) {
  Eigen::Matrix<double, 1, 1> A, B1;
  FirstOrderRate<>{-2.3167, tau, 0.0}.StateSpace(&A, &B1);
  const Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
  SweepInput in;
  in.lead = 5;
  in.duration = duration - 10;
  in.offset = 0.066;
  in.f1 = 3.0;
  return Synthesize<1>(A, B, in, nullptr, delay, rate, duration, noise_std, seed,
                       Eigen::Matrix<double, 1, 1>(0.0), 0.0);
}

}  // namespace crossid::test
