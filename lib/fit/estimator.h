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
#include <optional>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "dataset/samples.h"
#include "fit/residuals.h"
#include "model/models.h"
#include "preprocess/regimes.h"

namespace crossid {

/// One experiment: uniformly sampled input(s) and output. The signals are a log's samples when the
/// experiment reads them as they are (shared with the dataset, or an array in memory: no copy), or the
/// ones computed from it (a filtered, detrended or summed channel).
struct Experiment {
  std::string source;  ///< log file, for messages and the vehicle file's `source`
  double t0 = 0, t1 = 0;
  double h = 0.02;                   ///< sample interval, s
  Samples u;                         ///< the input
  Samples w;                         ///< a known second input (the yaw model's p q), empty otherwise
  Samples y;                         ///< the measured output
  std::string input_name = "u";      ///< for messages: "ua"
  std::string excitation = "input";  ///< for messages: "roll"
  /// The stretches that are not the flying vehicle's linear regime (preprocess/regimes.h: a body
  /// rate at the gyro's full scale, a motor at its maximum, an idle input), in samples of u and y,
  /// found by MakeExperiment from the log; the fit sizes them by their share of its residual.
  std::vector<IrregularStretch> irregular;
};

/// Which model is fitted: an alternative of the ProcessModel variant (lib/model/models.h), by its
/// index there, packed for the optimiser as the model declares (kParameters) or, when `tied`, with
/// its time constants tied into one (the model's Tied packing: GyroHover's tau1 = tau2). The kinds
/// are the variant's alternatives, then those with a Tied packing (fit/kinds.h): adding a model to
/// the variant adds its kind.
struct ModelKind {
  int model = 0;
  bool tied = false;
  constexpr bool operator==(const ModelKind&) const = default;
  /// The thesis's models, by name.
  static const ModelKind kFirstOrder, kSecondOrder, kSecondOrderTied, kYaw, kThrust;
};

/// The index of M in the ProcessModel variant.
template <typename M, std::size_t I = 0>
constexpr int ModelIndex() {
  static_assert(I < std::variant_size_v<ProcessModel>, "not a model of the ProcessModel variant");
  if constexpr (std::is_same_v<std::variant_alternative_t<I, ProcessModel>, M>) {
    return static_cast<int>(I);
  } else {
    return ModelIndex<M, I + 1>();
  }
}
/// The kind that fits M (a model for double), tied or not.
template <typename M>
constexpr ModelKind KindOf(bool tied = false) {
  return {ModelIndex<M>(), tied};
}
inline constexpr ModelKind ModelKind::kFirstOrder = KindOf<FirstOrderRate<>>();
inline constexpr ModelKind ModelKind::kSecondOrder = KindOf<GyroHover<>>();
inline constexpr ModelKind ModelKind::kSecondOrderTied = KindOf<GyroHover<>>(true);
inline constexpr ModelKind ModelKind::kYaw = KindOf<YawTorque<>>();
inline constexpr ModelKind ModelKind::kThrust = KindOf<RotorThrust<>>();

/// The estimator's kind of a process structure.
ModelKind ProcessKind(ProcessStructure s);
/// Whether the kind's initial state carries the output's offset (an integrator's, P1I and P2I):
/// no separate offset is then estimated.
bool OffsetInInitialState(ModelKind k);

/// What an experiment's output holds beside the model's response to its input, fitted with the
/// model per experiment: an offset (the output's; the yaw model's is its input's, the motor
/// differential's b; none for a model whose initial state carries it) and the initial state.
struct InitialCondition {
  double offset = 0;
  std::vector<double> state;  ///< x(0), in the model's state order
  /// As the solver packs them, [offset, state...], and back.
  std::vector<double> Packed() const;
  static InitialCondition FromPacked(const std::vector<double>& packed);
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
  YawConstants yaw;  ///< the yaw model's known numbers
};

/// How the output-error problem is solved: the same optimum either way (a test checks it).
enum class FitSolver {
  kStreaming,  ///< LM on normal equations accumulated sample by sample: memory and time linear in N
  kDense,      ///< Ceres with an N x p autodiff Jacobian (the reference; memory N x p)
};

struct FitOptions {
  double max_delay_s = 0.5;  ///< delay search range [0, max]
  double tau_min_s = 0;      ///< 0: a twentieth of a sample
  double tau_max_s = 20;
  int max_iterations = 100;
  std::optional<double> min_fit_percent;  ///< a fit below this (percent) is not usable; unset: no bar
  /// The residual tests (fit/residuals.h) at this confidence; a model whose residuals depend on
  /// the input by more than max_model_error percent of the output's spread is not usable.
  double confidence = 0.99;
  double max_model_error = 5;
  /// A model parameter whose (colour-corrected) standard deviation exceeds this fraction of its
  /// value is not determined by the data: not usable. A delay (it may be 0) when its std exceeds
  /// both that share of it and one sample (Undetermined, fit/verdict.h).
  double max_relative_std = 0.2;
  double min_excitation = 0.01;  ///< input RMS below this is no excitation (input units)
  double correlation_warning = 0.95;
  FitSolver solver = FitSolver::kStreaming;
  bool IsValid(std::string* why) const;
};

/// Why a converged fit is not an answer (FitResult::problems); the message says what is wrong,
/// the caller adds what to do.
struct FitProblem {
  enum class Kind {
    kNotConverged,      ///< the solver stopped without converging
    kAtLowerBound,      ///< a time constant at a lower bound of a sample or more (below: a warning)
    kAtUpperBound,      ///< a time constant at its upper bound: the output does not follow
    kDelayAtRangeEnd,   ///< the delay at the top of its search range
    kBelowMinimumFit,   ///< the fit is below FitOptions::min_fit_percent
    kWrongSign,         ///< a parameter whose sign the physics fixes came out the other way (yaw d <= 0)
    kInputDependent,    ///< the residuals depend on the input beyond FitOptions::max_model_error
    kUndetermined,      ///< a parameter's relative std beyond FitOptions::max_relative_std
    kAboveMaximumCost,  ///< the frequency-domain fit's CIFER cost beyond its bar
    kNotOneRegime,      ///< a crash, or saturated motors or an idle input holding much of the residual
  };
  Kind kind;
  std::string message;
  /// The test that found it, for reports and JSON: "converged", "bounds", "delay-range",
  /// "min-fit", "sign", "independence", "determined", "max-cost", "regime".
  const char* Test() const;
};

struct FitWarning {
  enum class Kind {
    kCorrelated,      ///< two parameters nearly indistinguishable
    kNoCovariance,    ///< no uncertainties
    kBelowOneSample,  ///< a time constant below one sample: the model reads as one with fewer lags
    kIrregular,       ///< saturated motors or an idle input, holding little of the residual: left in
  };
  Kind kind;
  std::string message;
  std::string first, second;  ///< the parameters of a kCorrelated warning
};

/// One estimated parameter, in the model's order with its delay last (for reports and JSON).
struct ParameterEstimate {
  std::string name;
  double value = 0;
  /// The standard deviation corrected for the residual's colour (Morelli and Klein's correction
  /// of the Cramer-Rao bound, with the residual's autoregressive noise model), and the classical
  /// one that assumes white residuals (sigma^2 (J^T J)^-1). NaN when the covariance is singular.
  double std = 0, std_white = 0;
};

/// The estimate: the model with named parameters, their standard deviations in a model of the
/// same type, the fit, and whether it is usable (as Ceres' Solver::Summary).
struct FitResult {
  ProcessModel model;
  ProcessModel model_std;        ///< each parameter's (colour-corrected) standard deviation in its own field
  ProcessModel model_std_white;  ///< the classical standard deviations (white residuals assumed)
  std::vector<ParameterEstimate> parameters;
  Eigen::MatrixXd correlation;  ///< of `parameters`, from the corrected covariance
  double fit_percent = 0;       ///< NRMSE fit over all experiments (MATLAB compare)
  std::vector<double> fit_per_experiment;
  double rmse = 0;
  double noise_std = 0;  ///< residual standard deviation
  /// The residual tests (noise model, attainable fit, dependence on the input, whiteness); not
  /// `analysed` for records too short for them (under 200 samples).
  ResidualAnalysis residuals;
  bool analysed = false;
  std::vector<std::vector<double>> simulated;  ///< model output per experiment
  std::vector<InitialCondition> initial;       ///< per experiment
  /// Their names: the offset's ("y0"; yaw: "input_offset") and each state's ("x0", "xdot0", ...).
  std::string offset_name;
  std::vector<std::string> state_names;
  std::vector<FitWarning> warnings;
  std::vector<FitProblem> problems;  ///< empty: usable
  int iterations = 0;
  int delay_samples_searched = 0;
  std::string solver_report;  ///< Ceres' BriefReport

