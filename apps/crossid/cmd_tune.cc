// crossid tune -p VEHICLE: the chapter-4 autopilot's gains designed on the identified models
// against stated targets, robust to the models' uncertainty, verified in the flight core, written
// into the vehicle file's control.tuned section (lib/tune, docs/tune.md).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>

#include "cli.h"
#include "common/error.h"
#include "flight/control.h"
#include "flight/simulator.h"
#include "report/tune_report.h"
#include "tune/autopilot_loops.h"
#include "tune/design.h"
#include "tune/verify.h"
#include "tune_output.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

std::vector<AutopilotLoop> LoopsFromOptions(const po::variables_map& vm, GyroMode mode) {
  const std::string loop = vm["loop"].as<std::string>();
  std::vector<AutopilotLoop> attitude =
      mode == GyroMode::kHover
          ? std::vector<AutopilotLoop>{AutopilotLoop::kHeading}
          : std::vector<AutopilotLoop>{AutopilotLoop::kRoll, AutopilotLoop::kPitch, AutopilotLoop::kHeading};
  const std::vector<AutopilotLoop> position{AutopilotLoop::kX, AutopilotLoop::kY};
  std::vector<AutopilotLoop> loops;
  if (loop == "attitude")
    loops = attitude;
  else if (loop == "position")
    loops = position;
  else if (loop == "all") {
    loops = attitude;
    loops.insert(loops.end(), position.begin(), position.end());
  } else {
    throw UsageError("--loop must be attitude, position or all, found " + loop);
  }
  if (vm.count("axis")) {
    const AutopilotLoop a =
        ParseOptionValue("--axis", [&] { return ParseAutopilotLoop(vm["axis"].as<std::string>()); });
    if (std::find(loops.begin(), loops.end(), a) == loops.end())
      throw UsageError(fmt::format("--axis {} is not one of the {} loops{}", AutopilotLoopName(a), loop,
                                   mode == GyroMode::kHover && !IsPositionLoop(a)
                                       ? " in hover mode (the gyro holds roll and pitch)"
                                       : ""));
    loops = {a};
  }
  return loops;
}

TuneTargets TargetsFromOptions(const po::variables_map& vm) {
  TuneTargets t;
  t.phase_margin_deg = RangeOption(vm, "phase-margin", 1, 89, 45);
  t.gain_margin_db = RangeOption(vm, "gain-margin", 0.5, 40, 6);
  t.max_sensitivity_db = RangeOption(vm, "max-sensitivity", 0.5, 20, 6);
  t.crossover_hz = RangeOption(vm, "crossover", 1e-4, 1e4, NAN);
  t.max_overshoot_percent = RangeOption(vm, "max-overshoot", 0, 1000, 25);
  t.max_command_noise = RangeOption(vm, "max-command-noise", 0, 10, 0.1);
  t.min_disturbance_bandwidth_hz = RangeOption(vm, "min-disturbance-bandwidth", 1e-4, 1e4, NAN);
  t.sigma = RangeOption(vm, "sigma", 0, 10, 3);
  t.monte_carlo = static_cast<int>(RangeOption(vm, "monte-carlo", 0, 100000, 200));
  return t;
}

}  // namespace

nlohmann::json GainsJson(const std::vector<std::string>& names, const std::vector<double>& g) {
  nlohmann::json j;
  for (std::size_t i = 0; i < names.size(); ++i) j[names[i]] = JsonNumber(g[i]);
  return j;
}

