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
#include "fit/residuals.h"
#include "log/log_reader.h"
#include "vehicle/vehicle_file.h"

namespace crossid {

struct ModelValidation {
  std::string model, equation, section, log;
  double t0 = 0, t1 = 0;
  ProcessModel estimate;      ///< the model validated (from the vehicle file, or the holdout fit)
  ProcessModel estimate_std;  ///< its parameters' standard deviations (NaN unknown)
  double fit = 0, rmse = 0, max_error = 0;
  double limit = 0;               ///< the error limit in the output's unit
  std::string limit_source;       ///< where it comes from (ValidateOptions::limit_source, or --max-error)
  std::optional<double> min_fit;  ///< the user's bar, when given
  std::string unit;               ///< of the output
  std::string input_name, output_name;
  bool pass = false;
  std::vector<std::string> reasons;  ///< why it falls short (empty when it passes)
  std::vector<std::string>
      notes;  ///< irregular stretches left in (fit/regime_verdict.h), each naming its log
  /// The tests that decided: "regime", "limit", "independence", "min-fit", "determined", "whiteness" (those
  /// failed), or "residuals independent, within limits" when it passes.
  std::vector<std::string> decided_by;
  ResidualAnalysis residuals;
  bool holdout = false;  ///< parameters fitted on the first part of this log
  std::vector<double> t;
  Samples u, y;  ///< the experiment's (shared with it)
  std::vector<double> yhat;
  Samples w;  ///< the yaw model's second input (p q); empty for the others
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
  std::vector<IdentifiedModel>
      models;  ///< empty (and no processes): chosen per log from its metadata and inputs
  /// process.NAME models of the vehicle file (ProcessSpec), validated on every log beside `models`.
  std::vector<ModelSpec> processes;
  /// Minimum fit, percent: a user's explicit extra bar. Unset: none (the fit a model can reach
  /// is set by the sensor noise; the verdict rests on the residual tests).
  std::optional<double> min_fit;
  double confidence = 0.99;         ///< of the residual tests
  double max_model_error = 5;       ///< percent of the output's spread the model may miss
  double max_relative_std = 0.2;    ///< a parameter of the file less determined than this is a reason
  std::optional<double> max_error;  ///< overrides every model's limit (in its output's unit)
  double rate_limit = 1.0;          ///< rad/s (section 3.5)
  double accel_limit = 5.0;         ///< m/s^2 (section 3.5); the thrust model's limit is m times it
  double angle_limit = 5.0 * std::numbers::pi / 180.0;  ///< rad: "a few degrees" (section 3.3.2.6)
  /// When set (and no max_error): each model's limit is this fraction of its output's range (largest
  /// minus smallest sample of the window), each full-model channel's of its measured range, instead of
  /// the absolute limits above (LimitsFromVehicle: a vehicle other than the thesis's).
  std::optional<double> relative_limit;
  std::string limit_source = "the thesis's section 3.5";  ///< where the limits come from, for the reasons
  bool strict = false;  ///< the whiteness test counts toward the verdict too
  double holdout = 0;   ///< fit on the first 1 - holdout of each log, validate on the rest
  int lags = 25;
  double lowpass_hz = 0;
  bool full_model = true;
  std::optional<std::pair<double, double>> range;
  /// process.NAME models through the log's own controller (fit/closed_loop_log.h: ArduPilot's rate PID
  /// from the log's ATC_ parameters), simulated with it from the loop's setpoint and injection (the
  /// defaults as identify's --closed-loop) and their residuals tested against that excitation.
  bool closed_loop = false;
  std::optional<std::string> setpoint, injection;
  /// The gyro models' input: empty for the stick, "setpoint" for the axis's rate setpoint
  /// (sp_p, sp_q, sp_r: imported PX4 / Betaflight logs), or a channel name.
  std::string input;
};

/// The thesis's vehicle: its mass (1.37 kg) and arm length (0.325 m) within 1 % (Table 3.2).
bool IsThesisVehicle(const VehicleFile& v);

/// The fraction of an output's range a vehicle other than the thesis's is allowed as its largest error
/// when its file sets no limits: half (the thesis's own 1 rad/s is more than its cruise roll's whole
/// range; the verdict rests on the residual tests, the limit catches a model that is plainly off).
inline constexpr double kDefaultRelativeLimit = 0.5;

/// The error limits `crossid validate` judges `v`'s models by: the file's `validation.limits` (`rate`
/// rad/s, `accel` m/s^2, `angle` rad, or `relative`, a fraction of each output's range; each a positive
/// number), else the thesis's section 3.5 for the thesis's vehicle, else kDefaultRelativeLimit of each
/// output's range (the thesis's 1 rad/s judged every vehicle: a racing quad's 12 rad/s flip failed a
/// 94.7 % fit). Throws crossid::Error naming the file and key for a limit that is not a positive number.
void LimitsFromVehicle(const VehicleFile& v, ValidateOptions* o);

struct ValidationReport {
  std::vector<ModelValidation> models;
  std::vector<FullModelCheck> full;
  std::vector<std::string> notes;
  bool pass = true;
};

/// The models a log calls for: its `perturbed` metadata (written by crossid simulate) or its most
/// excited input, and its `gyro_mode`. Throws crossid::Error when it cannot tell.
std::vector<IdentifiedModel> ModelsForLog(const Dataset& log, const Vehicle& v);

/// The channels Validate reads of a log with these options: the models' (every model's when none
/// is named, for ModelsForLog's choice, with the sticks and motors that choice compares) and the
/// full-model check's. A log read with only these (LogReadOptions::columns) validates the same.
std::vector<std::string> ChannelsValidated(const ValidateOptions& o);

/// The sticks ModelsForLog compares to choose a log's models (ua ue ur uth): what a log is read
/// for first when its models are chosen.
const std::vector<std::string>& ChoiceChannels();
/// The other channels Validate reads of a log whose sticks (and metadata) are `sticks`, when the
/// models are chosen: those of the models its perturbed axis calls for, the motors the choice
/// compares for the yaw and thrust axes, the full-model check's. A log read with ChoiceChannels(), then with
/// these, validates as one read with ChannelsValidated(o) (and parses fewer columns: a 10-minute log's cost).
/// Throws ModelsForLog's error when no stick is excited.
std::vector<std::string> ChannelsForChoice(const Dataset& sticks, const ValidateOptions& o);

/// The log at `path` with only the channels Validate reads parsed (a 10-minute log's other columns
/// cost most of its time and memory): ChannelsValidated(o) when the models are named; when they are
/// chosen, its sticks first (the choice compares them), then ChannelsForChoice's: two reads of a
/// few columns rather than one of every candidate's (as fast as one read of the sticks and every
/// gyro model's output, with half its memory). Should the two reads keep different lines (a bad
/// number in a column only one parses, with `skip_bad_lines`), the log is read once with
/// ChannelsValidated(o). The report is the last read's. Throws as ReadLog, or as ModelsForLog when
/// no stick is excited.
LogReadResult ReadLogForValidation(const std::string& path, const ValidateOptions& o, bool skip_bad_lines);

/// The spec of the vehicle file's process.NAME model (identify process): its structure, channels and
/// kind. Throws crossid::Error naming the file (and the process models it has) when it has none such.
ModelSpec ProcessSpec(const VehicleFile& vehicle, const std::string& name);

/// Validates the vehicle file's models on the logs.
ValidationReport Validate(const VehicleFile& vehicle, const std::vector<Dataset>& logs,
                          const ValidateOptions& options);

}  // namespace crossid
