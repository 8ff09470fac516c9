// crossid tune --loop rate: a firmware's rate PID (ArduPilot, Betaflight 4.2, PX4) designed on an
// identified process model through the firmware's own controller, read back through that controller
// from the file written for it; and crossid tune --export: that file (lib/tune/firmware_loops.h,
// docs/tune.md).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "dataset/timing.h"
#include "fit/closed_loop_log.h"
#include "report/tune_report.h"
#include "tune/autopilot_loops.h"
#include "tune/firmware_loops.h"
#include "tune/verify.h"
#include "tune_output.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

const char* const kAxisWord[3] = {"roll", "pitch", "yaw"};

// The largest relative difference of two controllers' feedback responses over the loop's band.
double ControllerDifference(const LinearLoopController& a, const LinearLoopController& b) {
  double worst = 0;
  for (int i = 0; i < 200; ++i) {
    const double f = 0.05 * std::pow(0.49 / a.h / 0.05, i / 199.0), w = 2 * std::numbers::pi * f;
    const std::complex<double> x = a.FromOutput(w), y = b.FromOutput(w);
    worst = std::max(worst, std::abs(x - y) / std::max(std::abs(y), 1e-300));
  }
  return worst;
}

}  // namespace

int RunTuneFirmware(const po::variables_map& vm, const TuneTargets& targets) {
  if (!vm.count("process") || !vm.count("like"))
    throw UsageError(
        "--loop rate tunes a firmware's rate PID: give the plant (--process NAME, process.NAME of the "
        "vehicle "
        "file) and the log whose controller it flies (--like LOG)");
  for (const char* only : {"axis", "gyro-mode", "rate", "extra-delay", "verify-plant"})
    if (vm.count(only) && !vm[only].defaulted())
      throw UsageError(fmt::format("--{} is for the autopilot's loops", only));
  const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
  std::string name = vm["process"].as<std::string>();
  if (name.rfind("process.", 0) == 0) name = name.substr(8);
  const auto it = v.params.processes.find(name);
  if (it == v.params.processes.end())
    throw Error(v.path,
                fmt::format("has no process.{} (identify process ... --name {} writes it)", name, name));
  const ProcessSectionModel& psm = it->second;
  const int axis = ProcessAxis(psm.input, psm.output);
  if (axis < 0)
    throw Error(v.path,
                fmt::format("process.{}: the axis of {} -> {} is not known (a firmware's rate loop is "
                            "ctl_roll -> p, ...)",
                            name, psm.input, psm.output));
  const std::string like = vm["like"].as<std::string>();
  LogReadResult read = LoadLog("tune", like, false);
  const Dataset& log = read.data;
  const TimingReport timing = AnalyseTiming(log);
  if (!(timing.nominal_rate_hz > 0)) throw Error(like, "has no sample rate");
  const std::string setpoint = vm.count("setpoint") ? vm["setpoint"].as<std::string>() : "";
  const FirmwareRateLoop loop =
      FirmwareRateLoopOf(log, axis, 1 / timing.nominal_rate_hz, IsAttitudeTarget(setpoint));
  double noise = OptionOr(vm, "rate-noise", NAN);
  if (std::isfinite(noise)) {
    RequireWithin("rate-noise", noise, 0, 100, " rad/s");
  } else {
    if (!log.Has(psm.output))
      throw Error(like, fmt::format("has no channel {} (process.{}'s output)", psm.output, name));
    noise = WhiteNoiseLevel(log.Get(psm.output));
  }
  const std::vector<double> plant_std = SectionStd(v.root, "process." + name, ParameterNames(psm.model));
  const TuneProblem pr = FirmwareTuneProblem(loop, psm.model, plant_std, noise, kAxisWord[axis]);
  if (std::all_of(plant_std.begin(), plant_std.end(), [](double s) { return s == 0; }))
    Warn("tune", fmt::format("{}: process.{} has no standard deviations: designed at the estimate alone",
                             v.path, name));
  const std::uint64_t seed = vm["seed"].as<std::uint64_t>();
  const TuneOutcome o = Tune(pr, targets, seed);

  // The firmware's file, read back through its own controller: the designed loop to its rounding.
  const std::vector<double> pid(o.gains.begin(), o.gains.begin() + 3);
  const FirmwareParameters exported = loop.Export(pid);
  const std::string text = FirmwareFile(loop.firmware, exported, "crossid tune");
  const LinearLoopController back = loop.ReadBack(ParseFirmwareFile(loop.firmware, text, "the export"));
  const double difference = ControllerDifference(back, loop.Controller(pid));
  // Betaflight's integers: the rounded gains on every corner.
  std::vector<double> rounded = o.gains;
  bool rounded_met = true;
  std::string rounded_why;
  if (loop.firmware == Firmware::kBetaflight) {
    for (int i = 0; i < 3; ++i) rounded[i] = std::lround(std::max(0.0, o.gains[i]));
    for (const LoopSample& s : UncertaintySamples(pr, targets.sigma)) {
      TuneTargets t = targets;
      t.command_noise_limit = t.max_command_noise * pr.output_limit;
      if (!MeetsTargets(FiguresOf(s, rounded, true), t, &rounded_why)) {
        rounded_met = false;
        rounded_why = s.name() + ": " + rounded_why;
        break;
      }
    }
  }
  const bool round_trip = difference < (loop.firmware == Firmware::kBetaflight ? 1e-6 : 1e-5);
  // Before the tune: the loop the log flies, predicted and (a SystemID sweep of the axis's mixer) measured.
  std::optional<LoopMargins> measured;
  const std::string plant_input = fmt::format("ctl_{}", kAxisWord[axis]);
  if (MixerSweepOf(log.metadata(), axis) && log.Has(plant_input) && log.Has("sid_targ")) {
    const auto& vin = log.Get(plant_input);
    const auto& d = log.Get("sid_targ");
    std::vector<double> u(vin.size()), vv(vin.size());
    bool finite = true;
    for (std::size_t k = 0; k < vin.size(); ++k) {
      u[k] = vin[k] - d[k];
      vv[k] = vin[k];
      finite = finite && std::isfinite(u[k]) && std::isfinite(vv[k]);
    }
    if (finite) {
      measured = BrokenLoopMargins(
          MeasureLoopAtPlantInput(u, vv, timing.nominal_rate_hz, 0.4 * timing.nominal_rate_hz), 0.6);
    }
  }
  const bool met = o.met && rounded_met && round_trip;
  const bool write = met && !vm.count("dry-run");
  if (write) {
    YAML::Node section;
    section["type"] = FirmwareName(loop.firmware);
    section["source"] = like;
    YAML::Node p = FlowMap();
    for (const auto& [n, val] : exported) p[n] = NumberNode(val);
    section[kAxisWord[axis]] = p;
    YAML::Node update;
    update["control"]["firmware"] = section;
    // Another firmware's tune is replaced whole; the same firmware's other axes are kept.
    std::vector<std::string> replace{std::string("control.firmware.") + kAxisWord[axis]};
    const YAML::Node old =
        v.root["control"] && v.root["control"]["firmware"] ? v.root["control"]["firmware"] : YAML::Node();
    if (old && old["type"] && old["type"].as<std::string>("") != FirmwareName(loop.firmware))
      replace = {"control.firmware"};
    MergeIntoVehicleFile(v.path, update, replace);
  }
  if (vm.count("report")) {
    std::string msg;
    if (!WriteTuneReport(vm["report"].as<std::string>(), v.path, {{o, pr, std::nullopt}}, targets,
                         std::nullopt, std::nullopt, &msg))
      Warn("tune", msg);
  }
  if (vm.count("json")) {
    nlohmann::json j{{"vehicle", v.path},
                     {"firmware", FirmwareName(loop.firmware)},
                     {"controller", loop.description},
                     {"log", like},
                     {"rate_noise", noise},
                     {"written", write}};
    nlohmann::json l = OutcomeJson(o);
    l["met"] = met;  // the design's, the firmware's integers and the round trip together
    l["export"] = nlohmann::json::object();
    l["round_trip_difference"] = difference;
    for (const auto& [n, val] : exported) l["export"][n] = val;
    if (measured)
      l["measured_before"] = {{"crossover_hz", JsonNumber(measured->crossover_hz)},
                              {"phase_margin_deg", JsonNumber(measured->phase_margin_deg)},
                              {"phase_margin_error_deg", JsonNumber(measured->phase_margin_error_deg)},
                              {"gain_margin_db", JsonNumber(measured->gain_margin_db)}};
    if (!rounded_met) l["reasons"].push_back("the firmware's integers: " + rounded_why);
    j["loops"] = nlohmann::json::array({l});
    PrintJson(j);
  } else {
    std::cout << fmt::format("{} rate loop ({}, process.{}): {}\n  {}\n", kAxisWord[axis],
                             FirmwareName(loop.firmware), name, met ? "targets met" : "TARGETS NOT MET",
                             loop.description);
    std::cout << fmt::format("  gains   before: {}\n          after:  {}\n",
                             GainsText(o.gain_names, o.before_gains), GainsText(o.gain_names, o.gains));
    std::cout << "  before: " << FiguresLine(o.before) << "\n";
    if (measured)
      std::cout << fmt::format(
          "          measured on {} (its SystemID sweep): crossover {} Hz, phase margin {} +- {} deg\n", like,
          Fig(measured->crossover_hz, "{:.3g}"), Fig(measured->phase_margin_deg, "{:.1f}"),
          Fig(measured->phase_margin_error_deg, "{:.1f}"));
    std::cout << "  after:  " << FiguresLine(o.after) << "\n";
    std::cout << fmt::format(
        "  over the uncertainty ({} corners at {:g} sd): {} of {} meet the targets; Monte Carlo {} of {}\n",
        o.corner_names.size() - 1, targets.sigma, o.after_worst.met, o.after_worst.samples, o.monte_carlo.met,
        o.monte_carlo.samples);
    std::cout << "  binds: " << o.binding << "\n";
    for (const auto& why : o.reasons) std::cout << "  not met: " << why << "\n";
    if (!rounded_met) std::cout << "  not met with the firmware's integers: " << rounded_why << "\n";
    std::cout << fmt::format("  for the firmware ({}), read back through its controller: {}\n",
                             FirmwareName(loop.firmware),
                             round_trip ? fmt::format("the designed loop (to {:.1g})", difference)
                                        : fmt::format("DIFFERS by {:.2g}", difference));
    for (const auto& [n, val] : exported)
      std::cout << fmt::format("    {} = {}\n", n, fmt::format("{}", static_cast<float>(val)));
    if (write)
      std::cout << fmt::format("wrote control.firmware.{} into {} (crossid tune -p {} --export {} -o FILE)\n",
                               kAxisWord[axis], v.path, v.path, FirmwareName(loop.firmware));
  }
  if (!round_trip)
    throw Error(
        v.path,
        fmt::format(
            "the exported parameters read back through {}'s controller differ from the design by {:.2g}",
            FirmwareName(loop.firmware), difference));
  if (!met)
    throw VerdictError(v.path, "the targets cannot be met (see above): the vehicle file is unchanged");
  return 0;
}

