// The cross quadrotor's full nonlinear model (thesis section 3.2), templated on the scalar type
// so that the same equations serve the simulator (double), the estimator (ceres::Jet) and tests.
//
// State (NED inertial frame, body frame x forward, y right, z down):
//   pos = (x, y, z)           m          eq. 3.14 (ERRATA: the rotation matrix of eq. 3.2)
//   vel = (u, v, w)           m/s, body  eq. 3.1 / 3.15
//   eul = (phi, theta, psi)   rad        eq. 3.16 (Z-Y-X Euler angles, eq. 3.3)
//   rate = (p, q, r)          rad/s      eq. 3.17
//   df_i, i = 1..4            N          rotor thrust deviation from hover, eq. 3.19
//   dw_i, i = 1..4            rad/s      rotor speed deviation from hover, eq. 3.5
// Rotor numbering: 1 front-right, 2 front-left, 3 rear-left, 4 rear-right.
#pragma once

#include <Eigen/Dense>
#include <cmath>

namespace crossid {

/// The numbers the full model needs (SI units), from the vehicle file.
struct FullModelConstants {
  double mass = 1.37;                                  ///< kg
  double gravity = 9.80665;                            ///< m/s^2
  double arm = 0.325;                                  ///< m, CG to each rotor
  double Jxx = 0.03356, Jyy = 0.03122, Jzz = 0.05423;  ///< kg m^2
  double K_f = 3.8738;                                 ///< N per unit motor input (eq. 3.19)
  double tau_f = 0.095583;                             ///< s
  double K_v = 9.2994;                                 ///< rad/s per unit motor input (eq. 3.5)
  double d = 0.013;          ///< reactive torque coefficient, Q = d Omega (eq. 3.10)
  double drag = 0.0;         ///< lumped (1/2) rho C_d A of eq. 3.6, kg/m
  double motor_trim = 0.18;  ///< motor input at hover (the throttle trim, Table 3.4)
};

constexpr int kFullStateSize = 20;

template <typename T>
using FullState = Eigen::Matrix<T, kFullStateSize, 1>;

/// Indices into FullState.
struct FullIndex {
  static constexpr int kPos = 0, kVel = 3, kEul = 6, kRate = 9, kThrust = 12, kSpeed = 16;
};

/// Body-to-NED rotation of eq. 3.2 from the sines and cosines of the Z-Y-X Euler angles.
template <typename T>
Eigen::Matrix<T, 3, 3> RotationFromTrig(const T& cf, const T& sf, const T& ct, const T& st, const T& cp,
                                        const T& sp) {
  Eigen::Matrix<T, 3, 3> R;
  R << ct * cp, cp * st * sf - sp * cf, cp * st * cf + sp * sf,  //
      sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,   //
      -st, ct * sf, ct * cf;
  return R;
}

/// Body-to-NED rotation of eq. 3.2 (Z-Y-X Euler angles).
template <typename T>
Eigen::Matrix<T, 3, 3> RotationBodyToNed(const T& phi, const T& theta, const T& psi) {
  using std::cos;
  using std::sin;
  return RotationFromTrig(cos(phi), sin(phi), cos(theta), sin(theta), cos(psi), sin(psi));
}

/// Motor inputs saturated at -1..1 (the ESC's range).
template <typename T>
T SaturateMotor(const T& v) {
  return v < T(-1.0) ? T(-1.0) : (v > T(1.0) ? T(1.0) : v);
}

/// Total rotor thrust and body torques of eqs. 3.11-3.13 from the rotor states.
template <typename T>
void RotorForces(const FullState<T>& x, const FullModelConstants& c, T* thrust,
                 Eigen::Matrix<T, 3, 1>* torque) {
  const T hover = T(c.mass * c.gravity / 4.0);
  T f[4];
  for (int i = 0; i < 4; ++i) {
    f[i] = hover + x(FullIndex::kThrust + i);
    if (f[i] < T(0.0)) f[i] = T(0.0);  // a propeller does not pull down
  }
  const T k = T(std::sqrt(2.0) / 2.0 * c.arm);
  *thrust = f[0] + f[1] + f[2] + f[3];
  (*torque)(0) = k * ((f[1] + f[2]) - (f[0] + f[3]));  // eq. 3.11
  (*torque)(1) = k * ((f[0] + f[1]) - (f[2] + f[3]));  // eq. 3.12
  // eq. 3.13 with eq. 3.10: tau_psi = Q1 - Q2 + Q3 - Q4, Q_i = d Omega_i; the hover speeds
  // cancel in the alternating sum, so only the deviations remain.
  (*torque)(2) = T(c.d) * (x(FullIndex::kSpeed) - x(FullIndex::kSpeed + 1) + x(FullIndex::kSpeed + 2) -
                           x(FullIndex::kSpeed + 3));
}

/// dx/dt of the full model for motor inputs `motors` (saturated here) and the wind (NED, m/s).
/// Also returns the body acceleration as the log records it, dv/dt + omega x v (eq. 3.22's acz).
template <typename T>
FullState<T> FullDerivative(const FullState<T>& x, const Eigen::Matrix<T, 4, 1>& motors,
                            const Eigen::Matrix<T, 3, 1>& wind_ned, const FullModelConstants& c,
                            Eigen::Matrix<T, 3, 1>* body_accel = nullptr) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  using std::tan;
  const Eigen::Matrix<T, 3, 1> vel = x.template segment<3>(FullIndex::kVel);
  const Eigen::Matrix<T, 3, 1> w = x.template segment<3>(FullIndex::kRate);
  const T phi = x(FullIndex::kEul), theta = x(FullIndex::kEul + 1), psi = x(FullIndex::kEul + 2);
  const T cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta);  // once: the trig dominates
  const Eigen::Matrix<T, 3, 3> R = RotationFromTrig(cf, sf, ct, st, T(cos(psi)), T(sin(psi)));
  T thrust;
  Eigen::Matrix<T, 3, 1> tau;
  RotorForces(x, c, &thrust, &tau);
  // Forces in the body frame, eq. 3.9: drag (3.6) on the air-relative velocity, gravity (3.8), thrust.
  const Eigen::Matrix<T, 3, 1> v_air = vel - R.transpose() * wind_ned;
  const T speed = sqrt(v_air.squaredNorm() + T(1e-12));
  Eigen::Matrix<T, 3, 1> F = -T(c.drag) * speed * v_air;
  F += R.transpose() * Eigen::Matrix<T, 3, 1>(T(0.0), T(0.0), T(c.mass * c.gravity));
  F(2) -= thrust;
  FullState<T> dx;
  dx.template segment<3>(FullIndex::kPos) = R * vel;  // eq. 3.14
  const Eigen::Matrix<T, 3, 1> accel = F / T(c.mass);
  dx.template segment<3>(FullIndex::kVel) = accel - w.cross(vel);  // eq. 3.1
  if (body_accel) *body_accel = accel;
  const T tt = st / ct;
  dx(FullIndex::kEul) = w(0) + sf * tt * w(1) + cf * tt * w(2);  // eq. 3.16
  dx(FullIndex::kEul + 1) = cf * w(1) - sf * w(2);
  dx(FullIndex::kEul + 2) = (sf * w(1) + cf * w(2)) / ct;
  const Eigen::Matrix<T, 3, 1> J(T(c.Jxx), T(c.Jyy), T(c.Jzz));
  const Eigen::Matrix<T, 3, 1> Jw = J.cwiseProduct(w);
  dx.template segment<3>(FullIndex::kRate) = (tau - w.cross(Jw)).cwiseQuotient(J);  // eq. 3.17
  for (int i = 0; i < 4; ++i) {
    const T dv = SaturateMotor(motors(i)) - T(c.motor_trim);
    dx(FullIndex::kThrust + i) = (T(c.K_f) * dv - x(FullIndex::kThrust + i)) / T(c.tau_f);  // eq. 3.19
    dx(FullIndex::kSpeed + i) = (T(c.K_v) * dv - x(FullIndex::kSpeed + i)) / T(c.tau_f);    // eq. 3.5
  }
  return dx;
}

/// Cross mixer: motor inputs from collective, roll, pitch and yaw commands (normalised units):
///   m1 = T - R + P + Y,  m2 = T + R + P - Y,  m3 = T + R - P + Y,  m4 = T - R - P - Y,
/// the sign pattern of eqs. 3.11-3.13 (positive R rolls right, P pitches up, Y yaws right).
template <typename T>
Eigen::Matrix<T, 4, 1> MixCross(const T& collective, const T& roll, const T& pitch, const T& yaw) {
  Eigen::Matrix<T, 4, 1> m;
  m << collective - roll + pitch + yaw, collective + roll + pitch - yaw, collective + roll - pitch + yaw,
      collective - roll - pitch - yaw;
  return m;
}

/// The mixer as a matrix (rows: motors; columns: T, R, P, Y) and its inverse.
Eigen::Matrix4d CrossMixerMatrix();

}  // namespace crossid
