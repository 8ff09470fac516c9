// A feedback controller as the closed-loop fit (fit/closed_loop.h) takes it: discrete, linear, at the
// log's sample interval h, from the loop's reference r and the measured output y at sample k to the
// actuator command u[k] (issue 29):
//
//   u[k]   = C x[k] + D [r[k]; y[k]]
//   x[k+1] = A x[k] + B [r[k]; y[k]]
//
// with x the controller's state before sample k. The firmware controllers are written as the
// firmware computes them, one loop at a time in doubles (LoopStep: ArduPilot's AC_PID in
// controller/ardupilot_rate.h); their linear form is read off that code by probing it
// (Linearised), so that there is one description of each controller, the firmware's, and the fit
// cannot disagree with the replay. Limits (the integrator's, the output's) and other nonlinear
// parts are the replay's, not the linear form's: the fit says when the log reaches them.
#pragma once

#include <Eigen/Dense>
#include <complex>
#include <string>
#include <vector>

namespace crossid {

/// One loop of a controller, as the firmware runs it: its state, how it starts and one step.
class LoopStep {
 public:
  virtual ~LoopStep() = default;
  virtual int states() const = 0;
  /// The states whose initial value the data do not give (an integrator, an attitude), estimated by
  /// the fit with the plant; their names follow.
  virtual int free_states() const = 0;
  virtual std::vector<std::string> free_state_names() const = 0;
  /// The state before the first sample of a record that starts at reference r0 and output y0, with
  /// the free initial values `free` (free_states() of them), as the firmware's reset leaves it.
  virtual void Start(double r0, double y0, const double* free, double* x) const = 0;
  /// One loop: from the state before sample k and that sample's r and y, the command u[k]; x is
  /// left as the state before sample k + 1.
  virtual double Step(double* x, double r, double y) const = 0;
};

/// The linear form of a LoopStep (the header's equations), with its start x[0] = X0 [r0; y0; free].
struct LinearLoopController {
  double h = 0;                         ///< the loop's interval, s (the log's sample interval)
  Eigen::MatrixXd A, B, C, D;           ///< n x n, n x 2, 1 x n, 1 x 2
  Eigen::MatrixXd X0;                   ///< n x (2 + free)
  std::vector<std::string> free_names;  ///< the free initial values
  std::string description;              ///< one line: "ArduPilot AC_PID roll, P 0.135 I 0.135 D 0.0036 ..."
  int states() const { return static_cast<int>(A.rows()); }
  int free_states() const { return static_cast<int>(free_names.size()); }
  /// The controller's response from y to u at w rad/s (the loop's feedback path, sign included: a PID
  /// on r - y gives -PID(e^{jwh})), and from r to u.
  std::complex<double> FromOutput(double w) const;
  std::complex<double> FromReference(double w) const;
};

/// Reads the linear form off `step` by probing it at amplitude `scale` (small enough that no limit of
/// the firmware is reached; the equations are linear below them). Throws crossid::Error when the step
/// is not linear there (the same probe at twice the amplitude does not give twice the answer).
LinearLoopController Linearised(const LoopStep& step, double h, std::string description, double scale = 1e-3);

}  // namespace crossid