int RunTuneExport(const po::variables_map& vm) {
  if (!vm.count("output")) throw UsageError("give the file to write with -o FILE");
  const Firmware f =
      ParseOptionValue("--export", [&] { return ParseFirmware(vm["export"].as<std::string>()); });
  const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
  const YAML::Node c = v.root["control"] ? v.root["control"]["firmware"] : YAML::Node();
  if (!c || !c.IsMap())
    throw Error(
        v.path,
        "has no control.firmware: tune a firmware's rate loop first (crossid tune -p VEHICLE --loop rate "
        "--process NAME --like LOG)");
  const std::string type = c["type"] && c["type"].IsScalar() ? c["type"].as<std::string>() : "";
  if (type != FirmwareName(f))
    throw Error(v.path, fmt::format("control.firmware is a tune for {}, not {}",
                                    type.empty() ? "no firmware" : type, FirmwareName(f)));
  FirmwareParameters p;
  for (const char* axis : kAxisWord) {
    const YAML::Node a = c[axis];
    if (!a) continue;
    if (!a.IsMap()) throw Error(v.path, fmt::format("control.firmware.{} must be a map of parameters", axis));
    for (const auto& kv : a) {
      const std::string n = kv.first.as<std::string>();
      double x = 0;
      if (!kv.second.IsScalar() || !YAML::convert<double>::decode(kv.second, x) || !std::isfinite(x))
        throw Error(v.path, fmt::format("control.firmware.{}.{} must be a number", axis, n));
      // A global setting (Betaflight's D-term lowpasses) an axis repeats: written once, its last value.
      const auto same = std::find_if(p.begin(), p.end(), [&](const auto& e) { return e.first == n; });
      if (same != p.end())
        same->second = x;
      else
        p.push_back({n, x});
    }
  }
  if (p.empty()) throw Error(v.path, "control.firmware holds no axis");
  const std::string source = c["source"] && c["source"].IsScalar() ? c["source"].as<std::string>() : "?";
  const std::string out = vm["output"].as<std::string>();
  const std::string comment = fmt::format(
      "crossid tune of {} (the controller of {}): {}", v.path, source,
      f == Firmware::kBetaflight  ? "paste into the Betaflight CLI, then save"
      : f == Firmware::kArduPilot ? "load with Mission Planner's or MAVProxy's param load"
                                  : "load with QGroundControl's Parameters > Tools > Load from file");
  WriteFileAtomically(out, FirmwareFile(f, p, comment));
  if (!vm.count("json"))
    std::cout << fmt::format("wrote {} parameters for {} into {}\n", p.size(), FirmwareName(f), out);
  else
    PrintJson({{"firmware", FirmwareName(f)}, {"output", out}, {"parameters", p.size()}});
  return 0;
}

}  // namespace crossid::cli
