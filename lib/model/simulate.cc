#include "model/simulate.h"

#include <cmath>
#include <stdexcept>

#include "model/lti.h"

namespace crossid {
namespace {

// u(t - delay) at the samples, linear between them, 0 before the first.
std::vector<double> Delayed(std::span<const double> u, double h, double delay) {
  std::vector<double> out(u.size(), 0.0);
  const double shift = delay / h;
  for (std::size_t k = 0; k < u.size(); ++k) {
    const double at = static_cast<double>(k) - shift;
    if (at < 0) continue;
    const auto i = static_cast<std::size_t>(std::floor(at));
    const double f = at - static_cast<double>(i);
    out[k] = i + 1 < u.size() ? (1 - f) * u[i] + f * u[i + 1] : u[u.size() - 1];
  }
  return out;
}

template <typename Model>
std::vector<double> Run(const Model& m, std::span<const double> u, double h, std::span<const double> w,
                        bool zoh) {
  constexpr int N = Model::kStates, M = Model::kInputs;
  Eigen::Matrix<double, N, N> A;
  Eigen::Matrix<double, N, M> B;
  m.StateSpace(&A, &B);
  const FohDiscrete<double, N, M> d = DiscretiseFoh<double, N, M>(A, B, h);
  if constexpr (M == 2) {
    if (w.size() != u.size()) throw std::invalid_argument("the yaw model needs its second input w = p q");
  } else if (!w.empty()) {
    throw std::invalid_argument("only the yaw model takes a second input");
  }
  const std::vector<double> ud = Delayed(u, h, DelayOf(m));
  const double D = FeedthroughOf<double>(m);
  Eigen::Matrix<double, N, 1> x = Eigen::Matrix<double, N, 1>::Zero();
  std::vector<double> y(u.size());
  const auto input = [&](std::size_t k) {
    Eigen::Matrix<double, M, 1> v;
    v(0) = ud[k];
    if constexpr (M == 2) v(1) = w[k];
    return v;
  };
  for (std::size_t k = 0; k < u.size(); ++k) {
    const Eigen::Matrix<double, M, 1> uk = input(k);
    y[k] = x(0) + D * uk(0);
    if (k + 1 == u.size()) break;
    const Eigen::Matrix<double, M, 1> next = input(k + 1);
    x = d.phi * x + d.g0 * uk +
        (zoh ? Eigen::Matrix<double, N, 1>::Zero() : Eigen::Matrix<double, N, 1>(d.g1 * (next - uk)));
  }
  return y;
}

}  // namespace

std::vector<double> SimulateFromRest(const ProcessModel& m, std::span<const double> u, double h,
                                     std::span<const double> w, bool zero_order_hold) {
  if (!(h > 0) || !std::isfinite(h)) throw std::invalid_argument("the sample interval must be > 0");
  if (u.empty()) return {};
  return std::visit([&](const auto& model) { return Run(model, u, h, w, zero_order_hold); }, Reduced(m));
}

}  // namespace crossid