  bool IsUsable() const { return problems.empty(); }
  /// One line: the parameters with their uncertainties, the fit, and the first problem if any.
  std::string BriefReport() const;
  /// The model as its type: Model<GyroHover<>>(); throws std::bad_variant_access for another.
  template <typename M>
  const M& Model() const {
    return std::get<M>(model);
  }
  template <typename M>
  const M& ModelStd() const {
    return std::get<M>(model_std);
  }
  /// A parameter's value / standard deviation by name (NaN when the model has none such).
  double Value(const std::string& name) const;
  double Std(const std::string& name) const;
};

/// Fits `structure` to `experiments` (all with the same sample interval). Throws
/// crossid::Error with a one-line reason when the data cannot be fitted (too few or missing
/// samples, different rates, no excitation of the input). A fit that is not an answer (not
/// converged, a parameter at a bound, below options.min_fit_percent) is returned with its
/// FitResult::problems.
FitResult FitProcessModel(const std::vector<Experiment>& experiments, const ModelStructure& structure,
                          const FitOptions& options);

/// Throws crossid::Error naming the experiment's source unless every input and output sample
/// is finite; the message gives the longest complete stretch as a --range that selects exactly it.
void RequireCompleteSamples(const Experiment& e);

/// With the model fixed (its delay included; structure.kind tells how it is packed, the rest of
/// `structure` how the input is held and whether offsets are estimated), estimates only
/// experiment `e`'s offsets and initial state and returns the simulated output (what MATLAB's
/// compare does with InitialCondition 'estimate'). `initial_out` receives them when not null.
std::vector<double> SimulateWithEstimatedInitialState(const Experiment& e, const ModelStructure& structure,
                                                      const ProcessModel& model,
                                                      InitialCondition* initial_out = nullptr);

/// Compares the automatic-differentiation Jacobians of the output-error residual of `e`
/// at (`model`, `initial`) with central finite differences; returns true when they agree
/// to 1e-5 of each Jacobian column's largest entry, and the worst such error.
/// (ceres::GradientChecker's Ridders differences disagreed with both here; see the note in
/// docs/identification.md.)
/// The delay block is evaluated at `delay` (DelayOf(model) for models with one; any value for
/// the yaw model, whose residual takes a delay block though eq. 3.23 has none).
bool CheckResidualJacobians(const Experiment& e, const ModelStructure& structure, const ProcessModel& model,
                            double delay, const InitialCondition& initial, double* max_relative_error);

/// Checks the streaming solver's normal equations (J^T J, J^T r and the cost, accumulated from
/// its sensitivity pass, hand-written for all but the yaw model) against those formed from the
/// autodiff Jacobian of the dense solver's residual, at (`model`, `delay`, `initial`) with the
/// delay free when `structure.estimate_delay`; true when every entry agrees to 1e-9 of its scale
/// (sqrt(H_aa H_bb) for H, sqrt(H_aa r^T r) for J^T r), and the worst such error.
bool CheckStreamingNormalEquations(const Experiment& e, const ModelStructure& structure,
                                   const ProcessModel& model, double delay, const InitialCondition& initial,
                                   double* max_relative_error);

/// Root mean square.
double Rms(std::span<const double> v);

/// NRMSE fit in percent: 100 (1 - |y - yhat| / |y - mean(y)|), MATLAB compare's definition.
double FitPercent(std::span<const double> y, std::span<const double> yhat);

}  // namespace crossid
