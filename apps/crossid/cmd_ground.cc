// crossid inertia, crossid cg, crossid identify static: the ground experiments (section 3.3.1).
#include <fmt/format.h>

#include <cmath>
#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "fit/estimator.h"
#include "ground/ground.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

int RunInertia(const po::variables_map& vm) {
  if (!vm.count("rig")) throw UsageError("give the rig file");
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  const std::string rig = vm["rig"].as<std::vector<std::string>>()[0];
  const std::vector<AxisResult> r = ComputeInertia(LoadYamlFile(rig), rig);
  std::vector<AxisInertia> axes;
  for (const auto& a : r) axes.push_back({a.axis, a.J, a.std});
  MergeIntoVehicleFile(vm["params"].as<std::string>(), InertiaUpdate(axes));
  if (vm.count("json")) {
    nlohmann::json out = {{"rig", rig}, {"vehicle", vm["params"].as<std::string>()}};
    for (const auto& a : r) {
      out["axes"][a.axis] = {{"J", a.J},
                             {"std", a.std},
                             {"std_spread", a.std_spread},
                             {"std_measurement", a.std_measurement},
                             {"periods", a.periods},
                             {"J_trials", a.J_trials},
                             {"platform_J", a.platform_J},
                             {"damping_ratio", a.damping_ratio}};
    }
    PrintJson(out);
    return 0;
  }
  std::cout << fmt::format("inertia from {} (eq. 3.18, corrected) -> {}\n", rig,
                           vm["params"].as<std::string>());
  for (const auto& a : r) {
    std::cout << fmt::format(
        "  J{}  {:.6g} kg m^2  +- {:.2g} (trials {:.2g}, measurement {:.2g}); {} trial{}, mean period "
        "{:.4g} s{}{}\n",
        a.axis, a.J, a.std, a.std_spread, a.std_measurement, a.periods.size(),
        a.periods.size() > 1 ? "s" : "",
        [&] {
          double s = 0;
          for (double p : a.periods) s += p;
          return s / static_cast<double>(a.periods.size());
        }(),
        a.platform_J > 0 ? fmt::format(", platform {:.4g} subtracted", a.platform_J) : "",
        a.damping_ratio > 0 ? fmt::format(", damping ratio {:.3g}", a.damping_ratio) : "");
  }
  return 0;
}

int RunCg(const po::variables_map& vm) {
  if (!vm.count("photos")) throw UsageError("give the photo file");
  const std::string path = vm["photos"].as<std::vector<std::string>>()[0];
  const CgResult r = ComputeCg(LoadYamlFile(path), path);
  if (vm.count("params")) {
    MergeIntoVehicleFile(vm["params"].as<std::string>(), CgUpdate(r.axis_u, r.u, r.axis_v, r.v));
  }
  if (vm.count("json")) {
    PrintJson({{"photos", path},
               {r.axis_u, r.u},
               {r.axis_v, r.v},
               {"distance", r.distance},
               {"rms_line_distance", r.rms_line_distance},
               {"lines", r.lines}});
    return 0;
  }
  std::cout << fmt::format(
      "CG from {} plumb lines in {}: {} {:+.4f} m, {} {:+.4f} m from the geometric centre ({:.4f} m "
      "away); the lines pass within {:.4f} m RMS of it\n",
      r.lines, path, r.axis_u, r.u, r.axis_v, r.v, r.distance, r.rms_line_distance);
  return 0;
}

