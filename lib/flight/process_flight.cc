#include "flight/process_flight.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace crossid {

Eigen::Vector3d EulerOf(const Eigen::Quaterniond& q) {
  const double w = q.w(), x = q.x(), y = q.y(), z = q.z();
  const double phi = std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  const double theta = std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0));
  const double psi = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  return {phi, theta, psi};
}

Eigen::Quaterniond QuaternionOf(const Eigen::Vector3d& e) {
  return Eigen::AngleAxisd(e(2), Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(e(1), Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(e(0), Eigen::Vector3d::UnitX());
}

std::array<std::vector<double>, 3> IntegrateAttitude(const std::array<std::vector<double>, 3>& rate, double h,
                                                     const Eigen::Vector3d& initial) {
  const std::size_t n = rate[0].size();
  if (rate[1].size() != n || rate[2].size() != n)
    throw Error("the body rates p, q, r have different lengths");
  std::array<std::vector<double>, 3> attitude;
  for (auto& a : attitude) a.resize(n);
  Eigen::Quaterniond q = QuaternionOf(initial);
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0) {
      const Eigen::Vector3d w0(rate[0][k - 1], rate[1][k - 1], rate[2][k - 1]);
      const Eigen::Vector3d w1(rate[0][k], rate[1][k], rate[2][k]);
      const Eigen::Vector3d theta = 0.5 * h * (w0 + w1) + h * h / 12 * w0.cross(w1);
      const double angle = theta.norm();
      if (angle > 0) q = (q * Eigen::Quaterniond(Eigen::AngleAxisd(angle, theta / angle))).normalized();
    }
    const Eigen::Vector3d e = EulerOf(q);
    for (int j = 0; j < 3; ++j) attitude[static_cast<std::size_t>(j)][k] = e(j);
  }
  return attitude;
}

ProcessFlight FlyProcessModels(const std::vector<ProcessAxisFlight>& axes,
                               const std::array<std::vector<double>, 3>& held_rate,
                               const Eigen::Vector3d& initial_attitude) {
  if (axes.empty()) throw Error("no process model to fly");
  ProcessFlight out;
  const Experiment& first = axes.front().experiment.data;
  out.t0 = first.t0;
  out.h = first.h;
  out.samples = first.y.size();
  std::array<int, 3> flown{-1, -1, -1};
  for (std::size_t i = 0; i < axes.size(); ++i) {
    const ProcessAxisFlight& a = axes[i];
    if (a.axis < 0 || a.axis > 2)
      throw Error(fmt::format("process.{}: the body axis {} is not 0, 1 or 2", a.name, a.axis));
    if (flown[static_cast<std::size_t>(a.axis)] >= 0)
      throw Error(fmt::format("process.{} and process.{} are both models of the {} rate: fly one of them",
                              axes[static_cast<std::size_t>(flown[static_cast<std::size_t>(a.axis)])].name,
                              a.name,
                              a.axis == 0   ? "roll"
                              : a.axis == 1 ? "pitch"
                                            : "yaw"));
    flown[static_cast<std::size_t>(a.axis)] = static_cast<int>(i);
    const Experiment& d = a.experiment.data;
    // The same grid: the same interval, and starts that agree within half a sample.
    if (std::abs(d.h - out.h) > 1e-9 * out.h || std::abs(d.t0 - out.t0) > 0.5 * out.h)
      throw Error(fmt::format(
          "process.{}'s record ({:g} s from {:.6f} s) is not on process.{}'s grid ({:g} s from {:.6f} s)",
          a.name, d.h, d.t0, axes.front().name, out.h, out.t0));
    out.samples = std::min(out.samples, d.y.size());
  }
  if (out.samples < 10)
    throw Error(fmt::format("{}: the record holds {} samples: too short to fly (at least 10)", first.source,
                            out.samples));
  for (int k = 0; k < 3; ++k) {
    const auto& held = held_rate[static_cast<std::size_t>(k)];
    if (flown[static_cast<std::size_t>(k)] < 0 && !held.empty() && held.size() < out.samples)
      throw Error(fmt::format("the held {} rate has {} samples, the flight {}",
                              k == 0   ? "roll"
                              : k == 1 ? "pitch"
                                       : "yaw",
                              held.size(), out.samples));
  }
  for (const ProcessAxisFlight& a : axes) {
    std::vector<double> free;
    out.axes.push_back(
        SimulateClosedLoopWithEstimatedInitialState(a.experiment, a.controller, a.model, &free));
    out.free_initial.push_back(std::move(free));
  }
  const std::size_t n = out.samples;
  for (int k = 0; k < 3; ++k) {
    std::vector<double>& r = out.rate[static_cast<std::size_t>(k)];
    const int i = flown[static_cast<std::size_t>(k)];
    if (i >= 0) {
      const std::vector<double>& y = out.axes[static_cast<std::size_t>(i)].y;
      r.assign(y.begin(), y.begin() + static_cast<std::ptrdiff_t>(n));
    } else if (!held_rate[static_cast<std::size_t>(k)].empty()) {
      const auto& held = held_rate[static_cast<std::size_t>(k)];
      r.assign(held.begin(), held.begin() + static_cast<std::ptrdiff_t>(n));
    } else {
      r.assign(n, 0.0);
    }
  }
  out.attitude = IntegrateAttitude(out.rate, out.h, initial_attitude);
  return out;
}

}  // namespace crossid
