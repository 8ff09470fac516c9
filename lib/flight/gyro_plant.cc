#include "flight/gyro_plant.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace crossid {
namespace {
// State layout.
constexpr int kPos = 0, kVel = 3;
// hover: 6 = phi dev, 7 = phi dot, 8 = theta dev, 9 = theta dot, 10 = r, 11 = psi
// cruise: 6 = p, 7 = q, 8 = r, 9 = phi, 10 = theta, 11 = psi
constexpr int kThrust = 12;

// One single-input model's state derivative at state x and input u.
template <typename Model>
Eigen::Matrix<double, Model::kStates, 1> SingleInputDerivative(
    const Model& m, const Eigen::Matrix<double, Model::kStates, 1>& x, double u) {
  return Derivative(m, x, Eigen::Matrix<double, 1, 1>(u));
}

// A first-order rate model's rate and its state's derivative at state x and (delayed) input u. With
// tau 0, the gain with a delay that identify writes for a lag below one sample (Reduced,
// model/models.h), the rate follows the input at once and its state is not used.
std::pair<double, double> FirstOrderRateAt(const FirstOrderRate<>& m, double x, double u) {
  if (m.tau == 0) return {m.K * u, 0.0};
  return {x, SingleInputDerivative(m, Eigen::Matrix<double, 1, 1>(x), u)(0)};
}
}  // namespace

GyroPlant::GyroPlant(const GyroPlantParams& params, GyroMode mode) : p_(params), mode_(mode) {
  Reset({0, 0, 0}, 0);
}

void GyroPlant::Reset(const Eigen::Vector3d& pos, double psi) {
  x_.setZero();
  x_.segment<3>(kPos) = pos;
  x_(11) = psi;
  if (mode_ == GyroMode::kCruise) {
    x_(9) = p_.phi0;
    x_(10) = p_.theta0;
  }
  t_ = 0;
  history_.clear();
  history_.push_back({-1e9, GyroInputs{p_.ua0, p_.ue0, p_.uth0, p_.ur0}, true});
  UpdateOutputs({0, 0, 0});
}

GyroInputs GyroPlant::Delayed(double t, double delay, bool left_limit) const {
  // The newest input that had taken effect by t - delay; searched from the newest end, since
  // delays are a few samples.
  // At the end of an integration substep the input that held over it counts (the left limit):
  // an input taking effect at exactly that time must not leak into the substep before it.
  const double when = t - delay + (left_limit ? -1e-9 : 1e-12);
  for (std::size_t i = history_.size(); i-- > 0;) {
    const Sample& a = history_[i];
    if (a.t > when) continue;
    if (a.held || i + 1 == history_.size()) return a.in;
    const Sample& b = history_[i + 1];
    const double w = std::clamp((when - a.t) / (b.t - a.t), 0.0, 1.0);
    return Interpolate(a.in, b.in, w);
  }
  return history_.front().in;
}

Eigen::Vector3d GyroPlant::CruiseRates(const Vec& x, double t, bool left_limit, Vec* dx) const {
  const GyroInputs a = Delayed(t, p_.cruise_roll_rate.delay, left_limit),
                   b = Delayed(t, p_.cruise_pitch_rate.delay, left_limit),
                   c = Delayed(t, p_.cruise_yaw_rate.delay, left_limit);
  const auto [pr, pd] = FirstOrderRateAt(p_.cruise_roll_rate, x(6), a.ua - p_.ua0);   // 4.18
  const auto [qr, qd] = FirstOrderRateAt(p_.cruise_pitch_rate, x(7), b.ue - p_.ue0);  // 4.19
  const auto [rr, rd] = FirstOrderRateAt(p_.cruise_yaw_rate, x(8), c.ur - p_.ur0);    // 4.20
  if (dx) dx->segment<3>(6) = Eigen::Vector3d(pd, qd, rd);
  return {pr, qr, rr};
}

double GyroPlant::HoverYawRate(const Vec& x, double t) const {
  const GyroInputs uy = Delayed(t, p_.hover_yaw_rate.delay);
  return FirstOrderRateAt(p_.hover_yaw_rate, x(10), uy.ur - p_.ur0).first;
}