int RunStatic(const po::variables_map& vm) {
  if (!vm.count("csv")) throw UsageError("give the thrust-stand CSV");
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  const auto files = vm["csv"].as<std::vector<std::string>>();
  const std::string vpath = vm["params"].as<std::string>();
  const VehicleFile vf = VehicleFile::LoadOrNew(vpath);  // a first section creates the file
  StaticRotor rotor;
  nlohmann::json js = {{"vehicle", vpath}};
  std::string text;
  for (const auto& f : files) {
    const CsvTable t = ReadCsv(f);
    if (IsStepRecord(t)) {
      const StepRecordFit r = FitStepRecord(t, f);
      rotor.tau_f = r.tau_f;
      rotor.tau_f_std = r.tau_f_std;
      js["tau_f"] = {
          {"value", r.tau_f}, {"std", JsonNumber(r.tau_f_std)}, {"fit", r.fit_percent}, {"file", f}};
      text += fmt::format("  tau_f   {:.5g} s +- {:.2g} (first-order step fit of {}, fit {:.1f} %)\n",
                          r.tau_f, r.tau_f_std, r.output, r.fit_percent);
      continue;
    }
    const StandResult r = FitThrustStand(t, f);
    rotor.K_f = r.K_f;
    rotor.r2_thrust_input = r.thrust_vs_input.r2;
    text += fmt::format("  K_f     {:.5g} N per unit input (R^2 {:.4f}, {} points)\n", r.K_f,
                        r.thrust_vs_input.r2, r.samples);
    js["K_f"] = {
        {"value", r.K_f}, {"r2", r.thrust_vs_input.r2}, {"coefficients", r.thrust_vs_input.coefficients}};
    if (r.thrust_vs_omega2) {
      rotor.K_omega = r.K_omega;
      rotor.K_v = r.K_v;
      rotor.r2_thrust_omega2 = r.thrust_vs_omega2->r2;
      rotor.r2_omega_input = r.omega_vs_input->r2;
      text += fmt::format(
          "  K_omega {:.5g} N/(rad/s)^2 (R^2 {:.4f})\n  K_v     {:.5g} rad/s per unit input (R^2 {:.4f})\n",
          r.K_omega, r.thrust_vs_omega2->r2, r.K_v, r.omega_vs_input->r2);
      js["K_omega"] = {{"value", r.K_omega}, {"r2", r.thrust_vs_omega2->r2}};
      js["K_v"] = {{"value", r.K_v},
                   {"r2", r.omega_vs_input->r2},
                   {"quadratic", r.omega_vs_input_quadratic->coefficients}};
    }
    if (r.power_vs_thrust) {
      text += fmt::format("  power   {:.4g} T^2 + {:.4g} T + {:.4g} W (R^2 {:.4f})\n",
                          r.power_vs_thrust->coefficients[0], r.power_vs_thrust->coefficients[1],
                          r.power_vs_thrust->coefficients[2], r.power_vs_thrust->r2);
      js["power_vs_thrust"] = r.power_vs_thrust->coefficients;
    }
    for (const auto& n : r.notes) {
      text += "  note: " + n + "\n";
      js["notes"].push_back(n);
    }
  }
  MergeIntoVehicleFile(vpath, StaticRotorUpdate(rotor, vf.params.rotor));
  if (vm.count("json")) {
    PrintJson(js);
  } else {
    std::cout << "thrust stand (eqs. 3.4, 3.5, 3.19; fits centred and scaled, eq. 3.20) -> " << vpath << "\n"
              << text;
  }
  return 0;
}

// The options every ground-experiment command takes: where to merge the result, and JSON output.
po::options_description GroundOptions() {
  po::options_description d("options");
  d.add_options()("params,p", po::value<std::string>(), "vehicle file to write (merged)")(
      "json", "print one JSON object");
  return d;
}

}  // namespace

Command InertiaCommand() {
  Command c;
  c.name = "inertia";
  c.summary = "moments of inertia from trifilar pendulum periods (eq. 3.18, corrected)";
  c.usage = "crossid inertia RIG.yaml -p VEHICLE [--json]";
  c.examples = {"crossid inertia data/ground/trifilar.yaml -p quad.yaml"};
  c.description =
      "The rig file is described in docs/ground.md. Writes vehicle.inertia and vehicle.inertia.std.";
  c.options = GroundOptions;
  c.run = RunInertia;
  c.positional = "rig";
  c.max_positional = 1;
  return c;
}

Command CgCommand() {
  Command c;
  c.name = "cg";
  c.summary = "the centre of gravity from suspension photos (least-squares plumb-line intersection)";
  c.usage = "crossid cg PHOTOS.yaml [-p VEHICLE] [--json]";
  c.examples = {"crossid cg data/ground/cg_photos.yaml -p quad.yaml"};
  c.description = "The photo file is described in docs/ground.md; with -p, writes vehicle.cg.";
  c.options = GroundOptions;
  c.run = RunCg;
  c.positional = "photos";
  c.max_positional = 1;
  return c;
}

Command StaticCommand() {
  Command c;
  c.name = "static";
  c.summary = "K_f, K_v, K_omega (and tau_f from a step record) from thrust-stand data";
  c.usage = "crossid identify static STAND.csv [STEP.csv] -p VEHICLE [--json]";
  c.examples = {"crossid identify static data/ground/thrust_stand.csv -p quad.yaml"};
  c.description =
      "STAND.csv: a header naming input, thrust (N), optionally rpm or omega, current, voltage; several "
      "sweeps\n"
      "may follow each other. A CSV with a t column is a square-wave record (t, input, thrust or voltage):\n"
      "tau_f from a first-order step-response fit. Writes rotor.static (and rotor.K_v, rotor.K_omega; K_f "
      "and\n"
      "tau_f only where the file has none yet, as the start of the flight identification).";
  c.options = GroundOptions;
  c.run = RunStatic;
  c.positional = "csv";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
