// The flight core flying identified process models (issue 29): each body axis whose rate plant is a
// process model (a vehicle file's `process.NAME`, identified from a Betaflight, ArduPilot or PX4 flight)
// is flown through that flight's own rate controller from its external signals (the setpoint, the
// injection), the loop as the closed-loop fit runs it (fit/closed_loop.h: the controller at its own
// rate between the samples, the model's initial states by least squares); the body rates, flown or
// held at the flight's own, are integrated into the attitude by the rigid body's kinematics (a unit
// quaternion; the 6-DOF model's rotation, flight/full_model.h). So a model from one log can be flown
// with its controller and the log's stick inputs, and its rates and attitude compared with the log's.
// A separate library from the flight core proper (crossid::flight has no Ceres): this one runs the
// fit's simulation.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <string>
#include <vector>

#include "fit/closed_loop.h"

namespace crossid {

/// One flown axis: its rate plant, its controller and the flight's record of it.
struct ProcessAxisFlight {
  int axis = 0;      ///< 0 roll (p), 1 pitch (q), 2 yaw (r)
  std::string name;  ///< for messages: the model's name
  ClosedLoopExperiment experiment;
  LinearLoopController controller;
  ProcessModel model;
};

struct ProcessFlight {
  double t0 = 0, h = 0;
  std::size_t samples = 0;  ///< the shortest of the axes' records
  /// Per flown axis (in the order given): the simulated rate and command, and the controller's free
  /// initial states the least squares chose.
  std::vector<ClosedLoopSimulation> axes;
  std::vector<std::vector<double>> free_initial;
  std::array<std::vector<double>, 3> rate;      ///< p, q, r the kinematics integrated (rad/s)
  std::array<std::vector<double>, 3> attitude;  ///< phi, theta, psi (ZYX Euler angles, rad; psi in (-pi, pi])
};

/// Flies `axes` (at most one model an axis, every record on the same time grid: the same log, range and
/// sample interval; their lengths may differ by a sample, from the models' output shifts) together. The
/// axes not flown hold `held_rate` (each empty, read as 0, or at least `samples` long: the flight's own
/// logged rate at the records' samples). The attitude starts at `initial_attitude` (phi, theta, psi) at
/// the first sample, the rates between samples linear. Throws crossid::Error for two models of an axis,
/// records on different grids or under 10 samples, a held rate too short, an axis out of range.
ProcessFlight FlyProcessModels(const std::vector<ProcessAxisFlight>& axes,
                               const std::array<std::vector<double>, 3>& held_rate,
                               const Eigen::Vector3d& initial_attitude);

/// The attitude (phi, theta, psi per sample) after body rates `rate` (p, q, r; linear between samples h
/// apart) from `initial`: over each interval the rotation by the mean rate and the commutator of its two
/// halves (w0 x w1 h^2 / 12, the Magnus expansion to third order; exact for a rate of fixed direction).
std::array<std::vector<double>, 3> IntegrateAttitude(const std::array<std::vector<double>, 3>& rate, double h,
                                                     const Eigen::Vector3d& initial);

/// The ZYX Euler angles (phi, theta, psi) after `q` (body to earth), psi in (-pi, pi]; and back.
Eigen::Vector3d EulerOf(const Eigen::Quaterniond& q);
Eigen::Quaterniond QuaternionOf(const Eigen::Vector3d& euler);

}  // namespace crossid
