// The vehicle parameter file (format: docs/vehicle-file.md, ../shared/spec/params-format.md).
//
// One YAML file per vehicle, grown section by section as the identification campaign goes
// on. Reading is typed and checked: a bad value is a crossid::Error such as
//   vehicle.yaml: rotor.tau_f must be a positive number, found "abc"
// Writing merges one section into the file, keeps every other key, writes numbers in their
// shortest round-trip form (they read back bit for bit) and replaces the file atomically.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "model/models.h"

namespace crossid {

/// Principal moments of inertia, kg m^2 (J = diag(Jxx, Jyy, Jzz), thesis eq. 3.1).
struct Inertia {
  double Jxx = 0, Jyy = 0, Jzz = 0;
};

struct VehicleParams {
  std::optional<double> mass;        ///< kg
  std::optional<double> arm_length;  ///< m, CG to each rotor (l in eqs. 3.11-3.12)
  std::optional<Inertia> inertia;
  std::optional<Inertia> inertia_std;
  std::optional<double> drag;  ///< kg/m, lumped (1/2) rho C_d A of eq. 3.6 (a crossid extension)
  std::optional<std::array<double, 3>>
      cg;  ///< m, CG position {x, y, z} (crossid cg; axes not measured are 0)
};

/// Rotor model, eqs. 3.4, 3.5, 3.10, 3.19: f = K_f / (1 + tau_f s) v, Omega = K_v / (1 + tau_f s) v.
struct RotorParams {
  std::optional<double> K_f;      ///< N per unit motor input
  std::optional<double> tau_f;    ///< s
  std::optional<double> K_v;      ///< rad/s per unit motor input
  std::optional<double> K_omega;  ///< N per (rad/s)^2
  std::optional<double> d;        ///< reactive torque coefficient, Q = d Omega
};

/// gyro.hover: the angle models of eqs. 3.24, 3.25 and the yaw rate of eq. 3.26 (lib/model).
struct GyroHoverParams {
  std::optional<GyroHover<>> roll, pitch;
  std::optional<FirstOrderRate<>> yaw_rate;
};

/// gyro.cruise: the rate models of eqs. 3.27-3.29.
struct GyroCruiseParams {
  std::optional<FirstOrderRate<>> roll_rate, pitch_rate, yaw_rate;
};

/// Hover trim, Table 3.4.
struct TrimParams {
  double ua = 0, ue = 0, uth = 0, ur = 0;  ///< normalised inputs
  double phi = 0, theta = 0, psi = 0;      ///< rad
};

struct PidGains {
  double kp = 0, kd = 0, ki = 0;
};

struct LoopGains {
  std::optional<PidGains> roll, pitch, heading, x, y;
};

/// control: the loops' gains (Table 4.1's units), and control.tuned beside them.
struct ControlParams : LoopGains {
  LoopGains tuned;  ///< control.tuned: crossid's gains where Table 4.1's do not fly
};

struct ServoParams {
  std::map<std::string, int> channels;  ///< input name -> servo controller output
  double pulse_min_us = 1000, pulse_center_us = 1500, pulse_max_us = 2000;
};

/// A process model under process.NAME (identify process): its structure as written ("P1D", with D
/// when the delay was estimated), its channels and the model with its parameters.
struct ProcessSectionModel {
  std::string structure, input, output;
  bool delay = false;  ///< the structure has D
  ProcessModel model;
  /// s: each output sample was measured this long after its time stamp (identify --output-shift,
  /// written as `output_shift`); validate reads the output as the fit did.
  double output_shift = 0;
};

/// Everything crossid reads from a vehicle file; absent sections stay empty.
struct Vehicle {
  VehicleParams vehicle;
  RotorParams rotor;
  GyroHoverParams gyro_hover;
  GyroCruiseParams gyro_cruise;
  std::optional<TrimParams> trim;
  ControlParams control;
  std::optional<ServoParams> servo;
  std::map<std::string, ProcessSectionModel> processes;  ///< process.NAME, by NAME
};

/// A loaded vehicle file: the typed view and the YAML tree it came from.
struct VehicleFile {
  std::string path;
  YAML::Node root;
  Vehicle params;

  /// Loads and checks `path`. Throws crossid::Error naming the file and the key.
  static VehicleFile Load(const std::string& path);
  /// Load, or, when no file is at `path`, a new empty vehicle (format crossid-params/1) that a
  /// tool's first section creates (MergeIntoVehicleFile): what the commands that write one use.
  static VehicleFile LoadOrNew(const std::string& path);
  /// Parses YAML text; `name` stands for the file in messages.
  static VehicleFile Parse(const std::string& text, const std::string& name);