nlohmann::json FiguresJson(const LoopFigures& f) {
  const LoopMargins& m = f.margins;
  nlohmann::json j{{"crossover_hz", JsonNumber(m.crossover_hz)},
                   {"phase_margin_deg", JsonNumber(m.phase_margin_deg)},
                   {"gain_margin_db", JsonNumber(m.gain_margin_db)},
                   {"gain_margin_hz", JsonNumber(m.f180_hz)},
                   {"lower_gain_margin_db", JsonNumber(m.lower_gain_margin_db)},
                   {"delay_margin_s", JsonNumber(m.delay_margin_s)},
                   {"max_sensitivity_db", JsonNumber(f.max_sensitivity_db)},
                   {"disturbance_bandwidth_hz", JsonNumber(f.disturbance_bandwidth_hz)},
                   {"noise_gain_db", JsonNumber(f.noise_gain_db)},
                   {"command_noise_rms", JsonNumber(f.command_noise_rms)},
                   {"stable", f.stable}};
  if (f.with_time) {
    j["step"] = {{"rise_time_s", JsonNumber(f.step.rise_time_s)},
                 {"overshoot_percent", JsonNumber(f.step.overshoot_percent)},
                 {"settling_time_s", JsonNumber(f.step.settling_time_s)},
                 {"delay_s", JsonNumber(f.step.delay_s)}};
    j["disturbance"] = {{"peak", JsonNumber(f.disturbance_peak)},
                        {"recovery_s", JsonNumber(f.disturbance_recovery_s)}};
  }
  return j;
}

nlohmann::json WorstJson(const WorstFigures& w) {
  return {{"samples", w.samples},
          {"met", w.met},
          {"phase_margin_deg", JsonNumber(w.phase_margin_deg)},
          {"phase_margin_at", w.phase_margin_at},
          {"gain_margin_db", JsonNumber(w.gain_margin_db)},
          {"gain_margin_at", w.gain_margin_at},
          {"max_sensitivity_db", JsonNumber(w.max_sensitivity_db)},
          {"max_sensitivity_at", w.max_sensitivity_at},
          {"overshoot_percent", JsonNumber(w.overshoot_percent)},
          {"crossover_min_hz", JsonNumber(w.crossover_min_hz)},
          {"crossover_max_hz", JsonNumber(w.crossover_max_hz)},
          {"all_stable", w.all_stable}};
}

nlohmann::json OutcomeJson(const TuneOutcome& o) {
  return {{"loop", o.name},
          {"met", o.met},
          {"binding", o.binding},
          {"reasons", o.reasons},
          {"gains_before", GainsJson(o.gain_names, o.before_gains)},
          {"gains", GainsJson(o.gain_names, o.gains)},
          {"before", FiguresJson(o.before)},
          {"after", FiguresJson(o.after)},
          {"worst_after", WorstJson(o.after_worst)},
          {"monte_carlo", WorstJson(o.monte_carlo)}};
}

std::string Fig(double v, const char* fmt_spec) {
  return std::isfinite(v) ? fmt::format(fmt::runtime(fmt_spec), v) : std::string("-");
}

std::string FiguresLine(const LoopFigures& f) {
  const LoopMargins& m = f.margins;
  std::string s =
      fmt::format("crossover {} Hz, phase margin {} deg, gain margin {} dB, sensitivity peak {} dB",
                  Fig(m.crossover_hz, "{:.3g}"), Fig(m.phase_margin_deg, "{:.1f}"),
                  Fig(m.gain_margin_db, "{:.1f}"), Fig(f.max_sensitivity_db, "{:.1f}"));
  if (!f.stable) return s + " (unstable)";
  s += fmt::format(", disturbance bandwidth {} Hz, command noise {} rms",
                   Fig(f.disturbance_bandwidth_hz, "{:.3g}"), Fig(f.command_noise_rms, "{:.2g}"));
  if (f.with_time)
    s += fmt::format("; step: rise {} s, overshoot {} %, settling {} s; disturbance peak {}",
                     Fig(f.step.rise_time_s, "{:.3g}"), Fig(f.step.overshoot_percent, "{:.1f}"),
                     Fig(f.step.settling_time_s, "{:.3g}"), Fig(f.disturbance_peak, "{:.3g}"));
  return s;
}

std::string GainsText(const std::vector<std::string>& names, const std::vector<double>& g) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i)
    s += fmt::format("{}{} {:.4g}", i ? ", " : "", names[i], g[i]);
  return s;
}

