// From logs to experiments: which channels each model reads, and how its output is formed.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <utility>

#include "dataset/dataset.h"
#include "fit/estimator.h"

namespace crossid {

/// The models crossid identifies, named as on the command line (`--model` of validate).
enum class IdentifiedModel {
  kThrust,           ///< eqs. 3.19, 3.22: sum f_i = K_f / (1 + tau_f s) sum v_i
  kYaw,              ///< eq. 3.23: d
  kGyroHoverRoll,    ///< eq. 3.24: phi from ua
  kGyroHoverPitch,   ///< eq. 3.25: theta from ue
  kGyroHoverYaw,     ///< eq. 3.26: r from ur
  kGyroCruiseRoll,   ///< eq. 3.27: p from ua
  kGyroCruisePitch,  ///< eq. 3.28: q from ue
  kGyroCruiseYaw,    ///< eq. 3.29: r from ur
  kProcess,          ///< a generic process model (MATLAB procest) on a channel pair the user names
};

struct ModelSpec {
  IdentifiedModel model;
  std::string name;        ///< "gyro-hover-roll"
  std::string input;       ///< channel: "ua" (thrust: the motors' sum, yaw: their differential)
  std::string output;      ///< channel: "phi" (thrust: the total thrust from acz)
  std::string excitation;  ///< "roll"
  std::string equation;    ///< "eq. 3.24"
  ModelKind kind;          ///< first / second order, or the yaw model
  std::optional<GyroMode> gyro_mode = std::nullopt;  ///< the gyro models' mode (none for thrust and yaw)
};

/// The spec of a model; `tie_poles` picks the tied second-order form for hover roll / pitch.
ModelSpec SpecOf(IdentifiedModel m, bool tie_poles = false);

/// "thrust", "yaw", "gyro-hover-roll", ... ; throws crossid::Error for an unknown name.
IdentifiedModel ParseModelName(const std::string& name);

/// The gyro model of a mode and axis.
IdentifiedModel GyroModel(GyroMode mode, Axis axis);

/// "hover" / "cruise" (as Name() writes them, or by their plain names "attitude" / "rate": the gyro
/// holds an attitude or a rate) and "roll" / "pitch" / "yaw"; nothing for another word.
std::optional<GyroMode> ParseGyroMode(const std::string& name);
std::optional<Axis> ParseAxis(const std::string& name);

struct ExperimentOptions {
  std::optional<std::pair<double, double>> range;  ///< cut each log to this window
  double lowpass_hz = 0;                           ///< zero-phase prefilter on input and output
  int order = 4;
  std::map<std::string, double> trims;  ///< subtracted from inputs and attitudes when set
  std::string input_override;           ///< read the input from this channel instead
  double mass = 0;                      ///< kg, the thrust model's output
  double drag = 0;                      ///< kg/m: when > 0 and the log has u v w, the body drag
                                        ///< of eq. 3.6 is added back to the thrust (eq. 3.9)
  double gravity = 9.80665;
  /// s, >= 0: each output sample was measured this long after its time stamp (a logger that stamps
  /// a loop's start and samples the gyro at its end: one loop). The fitted delay is then the
  /// physical one; 0 (default): the stamps are taken as they are.
  double output_shift_s = 0;
};

/// Builds the experiment of `spec` from one log: cut, prefilter, detrend by the trims, and
/// form the input and output (thrust: sum f = m (g cos theta cos phi - acz), ERRATA eq. 3.22,
/// minus the drag c |v| w when options.drag is set;
/// yaw: u = m1 - m2 + m3 - m4 and w = p q). Throws crossid::Error naming the log for a
/// missing channel, gaps in the time base, or a missing mass.
Experiment MakeExperiment(const Dataset& log, const ModelSpec& spec, const ExperimentOptions& options);
/// The same from a log that is not needed afterwards: its time and the model's channels are taken,
/// not copied (`log` is left without them).
Experiment MakeExperiment(Dataset&& log, const ModelSpec& spec, const ExperimentOptions& options);

/// The channels MakeExperiment needs (an error names them when the log lacks one), and those it
/// reads when they are there (the thrust model's body velocities, for the drag): a command that
/// reads only these of a long log parses a few numbers a line instead of dozens.
std::vector<std::string> ChannelsNeeded(const ModelSpec& spec, const ExperimentOptions& options);
std::vector<std::string> ChannelsRead(const ModelSpec& spec, const ExperimentOptions& options);

}  // namespace crossid
