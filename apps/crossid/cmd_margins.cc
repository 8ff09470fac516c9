// crossid margins: crossover, phase, gain and delay margins of the autopilot's attitude loops,
// from the vehicle file's controller (chapter 4) around the identified plant, or measured on a
// flight with the loop's reference and output logged (lib/frequency/response.h,
// lib/flight/control.h).
#include <fmt/format.h>

#include <cmath>
#include <iostream>
#include <numbers>
#include <optional>

#include "cli.h"
#include "common/error.h"
#include "fit/closed_loop_log.h"
#include "flight/control.h"
#include "flight/simulator.h"
#include "frequency/margins.h"
#include "frequency/response.h"
#include "report/report.h"
#include "response_logs.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

// The vehicle file's loop: its controller, plant, mode and loop rate.
struct ModelLoop {
  ControlGains gains;
  GyroPlantParams plant;
  GyroMode mode = GyroMode::kCruise;
  AttitudeLoop loop = AttitudeLoop::kRoll;
  double rate_hz = 50;
  std::complex<double> operator()(double f_hz) const {
    return BrokenLoopResponse(gains, plant, mode, loop, rate_hz, 2 * std::numbers::pi * f_hz);
  }
};

// The model's L on `freq` (coherence 1, no random error): what the margins and the plots take.
FrequencyResponseEstimate Sampled(const ModelLoop& m, const std::vector<double>& freq) {
  FrequencyResponseEstimate r;
  for (double f : freq) {
    r.freq_hz.push_back(f);
    r.h.push_back(m(f));
    r.coherence.push_back(1.0);
    r.random_error.push_back(0.0);
  }
  return r;
}

std::vector<double> LogGrid(double f0, double f1, int n) {
  std::vector<double> f;
  for (int i = 0; i < n; ++i) f.push_back(f0 * std::pow(f1 / f0, static_cast<double>(i) / (n - 1)));
  return f;
}

nlohmann::json MarginsJson(const LoopMargins& m) {
  auto list = [](const std::vector<double>& v) {
    auto a = nlohmann::json::array();
    for (double x : v) a.push_back(JsonNumber(x));
    return a;
  };
  return {{"crossover_hz", JsonNumber(m.crossover_hz)},
          {"crossover_error_hz", JsonNumber(m.crossover_error_hz)},
          {"phase_margin_deg", JsonNumber(m.phase_margin_deg)},
          {"phase_margin_error_deg", JsonNumber(m.phase_margin_error_deg)},
          {"delay_margin_s", JsonNumber(m.delay_margin_s)},
          {"f180_hz", JsonNumber(m.f180_hz)},
          {"gain_margin_db", JsonNumber(m.gain_margin_db)},
          {"gain_margin_error_db", JsonNumber(m.gain_margin_error_db)},
          {"lower_f180_hz", JsonNumber(m.lower_f180_hz)},
          {"lower_gain_margin_db", JsonNumber(m.lower_gain_margin_db)},
          {"crossovers_hz", list(m.crossovers_hz)},
          {"phase_crossovers_hz", list(m.phase_crossovers_hz)},
          {"note", m.note}};
}

std::string MarginsText(const LoopMargins& m, bool with_errors) {
  const auto pm_err = with_errors && std::isfinite(m.phase_margin_error_deg)
                          ? fmt::format(" +- {:.1f}", m.phase_margin_error_deg)
                          : std::string();
  const auto fc_err = with_errors && std::isfinite(m.crossover_error_hz)
                          ? fmt::format(" +- {:.2g}", m.crossover_error_hz)
                          : std::string();
  const auto gm_err = with_errors && std::isfinite(m.gain_margin_error_db)
                          ? fmt::format(" +- {:.1f}", m.gain_margin_error_db)
                          : std::string();
  std::string s = fmt::format(
      "crossover {:.3g}{} Hz, phase margin {:.1f}{} deg, delay margin {:.3g} s; gain margin {:.1f}{} dB at "
      "{:.3g} Hz",
      m.crossover_hz, fc_err, m.phase_margin_deg, pm_err, m.delay_margin_s, m.gain_margin_db, gm_err,
      m.f180_hz);
  if (std::isfinite(m.lower_gain_margin_db))
    s +=
        fmt::format(" (below the crossover {:.1f} dB at {:.3g} Hz)", m.lower_gain_margin_db, m.lower_f180_hz);
  if (!m.note.empty()) s += " (" + m.note + ")";
  return s;
}