namespace {

struct LoopRun {
  AutopilotLoop loop;
  TuneProblem problem;  ///< as designed: a position loop around the attitude gains tuned before it
  TuneOutcome outcome;
  std::optional<FlightCheck> check;
};

int RunTune(const po::variables_map& vm) {
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  if (vm.count("export")) return RunTuneExport(vm);
  if (vm.count("output")) throw UsageError("-o FILE goes with --export");
  if (vm["loop"].as<std::string>() == "rate") return RunTuneFirmware(vm, TargetsFromOptions(vm));
  for (const char* only : {"process", "like", "setpoint", "rate-noise"})
    if (vm.count(only)) throw UsageError(fmt::format("--{} goes with --loop rate", only));
  const std::string mode_name = vm["gyro-mode"].as<std::string>();
  if (mode_name != "hover" && mode_name != "cruise") throw UsageError("--gyro-mode must be hover or cruise");
  const GyroMode mode = mode_name == "hover" ? GyroMode::kHover : GyroMode::kCruise;
  const std::vector<AutopilotLoop> loops = LoopsFromOptions(vm, mode);
  const TuneTargets targets = TargetsFromOptions(vm);
  AutopilotTuneOptions ao;
  ao.mode = mode;
  ao.rate_hz = RangeOption(vm, "rate", 1, 2000, 50);
  ao.extra_delay_s = RangeOption(vm, "extra-delay", 0, 1, 0);
  const std::string plant_name = vm["verify-plant"].as<std::string>();
  if (plant_name != "gyro" && plant_name != "full") throw UsageError("--verify-plant must be gyro or full");
  const std::uint64_t seed = vm["seed"].as<std::uint64_t>();
  const bool verify = !vm.count("no-verify");
  const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());

  ControlGains gains = GainsFromVehicle(v.params, true);
  const ControlGains before = gains;
  std::vector<LoopRun> runs;
  bool all_met = true, all_agree = true;
  for (AutopilotLoop loop : loops) {
    // Cascaded loops inner first: a position loop closes around the attitude gains tuned above.
    const TuneProblem pr = AutopilotTuneProblem(v, loop, gains, ao);
    if (std::all_of(pr.plant_std.begin(), pr.plant_std.end(), [](double s) { return s == 0; }))
      Warn("tune", fmt::format("{}: the {} loop's model has no standard deviations: designed at the estimate "
                               "alone (identify writes them)",
                               v.path, AutopilotLoopName(loop)));
    LoopRun run{loop, pr, Tune(pr, targets, seed), std::nullopt};
    if (StderrIsTerminal())
      std::cerr << fmt::format("crossid tune: {} loop designed ({} solves)\n", AutopilotLoopName(loop),
                               run.outcome.solves);
    if (run.outcome.met) {
      const auto& g = run.outcome.gains;
      SetLoopGains(&gains, loop, {g[0], g[1], g[2]});
    } else {
      all_met = false;
    }
    runs.push_back(std::move(run));
  }
  if (verify) {
    FlightCheckOptions fo;
    fo.mode = mode;
    fo.plant = plant_name == "full" ? PlantKind::kFull : PlantKind::kGyro;
    fo.rate_hz = ao.rate_hz;
    fo.seed = seed;
    for (LoopRun& r : runs) {
      if (!r.outcome.met) continue;
      r.check = CheckInFlightCore(v, gains, r.loop, r.outcome.after, fo);
      if (!r.check->agree) all_agree = false;
    }
  }
  // Position hold in wind, before and after, in the same scenario and seed.
  std::optional<HoldScore> hold_before, hold_after;
  const bool any_position =
      std::any_of(loops.begin(), loops.end(), [](AutopilotLoop l) { return IsPositionLoop(l); });
  if (verify && any_position) {
    const PlantKind pk = plant_name == "full" ? PlantKind::kFull : PlantKind::kGyro;
    hold_before = FlyPositionHold(v, before, mode, pk, seed);
    hold_after = FlyPositionHold(v, gains, mode, pk, seed);
  }
  const bool write = all_met && all_agree && !vm.count("dry-run");
  if (write) {
    YAML::Node tuned;
    for (const LoopRun& r : runs) {
      const PidGains f = FileUnits(r.loop, LoopGainsOf(gains, r.loop));
      YAML::Node g = FlowMap();
      g["kp"] = NumberNode(f.kp);
      g["kd"] = NumberNode(f.kd);
      g["ki"] = NumberNode(f.ki);
      tuned[AutopilotLoopName(r.loop)] = g;
    }
    YAML::Node update;
    update["control"]["tuned"] = tuned;
    std::vector<std::string> replace;
    for (const LoopRun& r : runs)
      replace.push_back(std::string("control.tuned.") + AutopilotLoopName(r.loop));
    MergeIntoVehicleFile(v.path, update, replace);
  }
  if (vm.count("report")) {
    std::string msg;
    std::vector<TuneReportLoop> rl;
    for (const LoopRun& r : runs) rl.push_back({r.outcome, r.problem, r.check});
    if (!WriteTuneReport(vm["report"].as<std::string>(), v.path, rl, targets, hold_before, hold_after, &msg))
      Warn("tune", msg);
  }

