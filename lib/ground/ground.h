// Ground experiments (thesis section 3.3.1): inertia from trifilar pendulum periods (eq. 3.18,
// corrected), the CG from suspension photos, and the thrust stand's polynomial fits (eq. 3.20).
#pragma once

#include <yaml-cpp/yaml.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/csv.h"

namespace crossid {

// ---- trifilar pendulum ----------------------------------------------------------------------

/// One axis of a rig: string length L (m), the distances l_i from the rotation axis to each
/// string (m), the angles a_i at the axis between the two other strings (deg, summing to 360).
struct TrifilarGeometry {
  double length = 0;
  double radii[3] = {0, 0, 0};
  double angles_deg[3] = {120, 120, 120};
  double length_std = 0, radius_std = 0;  ///< stated measurement uncertainties (m)
};

/// Eq. 3.18 with its denominator corrected (ERRATA): string tensions from static balance,
///   J = m g l1 l2 l3 T^2 / (4 pi^2 L) * (l1 sin a1 + l2 sin a2 + l3 sin a3)
///                                    / (l2 l3 sin a1 + l1 l3 sin a2 + l1 l2 sin a3).
/// Equal spacing gives m g R^2 T^2 / (4 pi^2 L).
double TrifilarInertia(double mass, double period, const TrifilarGeometry& g, double gravity = 9.80665);

struct AxisResult {
  std::string axis;              ///< "xx", "yy", "zz"
  std::vector<double> periods;   ///< per trial, s (after the damping correction, if any)
  std::vector<double> J_trials;  ///< kg m^2
  double J = 0;                  ///< mean, kg m^2 (platform subtracted)
  double std = 0;                ///< from the trials' spread and the stated uncertainties
  double std_spread = 0, std_measurement = 0;
  double platform_J = 0;
  double damping_ratio = 0;  ///< from a recorded oscillation, 0 otherwise
};

/// Reads a rig file (docs/ground.md) and computes every axis. `record_loader` reads the
/// oscillation logs named by `record:` (relative to the rig file). Throws crossid::Error
/// naming the file and key for an impossible rig.
std::vector<AxisResult> ComputeInertia(const YAML::Node& rig, const std::string& name);

// ---- centre of gravity -------------------------------------------------------------------------

struct CgResult {
  double u = 0, v = 0;  ///< intersection, in the photos' common frame (m, from the centre)
  double distance = 0;  ///< from the geometric centre, m
  double rms_line_distance = 0;
  std::string axis_u, axis_v;  ///< body axes of the photos' u and v (e.g. "x", "y")
  std::size_t lines = 0;
};

/// Least-squares intersection of the plumb lines of a photo file (docs/ground.md).
CgResult ComputeCg(const YAML::Node& photos, const std::string& name);

// ---- thrust stand --------------------------------------------------------------------------------

/// A least-squares polynomial fit on centred and scaled abscissae (eq. 3.20: a^ = (a - mu1) / mu2),
/// coefficients returned for the original abscissa, highest power first (MATLAB polyfit).
struct PolyFit {
  std::vector<double> coefficients;
  double mu1 = 0, mu2 = 1;
  double r2 = 0, rms_residual = 0;
  double Eval(double x) const;
};
PolyFit FitPolynomial(const std::vector<double>& x, const std::vector<double>& y, int degree);

struct StandResult {
  PolyFit thrust_vs_input;                  ///< K_f = slope (eq. 3.19's static gain)
  std::optional<PolyFit> thrust_vs_omega2;  ///< K_omega = slope (eq. 3.4)
  std::optional<PolyFit> omega_vs_input;    ///< K_v = slope (eq. 3.5)
  std::optional<PolyFit> omega_vs_input_quadratic;
  std::optional<PolyFit> power_vs_thrust;
  double K_f = 0, K_omega = 0, K_v = 0;
  std::vector<std::string> notes;  ///< e.g. "omega is not linear in the input"
  std::size_t samples = 0;
};
StandResult FitThrustStand(const CsvTable& t, const std::string& name);

/// tau_f from a thrust-stand step record (columns t, input, and thrust or voltage): the rotor's
/// first-order lag of eq. 3.19 fitted to the square-wave response, the input held between
/// samples (the ESC holds its command).
struct StepRecordFit {
  double tau_f = 0, tau_f_std = 0;  ///< s
  double fit_percent = 0;
  std::string output;  ///< "thrust" or "voltage"
};

/// True when `t` is a step record (it has a t column) rather than a steady-state table.
bool IsStepRecord(const CsvTable& t);

/// Fits the record. Throws crossid::Error naming `name` for missing columns, fewer than 10 rows,
/// times that do not increase, or a fit that is not usable.
StepRecordFit FitStepRecord(const CsvTable& t, const std::string& name);

}  // namespace crossid
