// The vehicle with its commercial gyro in the loop, as it was identified (thesis sections 3.4
// and 4.2): the attitude follows the identified closed-loop models and drives the
// translational dynamics of eqs. 4.11-4.14.
//
// Each axis is its lib/model model (GyroHover, FirstOrderRate, RotorThrust), evaluated through
// the model's own state-space matrices (crossid::Derivative), here inside the 6-DOF RK4.
//   hover mode   phi   = K_phi   / ((1 + tau1 s)(1 + tau2 s)) e^(-T s) (ua - ua0) + phi0   (4.15)
//                theta = K_theta / ((1 + tau1 s)(1 + tau2 s)) e^(-T s) (ue - ue0) + theta0 (4.16)
//                r     = K_r / (1 + tau_r s) (ur - ur0)                                      (4.17)
//   cruise mode  p, q, r = K / (1 + tau s) e^(-T s) (u - u0)                                 (4.18-4.20)
//   thrust       u_Ft = m g + 4 K_f / (1 + tau_f s) (uth - uth0)     (4.14, about the hover trim)
//   translation  m dv_ned/dt = m g e_z - u_Ft R e_z - drag          (4.11-4.13 for any heading)
// The inputs are held between control ticks (the servo commands are) and delayed exactly.
#pragma once

#include <Eigen/Dense>
#include <deque>
#include <functional>

#include "flight/full_model.h"
#include "model/models.h"

namespace crossid {

/// The identified closed-loop models (lib/model), as the vehicle file holds them.
struct GyroPlantParams {
  GyroHover<> hover_roll{0.0, 0.05, 0.05, 0.0}, hover_pitch{0.0, 0.05, 0.05, 0.0};
  FirstOrderRate<> hover_yaw_rate{0.0, 0.05, 0.0};
  FirstOrderRate<> cruise_roll_rate{0.0, 0.05, 0.0}, cruise_pitch_rate{0.0, 0.05, 0.0},
      cruise_yaw_rate{0.0, 0.05, 0.0};
  double ua0 = 0, ue0 = 0, uth0 = 0.18, ur0 = 0;  ///< input trims
  double phi0 = 0, theta0 = 0;                    ///< attitude trims (hover mode)
  FullModelConstants body;                        ///< mass, K_f, tau_f, drag
};

/// Stick / autopilot inputs to the gyro, normalised.
struct GyroInputs {
  double ua = 0, ue = 0, uth = 0, ur = 0;
};
/// a + f (b - a), input by input.
inline GyroInputs Interpolate(const GyroInputs& a, const GyroInputs& b, double f) {
  return {a.ua + f * (b.ua - a.ua), a.ue + f * (b.ue - a.ue), a.uth + f * (b.uth - a.uth),
          a.ur + f * (b.ur - a.ur)};
}

/// What the vehicle does, in the log's channels (true values, before the sensors).
struct VehicleState {
  Eigen::Vector3d pos{0, 0, 0};      ///< NED, m
  Eigen::Vector3d vel_ned{0, 0, 0};  ///< m/s
  Eigen::Vector3d vel_body{0, 0, 0};
  Eigen::Vector3d eul{0, 0, 0};    ///< phi, theta, psi
  Eigen::Vector3d rate{0, 0, 0};   ///< p, q, r
  Eigen::Vector3d accel{0, 0, 0};  ///< body, dv/dt + omega x v
  Eigen::Vector4d motors{0, 0, 0, 0};
  bool saturated = false;
};

class GyroPlant {
 public:
  GyroPlant(const GyroPlantParams& params, GyroMode mode);

  /// Puts the vehicle in a trimmed hover at `pos` with heading `psi`.
  void Reset(const Eigen::Vector3d& pos, double psi);

  /// Inputs as a function of time within a step: a pilot's stick moves between the avionics'
  /// samples, an autopilot's command is held.
  using InputSignal = std::function<GyroInputs(double t)>;

  /// Advances by dt with the inputs held (or, when `signal` is given, following it, linear
  /// between substeps), in RK4 substeps of at most `max_substep`.
  void Step(const GyroInputs& in, double dt, const Eigen::Vector3d& wind_ned, double max_substep = 0.005,
            const InputSignal& signal = nullptr);

  const VehicleState& state() const { return out_; }
  double time() const { return t_; }

 private:
  static constexpr int N = 14;  // pos 3, vel_ned 3, attitude 6, psi-or-spare, thrust
  using Vec = Eigen::Matrix<double, N, 1>;
  /// The state derivative at t; `left_limit` at the end of a substep (see Delayed).
  Vec Derivative(const Vec& x, double t, const Eigen::Vector3d& wind, bool left_limit = false) const;
  /// The input that had taken effect by t - delay (just before it, with `left_limit`).
  GyroInputs Delayed(double t, double delay, bool left_limit = false) const;
  void UpdateOutputs(const Eigen::Vector3d& wind);
  /// Cruise mode's body rates p, q, r at t (eqs. 4.18-4.20), and their states' derivatives into dx
  /// when given; a rate model with tau 0 follows its delayed input at once.
  Eigen::Vector3d CruiseRates(const Vec& x, double t, bool left_limit, Vec* dx) const;
  /// Hover mode's yaw rate at t (eq. 4.17).
  double HoverYawRate(const Vec& x, double t) const;

  GyroPlantParams p_;
  GyroMode mode_;
  Vec x_ = Vec::Zero();
  double t_ = 0;
  struct Sample {
    double t;
    GyroInputs in;
    bool held;  // held until the next sample, or linear to it
  };
  std::deque<Sample> history_;  // inputs with the time they took effect
  VehicleState out_;
};

}  // namespace crossid