  if (vm.count("json")) {
    nlohmann::json j;
    j["vehicle"] = v.path;
    j["gyro_mode"] = mode_name;
    j["targets"] = {{"phase_margin_deg", targets.phase_margin_deg},
                    {"gain_margin_db", targets.gain_margin_db},
                    {"max_sensitivity_db", targets.max_sensitivity_db},
                    {"crossover_hz", JsonNumber(targets.crossover_hz)},
                    {"max_overshoot_percent", JsonNumber(targets.max_overshoot_percent)},
                    {"max_command_noise", targets.max_command_noise},
                    {"min_disturbance_bandwidth_hz", JsonNumber(targets.min_disturbance_bandwidth_hz)},
                    {"sigma", targets.sigma},
                    {"extra_delay_s", ao.extra_delay_s}};
    for (const LoopRun& r : runs) {
      const TuneOutcome& o = r.outcome;
      nlohmann::json l = OutcomeJson(o);
      l["worst_before"] = WorstJson(o.before_worst);
      l["corners"] = o.corner_names.size() - 1;
      l["solves"] = o.solves;
      const PidGains fu = FileUnits(r.loop, {o.gains[0], o.gains[1], o.gains[2]});
      l["gains_file_units"] = {{"kp", fu.kp}, {"kd", fu.kd}, {"ki", fu.ki}};
      if (r.check) {
        l["verification"] = {
            {"scenario", r.check->scenario},
            {"agree", r.check->agree},
            {"why", r.check->why},
            {"measured",
             {{"crossover_hz", JsonNumber(r.check->measured.crossover_hz)},
              {"crossover_error_hz", JsonNumber(r.check->measured.crossover_error_hz)},
              {"phase_margin_deg", JsonNumber(r.check->measured.phase_margin_deg)},
              {"phase_margin_error_deg", JsonNumber(r.check->measured.phase_margin_error_deg)},
              {"gain_margin_db", JsonNumber(r.check->measured.gain_margin_db)},
              {"gain_margin_error_db", JsonNumber(r.check->measured.gain_margin_error_db)}}}};
      }
      j["loops"].push_back(l);
    }
    if (hold_before)
      j["position_hold"] = {{"before",
                             {{"max_m", hold_before->max_m},
                              {"rms_m", hold_before->rms_m},
                              {"saturated", hold_before->saturated}}},
                            {"after",
                             {{"max_m", hold_after->max_m},
                              {"rms_m", hold_after->rms_m},
                              {"saturated", hold_after->saturated}}}};
    j["written"] = write;
    PrintJson(j);
  } else {
    for (const LoopRun& r : runs) {
      const TuneOutcome& o = r.outcome;
      std::cout << fmt::format("{} loop ({} mode, {:g} Hz): {}\n", o.name, mode_name, ao.rate_hz,
                               o.met ? "targets met" : "TARGETS NOT MET");
      std::cout << fmt::format("  gains   before: {}\n          after:  {}\n",
                               GainsText(o.gain_names, o.before_gains), GainsText(o.gain_names, o.gains));
      std::cout << "  before: " << FiguresLine(o.before) << "\n";
      std::cout << "  after:  " << FiguresLine(o.after) << "\n";
      std::cout << fmt::format(
          "  over the uncertainty ({} corners at {:g} sd): phase margin >= {} deg ({}), gain margin >= {} "
          "dB, "
          "sensitivity peak <= {} dB; {} of {} meet the targets\n",
          o.corner_names.size() - 1, targets.sigma, Fig(o.after_worst.phase_margin_deg, "{:.1f}"),
          o.after_worst.phase_margin_at, Fig(o.after_worst.gain_margin_db, "{:.1f}"),
          Fig(o.after_worst.max_sensitivity_db, "{:.1f}"), o.after_worst.met, o.after_worst.samples);
      if (o.monte_carlo.samples)
        std::cout << fmt::format(
            "  Monte Carlo: {} of {} draws meet the targets (phase margin >= {} deg, gain "
            "margin >= {} dB)\n",
            o.monte_carlo.met, o.monte_carlo.samples, Fig(o.monte_carlo.phase_margin_deg, "{:.1f}"),
            Fig(o.monte_carlo.gain_margin_db, "{:.1f}"));
      std::cout << "  binds: " << o.binding << "\n";
      for (const auto& why : o.reasons) std::cout << "  not met: " << why << "\n";
      if (r.check) {
        const LoopMargins& m = r.check->measured;
        std::cout << fmt::format(
            "  flown ({}): crossover {} +- {} Hz, phase margin {} +- {} deg, gain margin {} dB: {}\n",
            r.check->scenario, Fig(m.crossover_hz, "{:.3g}"), Fig(m.crossover_error_hz, "{:.2g}"),
            Fig(m.phase_margin_deg, "{:.1f}"), Fig(m.phase_margin_error_deg, "{:.1f}"),
            Fig(m.gain_margin_db, "{:.1f}"),
            r.check->agree ? "agrees with the prediction" : "DISAGREES: " + r.check->why);
      }
    }
    if (hold_before)
      std::cout << fmt::format(
          "position hold in wind (1.5 m/s, seed {}): max {:.2f} m, rms {:.2f} m before; max {:.2f} m, rms "
          "{:.2f} m "
          "after (a roll or pitch PID at its limit {:.0f} % of the time before, {:.0f} % after)\n",
          seed, hold_before->max_m, hold_before->rms_m, hold_after->max_m, hold_after->rms_m,
          100 * hold_before->saturated, 100 * hold_after->saturated);
    if (write)
      std::cout << fmt::format("wrote control.tuned ({}) into {}\n",
                               runs.size() == 1 ? AutopilotLoopName(runs[0].loop) : "every loop above",
                               v.path);
  }
  if (!all_met)
    throw VerdictError(v.path, "the targets cannot be met (see above): the vehicle file is unchanged");
  if (!all_agree)
    throw VerdictError(
        v.path,
        "the flight core's measured margins disagree with the design's: the vehicle file is unchanged");
  return 0;
}

}  // namespace

