// crossid identify process ... --closed-loop: the plant fitted through the log's own controller, from
// the loop's setpoint and the injection (fit/closed_loop.h, docs/closed-loop.md).
#include <fmt/format.h>

#include <iostream>
#include <string_view>

#include "common/error.h"
#include "common/numbers.h"
#include "controller/ardupilot_rate.h"
#include "controller/thesis_autopilot.h"
#include "fit/closed_loop.h"
#include "fit/closed_loop_log.h"
#include "flight/control.h"
#include "frequency/margins.h"
#include "identify_fit.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

// One attitude loop of chapter 4's autopilot, as the flight core flies it (flight/control.h).
struct ThesisLoopGains {
  PidGains si;        ///< SI: normalised input per rad, per rad/s, per rad s
  double sign = 1;    ///< the gyro gain's sign the autopilot multiplies by (Autopilot::Update)
  std::string label;  ///< "chapter 4 autopilot roll PID (eq. 4.22, tuned): kp ... ; sign of gyro.cruise..."
};

ThesisLoopGains ThesisGainsOf(const po::variables_map& vm, const std::string& vpath, int axis,
                              GyroMode mode) {
  const std::string which = vm.count("gains") ? vm["gains"].as<std::string>() : "tuned";
  if (which != "tuned" && which != "thesis")
    throw UsageError("--gains must be tuned or thesis, found " + which);
  const VehicleFile vf = VehicleFile::Load(vpath);
  const Vehicle& v = vf.params;
  const ControlGains g = GainsFromVehicle(v, which == "tuned");
  static const char* const kLoop[] = {"roll", "pitch", "heading"};
  static const char* const kEq[] = {"4.22", "4.23", "4.21"};
  static const char* const kSection[] = {"gyro.cruise.roll_rate", "gyro.cruise.pitch_rate",
                                         "gyro.cruise.yaw_rate"};
  const std::optional<FirstOrderRate<>>* rate[] = {&v.gyro_cruise.roll_rate, &v.gyro_cruise.pitch_rate,
                                                   &v.gyro_cruise.yaw_rate};
  const bool hover = mode == GyroMode::kHover;
  const std::optional<FirstOrderRate<>>& model = hover ? v.gyro_hover.yaw_rate : *rate[axis];
  const std::string section = hover ? "gyro.hover.yaw_rate" : kSection[axis];
  if (!model)
    throw Error(vpath,
                fmt::format("has no {}: the autopilot multiplies by its gain's sign (flight/control.h); "
                            "identify it open-loop first",
                            section));
  ThesisLoopGains t;
  t.si = axis == 0 ? g.roll : axis == 1 ? g.pitch : g.heading;
  t.sign = model->K < 0 ? -1 : 1;
  t.label = fmt::format(
      "chapter 4 autopilot {} PID (eq. {}, {} gains): kp {:.4g} ki {:.4g} kd {:.4g} per rad, "
      "times the sign of {}'s K ({:+g})",
      kLoop[axis], kEq[axis], which, t.si.kp, t.si.ki, t.si.kd, section, t.sign);
  return t;
}

// The first-order process model (K, Tp1, Td) as the gyro's rate model (K, tau, delay).
FitResult AsGyroRate(const FitResult& f) {
  FitResult r = f;
  const auto as = [](const ProcessModel& m) {
    const auto& p = std::get<ProcessP1<>>(m);
    return FirstOrderRate<>{p.K, p.Tp1, p.Td};
  };
  r.model = as(f.model);
  r.model_std = as(f.model_std);
  r.model_std_white = as(f.model_std_white);
  for (ParameterEstimate& p : r.parameters) {
    if (p.name == "Tp1") p.name = "tau";
    if (p.name == "Td") p.name = "delay";
  }
  return r;
}

}  // namespace

