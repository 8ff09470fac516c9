// The output-error fit's verdict, for every model kind from its declared parameters (names, roles,
// bounds: lib/model/models.h): parameters at a bound, the estimates with their standard deviations
// and correlations, a sign the physics fixes, the residuals' dependence on the input, time
// constants below one sample, undetermined parameters and the fit bar. Non-template.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <utility>
#include <vector>

#include "fit/estimator.h"
#include "model/models.h"

namespace crossid {

/// The one "determined" rule of every verdict (time- and frequency-domain fits, validate): a
/// parameter whose standard deviation exceeds max_relative_std of its value is not determined by
/// the data (a value of 0 with any std: infinitely). A delay may be 0, where a relative std means
/// nothing: it is not determined when its std exceeds both that share of it and one sample
/// interval h (a delay known to within a sample is known). A NaN std (no covariance) is not judged
/// here.
bool Undetermined(const ParameterInfo& p, double value, double std, double max_relative_std, double h);
/// Why: "NAME is not determined by this data: V +- S (P %, bar B %)" (a delay: "... more than a
/// sample, H ms").
std::string UndeterminedReason(const ParameterInfo& p, double value, double std, double max_relative_std,
                               double h);

/// Each parameter's bounds in a fit, from its declared role: a time constant within [tau_min,
/// tau_max], a delay within [0, max_delay], a model's declared range where it gives one (it takes
/// precedence over the role's); otherwise unbounded (infinite).
std::vector<std::pair<double, double>> ParameterBounds(const std::vector<ParameterInfo>& declared,
                                                       double tau_min, double tau_max, double max_delay);

/// What the verdict knows of the fitted model: its packed parameters' declarations, its delay's
/// name, and the fit's settings that bound them.
struct VerdictModel {
  std::vector<ParameterInfo> declared;
  std::string delay_name;
  bool estimate_delay = false;
  double h = 0;        ///< sample interval, s
  double tau_min = 0;  ///< the time constants' lower bound, s
  /// A one-pole model (FirstOrderRate, P1) that the estimator fits again as the gain with a delay
  /// when its lag is below a sample and undetermined (FitProcessModel); any other model's such lag
  /// is a refusal: it is written as no number.
  bool reduces_to_gain = false;
};

/// The noise the residuals show, for the covariances: the noise model, the residual variance (its
/// degrees of freedom those of the fit) and the innovation variance with the same.
struct FitNoise {
  NoiseModel noise;
  double sigma2 = 0, innovation = 0;
};

/// From res->simulated (one per experiment): the fit over all experiments (MATLAB compare's NRMSE
/// on them joined) and per experiment, the RMSE, the residual std, and the residual tests
/// (fit/residuals.h) at the model's time scale and delay; records under 200 samples get only the
/// noise model.
FitNoise AnalyseFit(const std::vector<Experiment>& ex, double time_scale, double delay, int free_params,
                    const FitOptions& o, FitResult* res);

/// Problems of parameters that ended at a bound (time constants at either end of their range, a
/// declared bound, the delay at the top of its search range), of the packed p and delay.
void AddBoundProblems(const VerdictModel& m, const std::vector<double>& p, double delay, const FitOptions& o,
                      std::vector<FitProblem>* problems);

/// Sorts the time constants of p slowest first, permuting both covariances (the model's parameters
/// then its delay) with them: for models whose poles are interchangeable.
void SortPolesSlowestFirst(const VerdictModel& m, std::vector<double>* p, Eigen::MatrixXd* cov,
                           Eigen::MatrixXd* cov_white);

/// res->parameters (value, corrected and classical std), the correlation matrix and a warning for
/// each pair beyond o.correlation_warning, from the covariances of [p, delay when estimated].
void SetEstimates(const VerdictModel& m, const std::vector<double>& p, double delay,
                  const Eigen::MatrixXd& cov, const Eigen::MatrixXd& cov_white, const FitOptions& o,
                  FitResult* res);

/// The verdict on what the data allow, after SetEstimates: a sign the physics fixes, residuals that
/// depend on the input, time constants below one sample that the data do not determine (a warning
/// for a model that reduces to the gain with a delay, which the estimator then fits; a refusal
/// naming the model with one pole fewer otherwise), parameters the data do not determine, and the
/// fit bar.
void AddVerdict(const VerdictModel& m, double delay, const FitOptions& o, FitResult* res);

}  // namespace crossid
