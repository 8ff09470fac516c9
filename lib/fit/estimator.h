// Output-error (simulation-error) identification of the process models with Ceres: the
// prediction-error method for these models, as MATLAB's IDENT / procest do it.
//
// Every experiment is simulated from its own initial state on its recorded input, with the
// model discretised exactly (lib/model/lti.h, first-order hold), and the sum of squared
// output errors is minimised with automatic differentiation through the whole trajectory.
// A delay is found by a search over whole samples (with the linear parameters solved by
// least squares at every point of a time-constant grid) and then refined continuously with
// the input interpolated. Uncertainties come from Ceres' covariance scaled by the residual
// variance.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

namespace crossid {

/// One experiment: uniformly sampled input(s) and output.
struct Experiment {
  std::string source;  ///< log file, for messages and the vehicle file's `source`
  double t0 = 0, t1 = 0;
  double h = 0.02;                   ///< sample interval, s
  std::vector<double> u;             ///< the input
  std::vector<double> w;             ///< a known second input (the yaw model's p q), empty otherwise
  std::vector<double> y;             ///< the measured output
  std::string input_name = "u";      ///< for messages: "ua"
  std::string excitation = "input";  ///< for messages: "roll"
};

enum class ModelKind {
  kFirstOrder,       ///< [K, tau]
  kSecondOrder,      ///< [K, tau1, tau2]
  kSecondOrderTied,  ///< [K, tau] with tau1 = tau2 = tau
  kYaw,              ///< [d], eq. 3.23
};

struct ModelStructure {
  ModelKind kind = ModelKind::kFirstOrder;
  bool estimate_delay = false;
  double fixed_delay = 0;        ///< s, when the delay is not estimated
  bool estimate_offsets = true;  ///< output offset (or, for yaw, the input offset b)
  /// The input between samples: linear (first-order hold, for a sampled continuous signal such
  /// as a stick) or held (zero-order hold, for the commands of a digital controller, which the
  /// servo and ESC hold until the next one). MATLAB's InterSample 'foh' / 'zoh'.
  bool zero_order_hold = false;
  // Known constants of the yaw model.
  double Jzz = 0, K_v = 0, tau_f = 0, coupling = 0;
};

struct FitOptions {
  double max_delay_s = 0.5;  ///< delay search range [0, max]
  double tau_min_s = 0;      ///< 0: a twentieth of a sample
  double tau_max_s = 20;
  int max_iterations = 100;
  double min_fit_percent = 50;   ///< below this the fit is not usable
  double min_excitation = 0.01;  ///< input RMS below this is no excitation (input units)
  double correlation_warning = 0.95;
  bool IsValid(std::string* why) const;
};

struct FitResult {
  std::vector<std::string> names;  ///< model parameters (and "delay" when estimated)
  std::vector<double> values;
  std::vector<double> std;      ///< standard deviations (NaN when the covariance is singular)
  Eigen::MatrixXd correlation;  ///< of the reported parameters
  double fit_percent = 0;       ///< NRMSE fit over all experiments (MATLAB compare)
  std::vector<double> fit_per_experiment;
  double rmse = 0;
  double noise_std = 0;                        ///< residual standard deviation
  std::vector<std::vector<double>> simulated;  ///< model output per experiment
  std::vector<std::vector<double>> nuisance;   ///< per experiment: offsets and initial state
  std::vector<std::string> nuisance_names;
  std::vector<std::string> warnings;
  int iterations = 0;
  int delay_samples_searched = 0;
  std::string solver_report;

  double Value(const std::string& name) const;
  double Std(const std::string& name) const;
};

/// Fits `structure` to `experiments` (all with the same sample interval). Throws
/// crossid::Error with a one-line reason and what to do when an experiment has no
/// excitation, the solver does not converge, a parameter ends at a bound, or the fit is
/// below options.min_fit_percent.
FitResult FitProcessModel(const std::vector<Experiment>& experiments, const ModelStructure& structure,
                          const FitOptions& options);

/// Throws crossid::Error naming the experiment's source unless every input and output sample
/// is finite; the message gives the longest complete stretch as a --range that selects exactly it.
void RequireCompleteSamples(const Experiment& e);

/// With the model parameters fixed at `values` (FitResult::names order, delay last when
/// estimated), estimates only experiment `e`'s offsets and initial state and returns the
/// simulated output (what MATLAB's compare does with InitialCondition 'estimate').
/// `nuisance_out` receives them when not null.
std::vector<double> SimulateWithEstimatedInitialState(const Experiment& e, const ModelStructure& structure,
                                                      const std::vector<double>& values,
                                                      std::vector<double>* nuisance_out = nullptr);

/// Compares the automatic-differentiation Jacobians of the output-error residual of `e`
/// at (`values`, `nuisance`) with central finite differences; returns true when they agree
/// to 1e-5 of each Jacobian column's largest entry, and the worst such error.
/// (ceres::GradientChecker's Ridders differences disagreed with both here; see the note in
/// docs/identification.md.)
bool CheckResidualJacobians(const Experiment& e, const ModelStructure& structure,
                            const std::vector<double>& values, const std::vector<double>& nuisance,
                            double* max_relative_error);

/// Root mean square.
double Rms(const std::vector<double>& v);

/// NRMSE fit in percent: 100 (1 - |y - yhat| / |y - mean(y)|), MATLAB compare's definition.
double FitPercent(const std::vector<double>& y, const std::vector<double>& yhat);

}  // namespace crossid