GyroPlant::Vec GyroPlant::Derivative(const Vec& x, double t, const Eigen::Vector3d& wind,
                                     bool left_limit) const {
  const auto Delayed = [&](double at, double delay) { return GyroPlant::Delayed(at, delay, left_limit); };
  Vec dx = Vec::Zero();
  double phi, theta, psi = x(11);
  if (mode_ == GyroMode::kHover) {
    // Second-order angle models with delay (4.15, 4.16) and the yaw rate (4.17), state (y, y').
    const GyroInputs ur = Delayed(t, p_.hover_roll.delay), up = Delayed(t, p_.hover_pitch.delay),
                     uy = Delayed(t, p_.hover_yaw_rate.delay);
    dx.segment<2>(6) = SingleInputDerivative(p_.hover_roll, x.segment<2>(6), ur.ua - p_.ua0);
    dx.segment<2>(8) = SingleInputDerivative(p_.hover_pitch, x.segment<2>(8), up.ue - p_.ue0);
    const auto [r, rdot] = FirstOrderRateAt(p_.hover_yaw_rate, x(10), uy.ur - p_.ur0);
    dx(10) = rdot;
    phi = p_.phi0 + x(6);
    theta = p_.theta0 + x(8);
    // psi' from eq. 3.16 with the body yaw rate r of the model and the body q implied by
    // theta' = cos(phi) q - sin(phi) r.
    const double q = (x(9) + std::sin(phi) * r) / std::cos(phi);
    dx(11) = (std::sin(phi) * q + std::cos(phi) * r) / std::cos(theta);
  } else {
    const Eigen::Vector3d rate = CruiseRates(x, t, left_limit, &dx);  // 4.18-4.20
    phi = x(9);
    theta = x(10);
    const double pr = rate(0), qr = rate(1), rr = rate(2);
    dx(9) = pr + std::sin(phi) * std::tan(theta) * qr + std::cos(phi) * std::tan(theta) * rr;  // eq. 3.16
    dx(10) = std::cos(phi) * qr - std::sin(phi) * rr;
    dx(11) = (std::sin(phi) * qr + std::cos(phi) * rr) / std::cos(theta);
  }
  // Thrust (4.14) about the hover trim, and the translation (4.11-4.13) for any heading.
  const GyroInputs th = Delayed(t, 0.0);
  const double m = p_.body.mass, g = p_.body.gravity;
  // The four rotors of eq. 3.19 together: 4 K_f / (1 + tau_f s).
  const RotorThrust<> rotors{4.0 * p_.body.K_f, p_.body.tau_f, 0.0};
  dx.segment<1>(kThrust) = SingleInputDerivative(rotors, x.segment<1>(kThrust), th.uth - p_.uth0);
  const double F = std::max(0.0, m * g + x(kThrust));
  const Eigen::Matrix3d R = RotationBodyToNed(phi, theta, psi);
  const Eigen::Vector3d v = x.segment<3>(kVel);
  const Eigen::Vector3d v_air = v - wind;
  const Eigen::Vector3d drag = -p_.body.drag * v_air.norm() * v_air;
  dx.segment<3>(kPos) = v;
  dx.segment<3>(kVel) = Eigen::Vector3d(0, 0, g) - (F / m) * R.col(2) + drag / m;
  return dx;
}

void GyroPlant::Step(const GyroInputs& in, double dt, const Eigen::Vector3d& wind, double max_substep,
                     const InputSignal& signal) {
  const int n = std::max(1, static_cast<int>(std::ceil(dt / max_substep - 1e-9)));
  const double h = dt / n;
  // The step's end sampled too, so the input is linear over the last substep as over the others
  // (held there, it lagged a quarter of a 20 ms step behind the stick); the next step's first
  // sample, at the same time, replaces it.
  if (!history_.empty() && std::abs(history_.back().t - t_) < 1e-9 * std::max(1.0, std::abs(t_)))
    history_.pop_back();
  if (signal) {
    for (int i = 0; i <= n; ++i) history_.push_back({t_ + i * h, signal(t_ + i * h), false});
  } else {
    history_.push_back({t_, in, true});
  }
  // Keep what the longest delay can still reach.
  const double keep =
      1.0 + std::max({p_.hover_roll.delay, p_.hover_pitch.delay, p_.cruise_roll_rate.delay,
                      p_.cruise_pitch_rate.delay, p_.cruise_yaw_rate.delay, p_.hover_yaw_rate.delay});
  while (history_.size() > 2 && history_[1].t < t_ - keep) history_.pop_front();
  for (int i = 0; i < n; ++i) {
    const Vec k1 = Derivative(x_, t_, wind);
    const Vec k2 = Derivative(x_ + h / 2 * k1, t_ + h / 2, wind);
    const Vec k3 = Derivative(x_ + h / 2 * k2, t_ + h / 2, wind);
    const Vec k4 = Derivative(x_ + h * k3, t_ + h, wind, /*left_limit=*/true);
    x_ += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    t_ += h;
  }
  UpdateOutputs(wind);
}

void GyroPlant::UpdateOutputs(const Eigen::Vector3d& wind) {
  VehicleState& o = out_;
  o.pos = x_.segment<3>(kPos);
  o.vel_ned = x_.segment<3>(kVel);
  double phi, theta;
  const double psi = x_(11);
  if (mode_ == GyroMode::kHover) {
    phi = p_.phi0 + x_(6);
    theta = p_.theta0 + x_(8);
    // Body rates from the Euler rates (inverse of eq. 3.16).
    const double phid = x_(7), thetad = x_(9);
    const double r = HoverYawRate(x_, t_);
    const double q = (thetad + std::sin(phi) * r) / std::cos(phi);
    const double psid = (std::sin(phi) * q + std::cos(phi) * r) / std::cos(theta);
    const double p = phid - std::sin(theta) * psid;
    o.rate = {p, q, r};
  } else {
    phi = x_(9);
    theta = x_(10);
    o.rate = CruiseRates(x_, t_, false, nullptr);
  }
  o.eul = {phi, theta, psi};
  const Eigen::Matrix3d R = RotationBodyToNed(phi, theta, psi);
  o.vel_body = R.transpose() * o.vel_ned;
  const Vec dx = Derivative(x_, t_, wind);
  o.accel = R.transpose() * dx.segment<3>(kVel);
  const GyroInputs& last = history_.back().in;
  // The gyro's own motor commands are not modelled here: every motor follows the throttle.
  o.motors = Eigen::Vector4d::Constant(last.uth);
  o.saturated = std::abs(last.uth) > 1;
}

}  // namespace crossid
