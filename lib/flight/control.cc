#include "flight/control.h"

#include <fmt/format.h>

#include <algorithm>
#include <numbers>

#include "common/error.h"
#include "model/lti.h"

namespace crossid {

double Pid::Update(double error, double dt, double error_rate) {
  if (!std::isfinite(error) || !(dt > 0)) return out_;  // the control loop never acts on garbage
  if (std::isfinite(error_rate)) {
    deriv_ = error_rate;
  } else if (std::isfinite(prev_error_)) {
    const double raw = (error - prev_error_) / dt;
    const double a = dt / (l_.d_filter_tau + dt);
    deriv_ += a * (raw - deriv_);
  }
  prev_error_ = error;
  const double pd = g_.kp * error + g_.kd * deriv_;
  const double candidate = integral_ + g_.ki * error * dt;
  const double unsat = pd + candidate;
  // Anti-windup: integrate only when that does not push a saturated output further out.
  const bool high = unsat > l_.out_max && error > 0, low = unsat < l_.out_min && error < 0;
  if (!high && !low) integral_ = std::clamp(candidate, l_.out_min, l_.out_max);
  out_ = std::clamp(pd + integral_, l_.out_min, l_.out_max);
  return out_;
}

void Pid::Preset(double output, double error, double error_rate) {
  prev_error_ = error;
  deriv_ = std::isfinite(error_rate) ? error_rate : 0.0;
  integral_ = std::clamp(output - (g_.kp * error + g_.kd * deriv_), l_.out_min, l_.out_max);
  out_ = std::clamp(output, l_.out_min, l_.out_max);
}

void Pid::Reset() {
  integral_ = 0;
  prev_error_ = NAN;
  deriv_ = 0;
  out_ = 0;
}

PidGains AttitudeGainsFromTable(const PidGains& t) {
  const double k = (180.0 / std::numbers::pi) / 500.0;
  return {t.kp * k, t.kd * k, t.ki * k};
}

ControlGains GainsFromVehicle(const Vehicle& v, bool tuned) {
  // Defaults: Table 4.1 for the attitude loops; our tuned position loops.
  ControlGains g;
  g.roll = AttitudeGainsFromTable(v.control.roll.value_or(PidGains{50, 10, 0.02}));
  g.pitch = AttitudeGainsFromTable(v.control.pitch.value_or(PidGains{60, 10, 0.02}));
  g.heading = AttitudeGainsFromTable(v.control.heading.value_or(PidGains{8, 3, 0.0001}));
  g.x = v.control.x.value_or(PidGains{0.01, 0.001, 0.05});
  g.y = v.control.y.value_or(PidGains{0.2, 0.002, 0.0001});
  if (tuned) {
    // control.tuned was read and checked with the rest of the vehicle file (ReadVehicle).
    const LoopGains& t = v.control.tuned;
    if (t.roll) g.roll = AttitudeGainsFromTable(*t.roll);
    if (t.pitch) g.pitch = AttitudeGainsFromTable(*t.pitch);
    if (t.heading) g.heading = AttitudeGainsFromTable(*t.heading);
    g.x = t.x.value_or(PidGains{0.8, 1.4, 0.05});
    g.y = t.y.value_or(PidGains{0.8, 1.4, 0.05});
  }
  return g;
}

Autopilot::Autopilot(const ControlGains& g, const GyroPlantParams& gyro, GyroMode mode)
    : gp_(gyro), mode_(mode) {
  PidLimits att;
  att.out_min = -0.5;
  att.out_max = 0.5;
  roll_ = Pid(g.roll, att);
  pitch_ = Pid(g.pitch, att);
  heading_ = Pid(g.heading, att);
  PidLimits pos;
  pos.out_min = -3.0;  // m/s^2: about 17 degrees of tilt
  pos.out_max = 3.0;
  pos.d_filter_tau = 0.2;
  x_ = Pid(g.x, pos);
  y_ = Pid(g.y, pos);
}

namespace {
double Sign(double k) { return k < 0 ? -1.0 : 1.0; }
}  // namespace

GyroInputs Autopilot::Update(const AutopilotInputs& in, AutopilotRefs* refs, double dt) {
  const double g = gp_.body.gravity;
  if (refs->position) {
    // Outer loop (4.28, 4.29) on the NED errors, derivative from the measured velocity.
    refs->ctl_n = x_.Update(refs->x - in.x, dt, -in.vn);
    refs->ctl_e = y_.Update(refs->y - in.y, dt, -in.ve);
    const double ux_n = refs->ctl_n + refs->inject_n, uy_n = refs->ctl_e + refs->inject_e;
    // Into the heading frame, then the inverse dynamics (4.30, 4.31).
    const double c = std::cos(in.psi), s = std::sin(in.psi);
    const double ux = c * ux_n + s * uy_n, uy = -s * ux_n + c * uy_n;
    refs->theta = std::clamp(std::atan(ux / -g), -max_tilt, max_tilt);
    refs->phi = std::clamp(std::atan(uy * std::cos(in.theta) / g), -max_tilt, max_tilt);
  }
  GyroInputs u{gp_.ua0, gp_.ue0, gp_.uth0, gp_.ur0};
  // The error's rate: the reference's rate minus the gyro's measured rate. The reference has no
  // measured rate: it is differenced and filtered as the PIDs filter a differenced error (40 ms first
  // order, PidLimits::d_filter_tau), so that a position loop's noisy references are not differentiated
  // raw into the gyro's inputs.
  const double a = dt / (kReferenceRateTau + dt);
  const auto ref_rate = [dt, a](double ref, double* prev, double* rate) {
    const double raw = std::isfinite(*prev) ? (ref - *prev) / dt : 0.0;
    *prev = ref;
    *rate += a * (raw - *rate);
    return *rate;
  };
  const double dphi = ref_rate(refs->phi, &prev_phi_ref_, &phi_ref_rate_),
               dtheta = ref_rate(refs->theta, &prev_theta_ref_, &theta_ref_rate_),
               dpsi = ref_rate(refs->psi, &prev_psi_ref_, &psi_ref_rate_);
  if (mode_ == GyroMode::kCruise) {
    // 4.22, 4.23; the sign of the gyro's gain (negative in Table 3.7) makes the loop negative feedback.
    u.ua += Sign(gp_.cruise_roll_rate.K) * roll_.Update(refs->phi - in.phi, dt, dphi - in.p);
    u.ue += Sign(gp_.cruise_pitch_rate.K) * pitch_.Update(refs->theta - in.theta, dt, dtheta - in.q);
    u.ur += Sign(gp_.cruise_yaw_rate.K) * heading_.Update(WrapPi(refs->psi - in.psi), dt, dpsi - in.r);
  } else {
    // Hover mode: the gyro holds the angles; the autopilot applies the references through the
    // inverse of the closed loop's static gain, and controls the heading (4.21).
    u.ua += (refs->phi - gp_.phi0) / gp_.hover_roll.K;
    u.ue += (refs->theta - gp_.theta0) / gp_.hover_pitch.K;
    u.ur += Sign(gp_.hover_yaw_rate.K) * heading_.Update(WrapPi(refs->psi - in.psi), dt, dpsi - in.r);
  }
  if (blend_pending_) {  // the first step after the switch: remember the difference
    blend_ = {pending_manual_.ua - u.ua, pending_manual_.ue - u.ue, 0, pending_manual_.ur - u.ur};
    blend_pending_ = false;
  }
  u.ua += blend_.ua;
  u.ue += blend_.ue;
  u.ur += blend_.ur;
  const double fade = std::exp(-dt / blend_time);
  blend_.ua *= fade;
  blend_.ue *= fade;
  blend_.ur *= fade;
  u.ua = std::clamp(u.ua, -1.0, 1.0);
  u.ue = std::clamp(u.ue, -1.0, 1.0);
  u.ur = std::clamp(u.ur, -1.0, 1.0);
  return u;
}

void Autopilot::Engage(const GyroInputs& manual, const AutopilotInputs&, const AutopilotRefs&) {
  for (Pid* p : {&roll_, &pitch_, &heading_, &x_, &y_}) p->Reset();
  prev_phi_ref_ = prev_theta_ref_ = prev_psi_ref_ = NAN;
  phi_ref_rate_ = theta_ref_rate_ = psi_ref_rate_ = 0;
  pending_manual_ = manual;
  blend_pending_ = true;
}

AttitudeLoop ParseAttitudeLoop(const std::string& name) {
  if (name == "roll") return AttitudeLoop::kRoll;
  if (name == "pitch") return AttitudeLoop::kPitch;
  if (name == "heading" || name == "yaw") return AttitudeLoop::kHeading;
  throw Error(fmt::format("unknown loop \"{}\": use roll, pitch or heading", name));
}

const char* AttitudeLoopName(AttitudeLoop loop) {
  switch (loop) {
    case AttitudeLoop::kRoll:
      return "roll";
    case AttitudeLoop::kPitch:
      return "pitch";
    case AttitudeLoop::kHeading:
      break;
  }
  return "heading";
}

const FirstOrderRate<>& LoopRateModel(const GyroPlantParams& gp, GyroMode mode, AttitudeLoop loop) {
  if (mode == GyroMode::kCruise) {
    return loop == AttitudeLoop::kRoll    ? gp.cruise_roll_rate
           : loop == AttitudeLoop::kPitch ? gp.cruise_pitch_rate
                                          : gp.cruise_yaw_rate;
  }
  if (loop == AttitudeLoop::kHeading) return gp.hover_yaw_rate;
  throw Error(fmt::format(
      "in hover mode the gyro holds the {} angle: the autopilot closes no {} loop (the identified hover "
      "model is the gyro's closed loop itself)",
      AttitudeLoopName(loop), AttitudeLoopName(loop)));
}

AttitudePlant::AttitudePlant(const FirstOrderRate<>& rate, double loop_rate_hz) : rate_(rate) {
  if (!(loop_rate_hz > 0) || !std::isfinite(loop_rate_hz))
    throw Error(fmt::format("the loop rate must be positive, not {}", loop_rate_hz));
  T_ = 1.0 / loop_rate_hz;
  if (rate.tau == 0) return;
  // The rate model's (A, B) with the angle its integral, x = [angle, rate], over one held step.
  Eigen::Matrix<double, 1, 1> a, b;
  rate.StateSpace(&a, &b);
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d B = Eigen::Vector2d::Zero();
  A(0, 1) = 1.0;
  A(1, 1) = a(0, 0);
  B(1) = b(0, 0);
  const FohDiscrete<double, 2, 1> held = DiscretiseFoh<double, 2, 1>(A, B, T_);  // g0: the held input's
  phi_ = held.phi;
  gamma_ = held.g0;
}

AttitudePlantResponse AttitudePlant::At(double w) const {
  using C = std::complex<double>;
  const C z = std::exp(C(0.0, w * T_));
  const C delay = Sign(rate_.K) * std::exp(C(0.0, -w * rate_.delay));
  if (rate_.tau == 0) {
    // The gain with a delay (Reduced, model/models.h): the rate K u follows the held input at once,
    // the angle integrates it, K T u per step; sampled at the step's start the rate is the input
    // before (the limit tau -> 0 of the first order).
    return {rate_.K * T_ / (z - 1.0) * delay, rate_.K / z * delay};
  }
  const Eigen::Vector2cd x = (z * Eigen::Matrix2cd::Identity() - phi_.cast<C>())
                                 .partialPivLu()
                                 .solve(gamma_.cast<C>());  // per unit u
  return {x(0) * delay, x(1) * delay};
}

std::complex<double> BrokenLoopResponse(const ControlGains& gains, const GyroPlantParams& gp, GyroMode mode,
                                        AttitudeLoop loop, double loop_rate_hz, double w) {
  using C = std::complex<double>;
  const AttitudePlant plant(LoopRateModel(gp, mode, loop), loop_rate_hz);
  const PidGains& g = loop == AttitudeLoop::kRoll    ? gains.roll
                      : loop == AttitudeLoop::kPitch ? gains.pitch
                                                     : gains.heading;
  // Pid::Update on the sampled error -angle and its rate -rate: kp e + kd (measured error rate) +
  // the integral advanced by ki e T each step.
  const double T = plant.interval();
  const C integral = g.ki * T / (1.0 - std::exp(C(0.0, -w * T)));
  const AttitudePlantResponse p = plant.At(w);
  return (g.kp + integral) * p.angle + g.kd * p.rate;
}

}  // namespace crossid