Command TuneCommand() {
  Command c;
  c.name = "tune";
  c.summary =
      "design the autopilot's gains on the identified models, robust to their uncertainty, verified in the "
      "flight core";
  c.usage =
      "crossid tune -p VEHICLE [--loop attitude|position|all] [--axis roll|pitch|heading|x|y] [--gyro-mode "
      "cruise|hover]\n"
      "             [--phase-margin DEG] [--gain-margin DB] [--max-sensitivity DB] [--crossover HZ]\n"
      "             [--max-overshoot PCT] [--max-command-noise F] [--min-disturbance-bandwidth HZ] [--sigma "
      "K] [--extra-delay S]\n"
      "             [--no-verify] [--verify-plant gyro|full] [--dry-run] [--json] [--report DIR]\n"
      "       crossid tune -p VEHICLE --loop rate --process NAME --like LOG [--setpoint CH] [--rate-noise R] "
      "[targets]\n"
      "       crossid tune -p VEHICLE --export betaflight|ardupilot|px4 -o FILE";
  c.examples = {"crossid tune -p quad.yaml --dry-run",
                "crossid tune -p quad.yaml --loop all --report tune-report",
                "crossid tune -p quad.yaml --loop rate --process roll --like flight3.log",
                "crossid tune -p quad.yaml --export betaflight -o roll.txt"};
  c.description =
      "Designs the PID gains of chapter 4's loops (roll, pitch, heading: 4.21-4.23; position x, y: 4.28, "
      "4.29, around\n"
      "the attitude loops tuned first) on the vehicle file's identified models: the highest crossover (or "
      "--crossover)\n"
      "at which the phase margin, gain margin and sensitivity peak (and --max-overshoot, "
      "--max-command-noise) hold on every\n"
      "corner of the models' uncertainty (estimate +- --sigma standard deviations, --extra-delay added), by "
      "Ceres on\n"
      "the targets' hinges; checked on Monte Carlo draws; the binding target named. Then flown in the flight "
      "core\n"
      "(the loop's sweep, its margins measured as crossid margins measures a flight) and, for position "
      "loops, a hold\n"
      "in wind before and after. Writes control.tuned.<loop> only when every target is met and every flight "
      "agrees\n"
      "(exit 3 otherwise, the file unchanged). --dry-run writes nothing.\n"
      "--loop rate: a firmware's rate PID (ArduPilot's AC_PID, Betaflight 4.2's, PX4's, as LOG's parameters "
      "set it)\n"
      "around process.NAME, the same targets; the parameters for the firmware read back through its "
      "controller;\n"
      "written to control.firmware. --export writes them as the firmware loads them. docs/tune.md.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("params,p", po::value<std::string>(), "vehicle file")(
        "loop", po::value<std::string>()->default_value("attitude"),
        "attitude, position or all (the autopilot's); rate (a firmware's rate PID: --process, --like)")(
        "process", po::value<std::string>(), "--loop rate: the plant, process.NAME of the vehicle file")(
        "like", po::value<std::string>(), "--loop rate: the log whose firmware controller the loop flies")(
        "setpoint", po::value<std::string>(),
        "--loop rate: the loop's reference (an attitude target ref_phi, ...: with the attitude P in front)")(
        "rate-noise", po::value<double>(),
        "--loop rate: the gyro's white noise, rad/s rms (default: measured on the log's rate)")(
        "export", po::value<std::string>(),
        "write the vehicle file's firmware tune: betaflight, ardupilot or px4")(
        "output,o", po::value<std::string>(), "with --export: the file")(
        "axis", po::value<std::string>(), "one loop: roll, pitch, heading, x or y")(
        "gyro-mode", po::value<std::string>()->default_value("cruise"), "cruise or hover")(
        "rate", po::value<double>(), "the autopilot's loop rate, Hz (default 50)")(
        "phase-margin", po::value<double>(), "deg (default 45)")(
        "gain-margin", po::value<double>(), "dB (default 6)")("max-sensitivity", po::value<double>(),
                                                              "the sensitivity peak's bound, dB (default 6)")(
        "crossover", po::value<double>(), "Hz: this crossover (default: the highest the targets allow)")(
        "max-overshoot", po::value<double>(), "percent, of the reference step on every corner (default 25)")(
        "min-disturbance-bandwidth", po::value<double>(),
        "Hz: the sensitivity through -3 dB at or above this (the disturbance-rejection bandwidth), on every "
        "corner")(
        "max-command-noise", po::value<double>(),
        "the command's rms from the sensors' noise, a fraction of the output limit (default 0.1; 0: none)")(
        "sigma", po::value<double>(), "the uncertainty box, standard deviations (default 3)")(
        "extra-delay", po::value<double>(),
        "s, an unmodelled delay the design must also hold on (default 0)")(
        "monte-carlo", po::value<double>(), "draws for the check after the design (default 200)")(
        "seed", po::value<std::uint64_t>()->default_value(1),
        "seed of the Monte Carlo draws and the flights")("no-verify",
                                                         "do not fly the tune in the flight core")(
        "verify-plant", po::value<std::string>()->default_value("gyro"),
        "the flight core's plant: gyro or full")("dry-run", "design and verify, write nothing")(
        "json", "print the result as JSON")("report", po::value<std::string>(),
                                            "write an HTML report (Bode and step figures) into DIR");
    return d;
  };
  c.run = RunTune;
  return c;
}

}  // namespace crossid::cli
