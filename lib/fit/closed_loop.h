// Closed-loop identification through the known controller (issue 29): the indirect method.
//
// On a closed-loop flight the actuator command reacts to the measured output, so the noise the
// output carries reaches the command: the direct method (FitProcessModel on the logged command) is
// then biased, towards the controller's inverse as the feedback grows. Here the command is not taken
// from the log: plant and controller are simulated together from what is external to the loop (the
// reference r, the pilot's or the autopilot's target, and an injection d added to the command, as
// ArduPilot's SystemID adds its chirp at the mixer),
//
//   u[k] = controller(r[k], yhat[k]) + d[k],   yhat = plant(u),
//
// and the plant's parameters (with its delay, the plant's initial state and the controller's free
// initial states: its integrator, its attitude; no output offset, which the loop's integral action
// hides) minimise the output error
// sum (y - yhat)^2. The external signals are independent of the noise, so the estimate is consistent
// however strong the feedback; its covariance is the output-error one corrected for the residual's
// colour (which the loop's sensitivity shapes), and its verdict is the open-loop fit's (fit/verdict.h),
// the residuals tested against the external excitation.
#pragma once

#include <vector>

#include "controller/loop.h"
#include "fit/estimator.h"

namespace crossid {

/// One closed-loop record: the open-loop experiment (u the logged command, y the output) and what
/// drives the loop from outside.
struct ClosedLoopExperiment {
  Experiment data;
  Samples reference;  ///< the controller's reference (a rate or attitude target), as data.y
  Samples injection;  ///< added to the controller's output (empty: none)
  std::string reference_name = "reference", injection_name = "injection";
};

/// How the closed-loop fit weighs what it compares.
struct ClosedLoopOptions {
  /// The joint input-output method: the simulated command's residual against the logged command beside
  /// the output's, each weighted by the inverse of its variance (estimated at the indirect fit, then at
  /// the joint one), from the indirect estimate; the covariance a sandwich with each residual's own
  /// noise model. Uses what the command carries of the plant where the output alone is weak; its price,
  /// that the logged command's noise (the controller's answer to the measurement noise) is counted as
  /// noise, which it is. The indirect fit stays beside (ClosedLoopResult::indirect).
  bool joint_input_output = false;
  /// The sign of the plant's gain the grid's starts take where the direct fit gives none (a firmware's
  /// mixer-to-rate gain is positive; the thesis's gyro gains are negative, Table 3.7). A start of the
  /// wrong sign closes an unstable loop and is not simulated further.
  double grid_gain_sign = 1;
};

struct ClosedLoopResult {
  FitResult fit;  ///< the plant through the loop (its residual tests against the external excitation)
  /// With ClosedLoopOptions::joint_input_output: the indirect method's fit, from which the joint one
  /// started; `joint` whether the joint fit was made (false when a residual is zero), and the command's
  /// weight relative to the output's (their variances' inverse ratio).
  FitResult indirect;
  bool joint = false;
  double command_weight = 0;
  /// Why the joint fit asked for was not kept (`fit` is then the indirect one): a parameter more than 3
  /// of the indirect one's standard deviations and 5 % from it, or not usable where the indirect is.
  std::string joint_note;
  FitResult direct;  ///< the direct method on the logged command, the closed-loop fit's first start
  bool direct_fitted = false;
  std::string direct_error;  ///< why the direct method could not fit (the command below its own noise)
  /// How the logged command reacts to earlier noise (the residual the closed-loop fit leaves): the
  /// share of its spread that those residuals explain (ResidualAnalysis::feedback_percent of that
  /// residual against the command). The source of the direct method's bias; about 0 on open-loop data.
  double command_reacts_to_noise_percent = 0;
  /// The controller's simulated command per record, and how it follows the logged one (NRMSE %): a
  /// controller that is not the one that flew, a limit reached or a loop at another rate shows here
  /// (the logged command also holds the controller's answer to the noise, which the simulation has not).
  std::vector<std::vector<double>> simulated_command;
  double command_fit_percent = 0;
  std::vector<std::vector<double>> free_initial;  ///< the controller's free initial states per record
  std::vector<std::string> free_names;
  int starts = 0;  ///< starts tried (the direct fit's, and its time constants scaled)
};

/// Fits `structure` (a process model: P1, P2, P3, P1I, P2I, P0I, P2U, P2Z; with or without its delay)
/// through `controller` to `experiments` (each at a whole number of the controller's loops per sample:
/// the loop then runs at the controller's rate, the reference interpolated linearly between samples,
/// the injection held, the output compared at the samples). Throws crossid::Error
/// for a structure the loop cannot be closed around (a gain without lag or delay: an algebraic loop),
/// records whose interval is not a whole number of the controller's, a reference or injection of another
/// length, a loop unstable at the start.
ClosedLoopResult FitClosedLoop(const std::vector<ClosedLoopExperiment>& experiments,
                               const LinearLoopController& controller, const ModelStructure& structure,
                               const FitOptions& options, const ClosedLoopOptions& cl = {});
/// The same with each record's own controller (one per record, or one for all): records of one vehicle
/// whose controller's operating point differs (Betaflight's TPA and dynamic lowpass at each flight's
/// throttle). The controllers must have the same free initial states.
ClosedLoopResult FitClosedLoop(const std::vector<ClosedLoopExperiment>& experiments,
                               const std::vector<LinearLoopController>& controllers,
                               const ModelStructure& structure, const FitOptions& options,
                               const ClosedLoopOptions& cl = {});

/// The loop simulated: the output and the command per sample (what FitClosedLoop's residual is made of).
struct ClosedLoopSimulation {
  std::vector<double> y, u;
};

/// The residual tests' reading of a closed-loop fit or validation, whose excitation is external to the
/// loop (a reference, an injected sweep): what they take for feedback there (the excitation correlating
/// with later residuals) is the excitation's own colour the prewhitening leaves (a sweep's), not a loop
/// reacting to the output; said so, and `feedback` cleared.
void ReadAsExternalExcitation(ResidualAnalysis* r);

/// With the model fixed (its delay included), the controller's free initial states and the plant's
/// initial state by least squares (they enter the output linearly), and the loop simulated from them:
/// what validate compares with another flight (as SimulateWithEstimatedInitialState for the open
/// loop). `free_initial` receives the free states when not null.
ClosedLoopSimulation SimulateClosedLoopWithEstimatedInitialState(const ClosedLoopExperiment& e,
                                                                 const LinearLoopController& controller,
                                                                 const ProcessModel& model,
                                                                 std::vector<double>* free_initial = nullptr);

}  // namespace crossid
