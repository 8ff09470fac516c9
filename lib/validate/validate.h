// Validation (thesis section 3.5): the identified models simulated on flights they were not
// fitted to, compared with the measurement, residual tests, and a verdict.
#pragma once

#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "dataset/dataset.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "vehicle/vehicle_file.h"

namespace crossid {

/// MATLAB resid's tests: the residuals' autocorrelation (whiteness) and their cross-correlation
/// with the input (independence), normalised, with the band a white residual stays inside.
struct ResidualAnalysis {
  int lags = 25;
  double band = 0;                ///< confidence band: z / sqrt(N) (z = 2.576 for 99 %)
  std::vector<double> autocorr;   ///< lags 0..L, autocorr[0] = 1
  std::vector<double> crosscorr;  ///< lags -L..L: corr(e(t), u(t - k)); k > 0 is a past input
  int auto_outside = 0;           ///< lags 1..L outside the band
  int cross_past_outside = 0;     ///< lags 0..L
  int cross_future_outside = 0;   ///< lags -L..-1 (the input reacting to the residual: feedback)
  int cross_peak_lag = 0;
  bool white = true, independent = true;
  std::string reading;  ///< what a failure means, in plain words
};

/// Computes the tests. A test fails when more than one lag leaves the band (at 99 % one stray
/// lag in 25 is chance).
ResidualAnalysis AnalyseResiduals(const std::vector<double>& residual, const std::vector<double>& input,
                                  int lags = 25, double confidence = 0.99);

struct ModelValidation {
  std::string model, equation, section, log;
  double t0 = 0, t1 = 0;
  ProcessModel estimate;      ///< the model validated (from the vehicle file, or the holdout fit)
  ProcessModel estimate_std;  ///< its parameters' standard deviations (NaN unknown)
  double fit = 0, rmse = 0, max_error = 0;
  double limit = 0;  ///< the error limit in the output's unit
  double min_fit = 0;
  std::string unit;  ///< of the output
  std::string input_name, output_name;
  bool pass = false;
  std::vector<std::string> reasons;  ///< why it falls short (empty when it passes)
  ResidualAnalysis residuals;
  bool holdout = false;  ///< parameters fitted on the first part of this log
  std::vector<double> t, u, y, yhat;
};

/// The gyro-in-the-loop plant driven by the recorded stick inputs (Figures 3.32-3.35):
/// predicted body rates and accelerations against the measured ones.
struct FullModelCheck {
  std::string log;
  std::string mode;
  std::vector<std::string> channels;  ///< p q r acx acy acz
  std::vector<double> rmse, max_error, limit;
  bool pass = true;
  std::vector<std::string> reasons;
  std::vector<double> t;
  std::vector<std::vector<double>> measured, predicted;
};

struct ValidateOptions {
  std::vector<IdentifiedModel> models;  ///< empty: chosen per log from its metadata and inputs
  /// Minimum fit, percent. Unset: 75 for the gyro and yaw models (a wrong gain by 30 % or a
  /// delay twice too long falls below it on the bundled flights), 50 for thrust, whose output
  /// comes from the accelerometer and is noise-limited.
  std::optional<double> min_fit;
  std::optional<double> max_error;  ///< overrides every model's limit (in its output's unit)
  double rate_limit = 1.0;          ///< rad/s (section 3.5)
  double accel_limit = 5.0;         ///< m/s^2 (section 3.5); the thrust model's limit is m times it
  double angle_limit = 5.0 * std::numbers::pi / 180.0;  ///< rad: "a few degrees" (section 3.3.2.6)
  bool strict = false;                                  ///< residual tests count toward the verdict
  double holdout = 0;  ///< fit on the first 1 - holdout of each log, validate on the rest
  int lags = 25;
  double lowpass_hz = 0;
  bool full_model = true;
  std::optional<std::pair<double, double>> range;
  /// The gyro models' input: empty for the stick, "setpoint" for the axis's rate setpoint
  /// (sp_p, sp_q, sp_r: imported PX4 / Betaflight logs), or a channel name.
  std::string input;
};

struct ValidationReport {
  std::vector<ModelValidation> models;
  std::vector<FullModelCheck> full;
  std::vector<std::string> notes;
  bool pass = true;
};

/// The models a log calls for: its `perturbed` metadata (written by crossid simulate) or its most
/// excited input, and its `gyro_mode`. Throws crossid::Error when it cannot tell.
std::vector<IdentifiedModel> ModelsForLog(const Dataset& log, const Vehicle& v);

/// Validates the vehicle file's models on the logs.
ValidationReport Validate(const VehicleFile& vehicle, const std::vector<Dataset>& logs,
                          const ValidateOptions& options);

}  // namespace crossid