int RunClosedLoopFit(const po::variables_map& vm, const FitJob& job, const std::vector<std::string>& logs,
                     const ExperimentOptions& eo, const FitOptions& fo, const std::string& vpath) {
  const std::string cmd = "identify process";
  if (eo.lowpass_hz > 0)
    throw UsageError(
        "--lowpass does not go with --closed-loop: the controller acts on the signals as logged");
  if (!eo.trims.empty()) throw UsageError("--detrend trim does not go with --closed-loop");
  if (job.structure.kind == ProcessKind(ProcessStructure::kP0))
    throw UsageError(
        "--closed-loop takes a structure with a lag or an integrator (P1D, P2D, P0DI, ...): a gain alone "
        "closes an algebraic loop with the controller");
  // A gyro rate model (cruise roll, pitch, yaw; hover yaw) through chapter 4's autopilot: a first-order
  // process model fitted through the vehicle file's attitude PID, written as the gyro section.
  const bool gyro = job.spec.gyro_mode.has_value();
  if (!gyro && vm.count("gains")) throw UsageError("--gains goes with identify gyro --closed-loop");
  ModelStructure structure = job.structure;
  if (gyro) {
    if (job.spec.kind != ModelKind::kFirstOrder)
      throw UsageError(
          "--closed-loop: in hover the gyro holds roll and pitch and the autopilot closes no loop around "
          "them "
          "(it applies the references through their static gain); the rate models (cruise roll, pitch, yaw; "
          "hover yaw) are fitted through its attitude PIDs");
    structure.kind = ProcessKind(ProcessStructure::kP1);
  }
  const int axis = ProcessAxis(job.spec.input, job.spec.output);
  if (axis < 0)
    throw UsageError(
        fmt::format("--closed-loop: the axis of {} -> {} is not known (the mixer's ctl_roll, "
                    "ctl_pitch or ctl_yaw, or the body rate p, q, r)",
                    job.spec.input, job.spec.output));
  const std::optional<std::string> setpoint_option =
      vm.count("setpoint") ? std::optional<std::string>(vm["setpoint"].as<std::string>()) : std::nullopt;
  const std::optional<std::string> injection_option =
      vm.count("injection") ? std::optional<std::string>(vm["injection"].as<std::string>()) : std::nullopt;
  for (const auto& ch : {setpoint_option, injection_option}) {
    if (ch && (*ch == job.spec.input || *ch == job.spec.output))
      throw UsageError(fmt::format(
          "--setpoint and --injection must be other channels than --input and --output ({})", *ch));
  }
  std::vector<ClosedLoopExperiment> ex;
  ClosedLoopSignals signals;
  std::vector<LinearLoopController> controllers;
  std::vector<std::pair<std::string, double>> loop_rate;  // the first log's ArduPilot parameters
  // The autopilot's attitude loop of this axis, from the vehicle file (chapter 4's PIDs, the gains the
  // flight core flies: tuned by default, --gains thesis Table 4.1's).
  std::optional<ThesisLoopGains> thesis;
  if (gyro) thesis = ThesisGainsOf(vm, vpath, axis, *job.spec.gyro_mode);
  static const char* const kAttitude[] = {"ref_phi", "ref_theta", "ref_psi"};
  // Only the channels the loop reads are parsed (a 10-minute log's other columns cost most of the read).
  std::vector<std::string> columns = ClosedLoopChannelsRead(job.spec, eo, setpoint_option, injection_option);
  if (gyro) {
    columns = ChannelsRead(job.spec, eo);
    columns.push_back(setpoint_option.value_or(kAttitude[axis]));
    columns.push_back(injection_option.value_or("ctl_" + job.spec.input));
  }
  for (const std::string& path : logs) {
    LogReadResult in = LoadLog(cmd, path, vm.count("skip-bad-lines") > 0, columns);
    if (gyro) {
      // What was added to the autopilot's output (the attitude-sweep's chirp): the gyro's input less the
      // controller's (ctl_ua), unless told.
      signals.setpoint = setpoint_option.value_or(kAttitude[axis]);
      signals.injection = injection_option.value_or("injected_" + job.spec.input);
      if (!injection_option) {
        const std::string ctl = "ctl_" + job.spec.input;
        SuggestChannels(path, in, {job.spec.input, ctl});
        if (!in.data.Has(ctl))
          throw Error(path,
                      fmt::format("no channel {} (the autopilot's output): not an autopilot flight", ctl));
        const Samples& gyro_input = in.data.Get(job.spec.input);
        const Samples& autopilot = in.data.Get(ctl);
        std::vector<double> d(gyro_input.size());
        for (std::size_t k = 0; k < d.size(); ++k) d[k] = gyro_input[k] - autopilot[k];
        in.data.AddChannel(signals.injection, std::move(d));
      } else if (*injection_option == "none") {
        signals.injection.clear();
      }
    } else {
      // An ArduPilot SystemID sweep of this axis's mixer: its chirp is the injection, unless told.
      signals = ClosedLoopSignalsOf(in.data, job.spec, setpoint_option, injection_option);
    }
    std::vector<std::string> needed = ChannelsNeeded(job.spec, eo);
    needed.push_back(signals.setpoint);
    if (!signals.injection.empty()) needed.push_back(signals.injection);
    SuggestChannels(path, in, needed);
    ClosedLoopExperiment e = MakeClosedLoopExperiment(in.data, job.spec, eo, signals);
    // Each log its own controller: the same quad's operating point (Betaflight's TPA, its dynamic
    // lowpass) differs from flight to flight.
    controllers.push_back(gyro ? ThesisAttitudeLoop(thesis->si.kp, thesis->si.ki, thesis->si.kd, thesis->sign,
                                                    e.data.h, thesis->label)
                               : LogLoopController(in.data, job.spec, e.data.h, signals));
    if (controllers.size() == 1) loop_rate = ArduPilotParametersOfHeader(in.data.metadata().entries());
    ex.push_back(std::move(e));
  }
  const std::string& setpoint = signals.setpoint;
  const std::string& injection = signals.injection;
  const bool attitude = signals.attitude_loop();
  const double h = ex[0].data.h;
  // An ArduPilot controller is simulated at the log's rate: say so when its loop ran at another.
  for (const auto& [k, v] : loop_rate)
    if (k == "SCHED_LOOP_RATE" && v > 0 && std::abs(v * h - 1) > 0.01)
      Warn(cmd,
           fmt::format("the controller runs at {:g} Hz (SCHED_LOOP_RATE), the log at {:g} Hz: the controller "
                       "is simulated at the log's rate",
                       v, 1 / h));
  ClosedLoopOptions clo;
  clo.joint_input_output = vm.count("joint") > 0;
  if (gyro) clo.grid_gain_sign = thesis->sign;  // the gain the autopilot flew with
  const ClosedLoopResult cl = FitClosedLoop(ex, controllers, structure, fo, clo);
  const LinearLoopController* controller = &controllers.front();  // the first log's, for the margins
  // A gyro rate model: the first-order process model as the gyro's (K, tau, delay).
  const FitResult r = gyro ? AsGyroRate(cl.fit) : cl.fit;
  std::vector<Experiment> data;
  for (const ClosedLoopExperiment& e : ex) data.push_back(e.data);
  const bool dry = vm.count("dry-run") > 0 || !r.IsUsable();
  // The loop the identified plant makes with this controller, broken at the plant's input (what
  // `crossid margins LOG --plant-input ... --injection ...` measures on a flight).
  std::vector<double> grid;
  for (int i = 0; i < 600; ++i) grid.push_back(0.001 * std::pow(0.5 / h / 0.001, i / 599.0));
  const LoopMargins lm = BrokenLoopMargins(PredictedBrokenLoop(cl.fit.model, *controller, grid), 0.0);
  const std::string through = fmt::format(
      "{}{} from {}{}{}", controller->description,
      controllers.size() > 1 ? fmt::format(" (the first of {} logs' own)", controllers.size()) : "", setpoint,
      injection.empty() ? "" : fmt::format(" with {} added to the command", injection),
      cl.joint ? "; joint input-output (the command's residual beside the output's)" : "");
  // The indirect estimate the joint fit started from, one line.
  const auto estimates = [](const FitResult& f) {
    std::string ps;
    for (const ParameterEstimate& p : f.parameters)
      ps += fmt::format("{}{} {:.6g} +- {:.3g}", ps.empty() ? "" : ", ", p.name, p.value, p.std);
    return ps;
  };
  if (vm.count("json")) {
    nlohmann::json j = FitJson(job, r, data, vpath, dry);
    nlohmann::json c;
    c["controller"] = controller->description;
    nlohmann::json all = nlohmann::json::array();
    for (const LinearLoopController& k : controllers) all.push_back(k.description);
    c["controllers"] = all;  // each log's
    c["setpoint"] = setpoint;
    c["injection"] = injection;
    c["attitude_loop"] = attitude;
    c["starts"] = cl.starts;
    c["joint"] = cl.joint;
    if (!cl.joint_note.empty()) c["joint_note"] = cl.joint_note;
    if (cl.joint) {
      c["command_weight"] = JsonNumber(cl.command_weight);
      nlohmann::json ind;
      for (const ParameterEstimate& p : cl.indirect.parameters)
        ind["parameters"][p.name] = {{"value", p.value}, {"std", JsonNumber(p.std)}};
      ind["fit"] = cl.indirect.fit_percent;
      ind["usable"] = cl.indirect.IsUsable();
      c["indirect"] = ind;
    }
    c["command_fit"] = JsonNumber(cl.command_fit_percent);
    c["command_reacts_to_noise_percent"] = JsonNumber(cl.command_reacts_to_noise_percent);
    c["predicted_margins"] = {{"crossover_hz", JsonNumber(lm.crossover_hz)},
                              {"phase_margin_deg", JsonNumber(lm.phase_margin_deg)},
                              {"delay_margin_s", JsonNumber(lm.delay_margin_s)},
                              {"gain_margin_db", JsonNumber(lm.gain_margin_db)},
                              {"f180_hz", JsonNumber(lm.f180_hz)}};
    nlohmann::json fi = nlohmann::json::array();
    for (const auto& v : cl.free_initial) {
      nlohmann::json o;
      for (std::size_t i = 0; i < v.size() && i < cl.free_names.size(); ++i) o[cl.free_names[i]] = v[i];
      fi.push_back(o);
    }
    c["free_initial"] = fi;
    nlohmann::json d;
    d["fitted"] = cl.direct_fitted;
    if (cl.direct_fitted) {
      for (const ParameterEstimate& p : cl.direct.parameters)
        d["parameters"][p.name] = {{"value", p.value}, {"std", JsonNumber(p.std)}};
      d["fit"] = cl.direct.fit_percent;
      d["usable"] = cl.direct.IsUsable();
      d["reasons"] = Reasons(cl.direct.problems);
    } else {
      d["error"] = cl.direct_error;
    }
    c["direct"] = d;
    j["closed_loop"] = c;
    PrintJson(j);
  } else {
    std::cout << fmt::format("closed loop: the plant through {}\n", through);
    PrintFitText(job, r, data, vpath, dry, false);  // where it went: the last line, below
    std::cout << fmt::format(
        "  the controller's simulated command follows the logged one at {:.1f} %; the logged "
        "command reacts to the noise by {:.1f} % of its spread\n",
        cl.command_fit_percent, cl.command_reacts_to_noise_percent);
    std::cout << fmt::format(
        "  the loop with this controller, broken at the plant input: crossover {:.3g} Hz, phase "
        "margin {:.1f} deg, delay margin {:.3g} s, gain margin {:.1f} dB at {:.3g} Hz\n",
        lm.crossover_hz, lm.phase_margin_deg, lm.delay_margin_s, lm.gain_margin_db, lm.f180_hz);
    if (!cl.joint_note.empty()) std::cout << fmt::format("  joint input-output method: {}\n", cl.joint_note);
    if (cl.joint)
      std::cout << fmt::format(
          "  indirect method (the output's residual alone): {}; fit {:.1f} %; the command weighted {:.3g} "
          "times the output (their variances' inverse ratio)\n",
          estimates(cl.indirect), cl.indirect.fit_percent, cl.command_weight);
    if (cl.direct_fitted) {
      const std::string ps = estimates(cl.direct);
      std::cout << fmt::format(
          "  direct method ({} -> {}, the logged command): {}; fit {:.1f} %{}\n", job.spec.input,
          job.spec.output, ps, cl.direct.fit_percent,
          cl.direct.IsUsable() ? "" : "; not usable: " + cl.direct.problems.front().message);
    } else {
      std::cout << fmt::format("  direct method: {}\n", cl.direct_error);
    }
  }
  if (!r.IsUsable()) {
    const FitProblem& p = r.problems.front();
    const std::string what = WhatToDo(job, p);
    if (!vm.count("json")) std::cout << WrittenLine(false, true, vpath, job.section);
    throw VerdictError(ex[0].data.source, what.empty() ? p.message : p.message + ": " + what);
  }
  FitRecord record{r.fit_percent, {}};
  for (const auto& e : data) record.sources.push_back({e.source, e.t0, e.t1});
  YAML::Node sec = VehicleUpdate(job, r, record);
  // The section says how it was identified: through which controller, from which signals.
  SetSectionKey(sec, job.section, "method", YAML::Node("closed-loop"));
  SetSectionKey(sec, job.section, "through", YAML::Node(through));
  if (eo.output_shift_s > 0)
    SetSectionKey(sec, job.section, "output_shift", YAML::Node(FormatDouble(eo.output_shift_s)));
  if (vm.count("dry-run") == 0) MergeIntoVehicleFile(vpath, sec, {job.section});
  for (const auto& w : r.warnings) Warn(cmd, w.message);
  if (!vm.count("json")) std::cout << WrittenLine(true, vm.count("dry-run") > 0, vpath, job.section);
  return 0;
}

}  // namespace crossid::cli