ModelLoop ModelFromOptions(const po::variables_map& vm, const VehicleFile& v, AttitudeLoop loop,
                           std::optional<GyroMode> log_mode, double log_rate_hz) {
  ModelLoop m;
  const std::string gains = vm["gains"].as<std::string>();
  if (gains != "thesis" && gains != "tuned")
    throw UsageError("--gains must be tuned or thesis, found " + gains);
  m.gains = GainsFromVehicle(v.params, gains == "tuned");
  m.plant = GyroParamsFromVehicle(v);
  m.loop = loop;
  if (vm.count("gyro-mode")) {
    const std::string mode = vm["gyro-mode"].as<std::string>();
    if (mode != "hover" && mode != "cruise") throw UsageError("--gyro-mode must be hover or cruise");
    m.mode = mode == "hover" ? GyroMode::kHover : GyroMode::kCruise;
  } else if (log_mode) {
    m.mode = *log_mode;
  }
  m.rate_hz = log_rate_hz > 0 ? log_rate_hz : 50.0;
  if (vm.count("rate")) m.rate_hz = RangeOption(vm, "rate", 1, 2000, m.rate_hz);
  return m;
}

int RunMargins(const po::variables_map& vm) {
  const bool from_log = vm.count("log") > 0;
  const double min_coherence = RangeOption(vm, "min-coherence", 0, 1, 0.6);
  if (!from_log) {
    if (!vm.count("params"))
      throw UsageError("give the vehicle file with -p VEHICLE, or a LOG with --reference and --output");
    if (vm.count("reference") || vm.count("output"))
      throw UsageError("--reference and --output measure the loop on a LOG: give one");
    const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
    std::vector<AttitudeLoop> loops;
    if (vm.count("loop")) {
      loops.push_back(
          ParseOptionValue("--loop", [&] { return ParseAttitudeLoop(vm["loop"].as<std::string>()); }));
    }
    const std::string mode = vm.count("gyro-mode") ? vm["gyro-mode"].as<std::string>() : "cruise";
    if (loops.empty()) {
      loops = mode == "hover" ? std::vector<AttitudeLoop>{AttitudeLoop::kHeading}
                              : std::vector<AttitudeLoop>{AttitudeLoop::kRoll, AttitudeLoop::kPitch,
                                                          AttitudeLoop::kHeading};
    }
    nlohmann::json j;
    std::string text;
    for (AttitudeLoop loop : loops) {
      ModelLoop m = ModelFromOptions(vm, v, loop, mode == "hover" ? GyroMode::kHover : GyroMode::kCruise, 0);
      FrequencyResponseEstimate l;
      try {
        l = Sampled(m, LogGrid(0.001, m.rate_hz / 2, 600));
      } catch (const Error& e) {
        throw Error(v.path, e.what());
      }
      const LoopMargins lm = BrokenLoopMargins(l, min_coherence);
      if (vm.count("plot")) {
        const std::string dir = vm["plot"].as<std::string>();
        EnsureFolder(dir);
        std::string msg;
        if (!PlotFrequencyResponse(dir, fmt::format("loop_{}", AttitudeLoopName(loop)),
                                   fmt::format("{} loop, broken at the plant input: L = C P ({})",
                                               AttitudeLoopName(loop), v.path),
                                   l, {}, min_coherence, &msg))
          Warn("margins", msg);
      }
      j["loops"].push_back({{"loop", AttitudeLoopName(loop)},
                            {"gyro_mode", m.mode == GyroMode::kHover ? "hover" : "cruise"},
                            {"rate_hz", m.rate_hz},
                            {"source", "model"},
                            {"margins", MarginsJson(lm)}});
      text += fmt::format(
          "{} loop ({} mode, {} gains, {} Hz; the vehicle file's controller around its plant):\n  {}\n",
          AttitudeLoopName(loop), m.mode == GyroMode::kHover ? "hover" : "cruise",
          vm["gains"].as<std::string>(), m.rate_hz, MarginsText(lm, false));
    }
    if (vm.count("json")) {
      j["vehicle"] = v.path;
      PrintJson(j);
    } else {
      std::cout << text;
    }
    return 0;
  }
  // Where the loop is broken: at the plant's input, with an excitation added to the controller's
  // output (--controller-output U with --plant-input V = U + D, or --injection D), or at the error,
  // with a reference sweep (--reference R --output Y).
  // Or --plant-input V with --injection D: the controller's output is V - D (an ArduPilot SystemID
  // sweep's mixer command, RATE.ROut, and its chirp, SIDD.Targ).
  const bool from_plant_input =
      !vm.count("controller-output") && vm.count("plant-input") && vm.count("injection");
  const bool at_input = vm.count("controller-output") > 0 || from_plant_input;
  if (at_input && (vm.count("reference") || vm.count("output")))
    throw UsageError(
        "give either --controller-output with --plant-input or --injection, or --reference with --output");
  if (at_input && !from_plant_input && vm.count("plant-input") == vm.count("injection"))
    throw UsageError(
        "with --controller-output, give one of --plant-input (controller output + injection) or --injection");
  if (!at_input && (!vm.count("reference") || !vm.count("output")))
    throw UsageError(
        "give the loop's reference and its measured output (--reference ref_phi --output phi), or the "
        "controller's "
        "output and the plant's input (--controller-output ctl_ua --plant-input ua)");
  const std::string a = from_plant_input ? vm["plant-input"].as<std::string>()
                        : at_input       ? vm["controller-output"].as<std::string>()
                                         : vm["reference"].as<std::string>();
  const std::string b = from_plant_input ? vm["injection"].as<std::string>()
                        : at_input       ? (vm.count("plant-input") ? vm["plant-input"].as<std::string>()
                                                                    : vm["injection"].as<std::string>())
                                         : vm["output"].as<std::string>();
  if (a == b) throw UsageError("the loop's two channels must be two different channels");
  const std::string &ref = a, &out = b;
  const ResponseEstimator estimator = ResponseEstimatorFromOptions(vm);
  const ResponseLogs loaded = LoadResponseLogs(vm, "margins", {a, b});
  FrequencyResponseEstimate l;
  try {
    if (at_input) {
      // L = -H(d -> u) / H(d -> u + d): the injection d is the one input the loop's noise does not
      // reach, so both responses are free of the feedback's bias.
      // (Record holds views: each series lives here for the estimates.)
      std::vector<std::vector<double>> d(loaded.logs.size()), v(loaded.logs.size()), c(loaded.logs.size());
      std::vector<Record> du, dv;
      for (std::size_t i = 0; i < loaded.logs.size(); ++i) {
        const auto& u = loaded.logs[i].Get(a);
        const auto& w = loaded.logs[i].Get(b);
        d[i].resize(u.size());
        v[i].resize(u.size());
        c[i] = u.ToVector();  // the controller's output
        for (std::size_t k = 0; k < u.size(); ++k) {
          if (from_plant_input) {  // a: the plant input, b: the injection
            d[i][k] = w[k];
            v[i][k] = u[k];
            c[i][k] = u[k] - w[k];
          } else {
            d[i][k] = vm.count("plant-input") ? w[k] - u[k] : w[k];
            v[i][k] = vm.count("plant-input") ? w[k] : u[k] + w[k];
          }
        }
        du.push_back({d[i], c[i]});
        dv.push_back({d[i], v[i]});
      }
      l = ClosedLoopResponse(estimator(dv, loaded.rate), estimator(du, loaded.rate));
      for (auto& h : l.h) h = -h;
    } else {
      std::vector<Record> records;
      for (const Dataset& ds : loaded.logs) records.push_back({ds.Get(ref), ds.Get(out)});
      l = BrokenLoopFromClosedLoop(estimator(records, loaded.rate));
    }
  } catch (const Error& e) {
    throw Error(loaded.paths.front(), e.what());
  }
  const LoopMargins measured = BrokenLoopMargins(l, min_coherence);
  // With the vehicle file: its loop on the same frequencies, beside the measured one.
  std::optional<LoopMargins> model;
  std::vector<std::pair<std::string, std::vector<std::complex<double>>>> overlays;
  std::optional<ModelLoop> ml;
  std::string model_name;  // "vehicle file's" or "process.NAME with the log's controller"
  if (vm.count("model")) {
    // A process model of the vehicle file with the log's own controller (ArduPilot's rate PID from its
    // ATC_ parameters; the attitude loop too with --setpoint ref_phi, ...): the loop predicted.
    if (!vm.count("params"))
      throw UsageError("--model NAME reads process.NAME of the vehicle file: give -p VEHICLE");
    if (vm.count("loop"))
      throw UsageError("give --loop (the chapter-4 loop) or --model (a process model), not both");
    if (!at_input)
      throw UsageError("--model predicts the loop broken at the plant's input: measure it there too");
    const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
    std::string name = vm["model"].as<std::string>();
    if (name.rfind("process.", 0) == 0) name = name.substr(8);
    const auto it = v.params.processes.find(name);
    if (it == v.params.processes.end())
      throw Error(v.path,
                  fmt::format("has no process.{} (identify process ... --name {} writes it)", name, name));
    const int axis = ProcessAxis(it->second.input, it->second.output);
    if (axis < 0)
      throw Error(v.path, fmt::format("process.{}: the axis of {} -> {} is not known", name, it->second.input,
                                      it->second.output));
    const std::string setpoint = vm.count("setpoint") ? vm["setpoint"].as<std::string>() : "";
    const ArduPilotRateGains g = LogRateGains(loaded.logs.front(), axis);
    const LinearLoopController c = ArduPilotRateLoop(g, 1.0 / loaded.rate, IsAttitudeTarget(setpoint));
    overlays.push_back({"process." + name + " with the log's controller",
                        PredictedBrokenLoop(it->second.model, c, l.freq_hz).h});
    model = BrokenLoopMargins(PredictedBrokenLoop(it->second.model, c, LogGrid(0.001, loaded.rate / 2, 600)),
                              0.0);
    model_name = "process." + name + " with the log's controller (" + c.description + ")";
  } else if (vm.count("params")) {
    if (!vm.count("loop"))
      throw UsageError("with -p VEHICLE, name the loop the log measures: --loop roll|pitch|heading");
    const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
    const AttitudeLoop loop =
        ParseOptionValue("--loop", [&] { return ParseAttitudeLoop(vm["loop"].as<std::string>()); });
    std::optional<GyroMode> log_mode;
    if (const std::string* gm = loaded.logs.front().metadata().Find("gyro_mode"))
      log_mode = *gm == "hover" ? GyroMode::kHover : GyroMode::kCruise;
    ml = ModelFromOptions(vm, v, loop, log_mode, loaded.rate);
    FrequencyResponseEstimate lm;
    try {
      lm = Sampled(*ml, l.freq_hz);
    } catch (const Error& e) {
      throw Error(v.path, e.what());
    }
    model = BrokenLoopMargins(Sampled(*ml, LogGrid(0.001, ml->rate_hz / 2, 600)), 0.0);
    overlays.push_back({"vehicle file's loop", lm.h});
    model_name = "vehicle file's loop";
  }
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    std::string msg;
    if (!PlotFrequencyResponse(
            dir, fmt::format("loop_{}_{}", ref, out),
            at_input ? fmt::format("broken loop at the plant input: L = -{0} / ({0} + injection)", a)
                     : fmt::format("broken loop L = T / (1 - T), T = {} -> {}", ref, out),
            l, overlays, min_coherence, &msg))
      Warn("margins", msg);
  }
  if (vm.count("json")) {
    nlohmann::json j;
    j["logs"] = loaded.paths;
    if (from_plant_input) {
      j["plant_input"] = a;
      j["injection"] = b;
      j["broken_at"] = "plant input";
    } else if (at_input) {
      j["controller_output"] = a;
      j[vm.count("plant-input") ? "plant_input" : "injection"] = b;
      j["broken_at"] = "plant input";
    } else {
      j["reference"] = ref;
      j["output"] = out;
      j["broken_at"] = "error";
    }
    j["sample_rate_hz"] = loaded.rate;
    j["method"] = estimator.plain ? "welch" : "composite";
    j["margins"] = MarginsJson(measured);
    if (model) {
      j["model_margins"] = MarginsJson(*model);
      j["model"] = model_name;
    }
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format("{}: {} ({}, {} log{}, {} Hz)\n",
                           at_input ? fmt::format("{} around {}", a, b) : fmt::format("{} -> {}", ref, out),
                           at_input ? "the loop broken at the plant input, L = -H(injection -> controller "
                                      "output) / H(injection -> plant "
                                      "input)"
                                    : "the loop broken at the error, L = T / (1 - T) from the closed loop T",
                           estimator.plain ? "plain Welch" : "composite", loaded.paths.size(),
                           loaded.paths.size() == 1 ? "" : "s", loaded.rate);
  std::cout << "  measured:         " << MarginsText(measured, true) << "\n";
  if (model && vm.count("model")) {
    std::cout << "  predicted:        " << MarginsText(*model, false) << "\n    from " << model_name << "\n";
  } else if (model) {
    std::cout << "  vehicle file's:   " << MarginsText(*model, false) << "\n";
  }
  return 0;
}

}  // namespace