  /// The value or an error "FILE: KEY is missing: WHAT_TO_DO".
  double Require(const std::optional<double>& v, const std::string& key,
                 const std::string& what_to_do = "") const;
};

/// Checks a YAML tree as a vehicle file and returns its typed view.
Vehicle ReadVehicle(const YAML::Node& root, const std::string& name);

/// YAML text parsed; a syntax error is a crossid::Error "NAME:LINE: not valid YAML: ...".
YAML::Node ParseYaml(const std::string& text, const std::string& name);

/// A YAML file read and parsed, errors as ParseYaml's (rig and photo files use it too).
YAML::Node LoadYamlFile(const std::string& path);

/// An empty map written on one line ({a: 1, b: 2}), as the spec shows small groups.
YAML::Node FlowMap();

/// A YAML scalar holding `v` in its shortest round-trip decimal form.
YAML::Node NumberNode(double v);

/// Recursively merges `update` into `base`: maps merge key by key, anything else replaces.
void MergeNode(YAML::Node base, const YAML::Node& update);

/// Merges `update` (a map of sections) into the vehicle file at `path` and writes it back
/// atomically; a missing file is created with "format: crossid-params/1". The merged tree is
/// checked before writing: if it is not a valid vehicle file, nothing is written.
/// `replace` names dotted paths ("gyro.hover.roll") that the update replaces whole instead of
/// merging into, so no stale key of an earlier fit survives beside the new one; a replaced
/// section keeps its place among its siblings.
void MergeIntoVehicleFile(const std::string& path, const YAML::Node& update,
                          const std::vector<std::string>& replace = {});

/// YAML text of a vehicle tree (block style, keys in their order).
std::string EmitVehicleYaml(const YAML::Node& root);

/// "gyro.hover.roll" -> {"gyro", "hover", "roll"}.
std::vector<std::string> SplitDottedKey(const std::string& dotted);

/// The update {gyro: {hover: {roll: section}}} that puts `section` at the dotted key.
YAML::Node UpdateAt(const std::string& dotted, const YAML::Node& section);

// ---- Typed writers: what `crossid identify` writes (docs/vehicle-file.md). Each gives the
// section or the keys that ReadVehicle reads back into the same struct, bit for bit.

/// Where a fit came from: `source: {log, t0, t1}` (a list for several experiments).
struct FitSource {
  std::string log;
  double t0 = 0, t1 = 0;
};

/// A fit's record beside its parameters: standard deviations (NaN ones left out), the fit in
/// percent (rounded to 0.01) and the sources.
struct FitRecord {
  double fit_percent = 0;
  std::vector<FitSource> sources;
};

/// gyro.hover.roll / pitch on one line: {K, tau1, tau2, delay, std: {...}, fit, source}.
YAML::Node GyroHoverSection(const GyroHover<>& m, const GyroHover<>& std, const FitRecord& record);

/// A first-order rate axis: {K, tau[, delay], std, fit, source}; the delay when `with_delay`.
YAML::Node FirstOrderRateSection(const FirstOrderRate<>& m, const FirstOrderRate<>& std, bool with_delay,
                                 const FitRecord& record);

/// The rotor keys of the thrust fit: K_f, tau_f[, delay_f], std, fit.thrust, source (a map to
/// merge into `rotor`, which also holds ground results).
YAML::Node RotorThrustKeys(const RotorThrust<>& m, const RotorThrust<>& std, bool with_delay,
                           const FitRecord& record);

/// The rotor keys of the yaw fit: d, std.d, fit.yaw, source_yaw.
YAML::Node YawTorqueKeys(const YawTorque<>& m, const YawTorque<>& std, const FitRecord& record);

/// A generic process model (MATLAB procest's structures) under process.NAME: {structure (with D
/// when the delay was estimated), input, output, its parameters (K, Tp1, ..., Td), std, fit,
/// source}.
YAML::Node ProcessSection(const ProcessModel& m, const ProcessModel& std, bool with_delay,
                          const std::string& structure, const std::string& input, const std::string& output,
                          const FitRecord& record);

/// The ground experiments' updates (section 3.3.1), each the whole update MergeIntoVehicleFile takes.
/// vehicle.inertia from the trifilar pendulum's axes: {J<axis>: J, std: {J<axis>: std}}.
struct AxisInertia {
  std::string axis;  ///< "xx", "yy", "zz"
  double J = 0, std = 0;
};
YAML::Node InertiaUpdate(const std::vector<AxisInertia>& axes);
/// vehicle.cg from the plumb lines' intersection: the two body axes it locates, in m.
YAML::Node CgUpdate(const std::string& axis_u, double u, const std::string& axis_v, double v);
/// rotor.static from the thrust stand and the step record (each measured only when its file was
/// given), and the rotor's own K_f / tau_f as starts for the flights' fits where `existing` has none;
/// K_omega and K_v always (only the stand measures them).
struct StaticRotor {
  std::optional<double> K_f, r2_thrust_input;                            ///< thrust vs input
  std::optional<double> K_omega, K_v, r2_thrust_omega2, r2_omega_input;  ///< with rpm
  std::optional<double> tau_f, tau_f_std;                                ///< the step record
};
YAML::Node StaticRotorUpdate(const StaticRotor& m, const RotorParams& existing);

/// The trim section (Table 3.4) from channel means and spreads of a steady hover window:
/// inputs, attitude, rates, velocity, acceleration, motors, std, source.
YAML::Node TrimSection(const std::map<std::string, double>& mean, const std::map<std::string, double>& std,
                       const FitSource& source);

}  // namespace crossid