Command MarginsCommand() {
  Command c;
  c.name = "margins";
  c.summary = "crossover, phase, gain and delay margins of the autopilot's loops (vehicle file or flight)";
  c.usage =
      "crossid margins -p VEHICLE [--loop roll|pitch|heading] [--gyro-mode cruise|hover] [--gains "
      "tuned|thesis] "
      "[--rate HZ] [--json] [--plot DIR]\n"
      "       crossid margins LOG... (--controller-output CH (--plant-input CH | --injection CH) | "
      "--plant-input CH "
      "--injection CH)\n"
      "                       [-p VEHICLE (--loop L | --model NAME [--setpoint CH])]\n"
      "       crossid margins LOG... --reference CH --output CH [-p VEHICLE --loop L]\n"
      "                       [--range T0:T1] [--window N] [--fmax HZ] [--min-coherence G] [--json] [--plot "
      "DIR]";
  c.examples = {"crossid margins -p quad.yaml",
                "crossid margins -p quad.yaml --loop pitch --gains tuned --plot margins-fig"};
  c.description =
      "With -p alone: the broken-loop response of each loop of the chapter-4 autopilot (the vehicle file's "
      "PID,\n"
      "its integral summed and its output held each --rate step, around the identified gyro model's "
      "attitude\n"
      "response) and its margins: crossover, phase margin, delay margin, gain margin (MATLAB's allmargin).\n"
      "With a LOG, the loop measured on a flight: broken at the plant input from an injection added to the\n"
      "controller's output (ArduPilot's SystemID on a mixer axis), L = -H(d -> u) / H(d -> u + d); or broken "
      "at\n"
      "the error from a reference sweep, L = T / (1 - T), T = reference -> output. Responses composite (or\n"
      "--window N); margins over the band where the coherence reaches --min-coherence (0.6), with their "
      "random\n"
      "errors; with -p and --loop, the vehicle file's loop beside (and drawn over the measured one); with "
      "-p\n"
      "and --model NAME, process.NAME of the vehicle file with the log's own controller (ArduPilot's ATC_\n"
      "parameters), the loop predicted from the identified plant (docs/closed-loop.md).";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("params,p", po::value<std::string>(), "vehicle file")(
        "loop", po::value<std::string>(), "roll, pitch or heading (default: every loop the mode closes)")(
        "gyro-mode", po::value<std::string>(), "cruise (default; the log's with a LOG) or hover")(
        "gains", po::value<std::string>()->default_value("tuned"), "tuned, or thesis (Table 4.1 as printed)")(
        "rate", po::value<double>(), "the autopilot's loop rate, Hz (default 50; the log's with a LOG)")(
        "controller-output", po::value<std::string>(),
        "the controller's output (ctl_ua, ...): the loop broken at the plant input")(
        "plant-input", po::value<std::string>(),
        "what the plant receives: the controller's output plus an injection (ua)")(
        "injection", po::value<std::string>(),
        "the injection itself: with --controller-output when the plant input is not logged, or with "
        "--plant-input when the controller's output is not (ArduPilot SystemID: --plant-input ctl_roll "
        "--injection sid_targ)")(
        "model", po::value<std::string>(),
        "with -p VEHICLE and a LOG broken at the plant input: process.NAME with the log's own controller "
        "(ArduPilot's ATC_ parameters), the loop predicted beside the measured one")(
        "setpoint", po::value<std::string>(),
        "with --model: the loop's reference; an attitude target (ref_phi, ...) closes the attitude loop too")(
        "reference", po::value<std::string>(), "the loop's reference channel (ref_phi, ...)")(
        "output", po::value<std::string>(), "the loop's measured output (phi, ...)")(
        "min-coherence", po::value<double>(), "the band the margins are read in (default 0.6)")(
        "json", "print the margins as one JSON object")(
        "plot", po::value<std::string>(), "draw the broken loop's Bode plot into DIR (gnuplot)");
    AddResponseEstimateOptions(d);
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunMargins;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
