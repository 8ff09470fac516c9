// crossid simulate -p VEHICLE --scenario NAME -o LOG: flies the flight core and logs the flight.
#include <fmt/format.h>
#include <time.h>

#include <cstdlib>
#include <iostream>
#include <memory>
#include <optional>

#include "cli.h"
#include "common/error.h"
#include "common/numbers.h"
#include "common/ticker.h"
#include "flight/simulator.h"
#include "log/log_writer.h"
#include "report/report.h"
#include "serial/port.h"
#include "serial/servo.h"

namespace crossid::cli {

// cmd_simulate_process.cc: a process model flown through a flight's own controller.
int RunSimulateProcess(const po::variables_map& vm);

namespace {

int RunSimulate(const po::variables_map& vm) {
  if (vm.count("process")) return RunSimulateProcess(vm);
  for (const char* only : {"like", "setpoint", "injection", "range"})
    if (vm.count(only)) throw UsageError(fmt::format("--{} goes with --process", only));
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  if (!vm.count("scenario")) throw UsageError("give --scenario NAME");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  SimOptions o;
  try {
    o.scenario = ParseScenario(vm["scenario"].as<std::string>());
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  const std::string mode = vm["gyro-mode"].as<std::string>();
  if (mode != "hover" && mode != "cruise") throw UsageError("--gyro-mode must be hover or cruise");
  o.gyro_mode = mode == "hover" ? GyroMode::kHover : GyroMode::kCruise;
  const std::string plant = vm["plant"].as<std::string>();
  if (plant != "gyro" && plant != "full") throw UsageError("--plant must be gyro or full");
  o.plant = plant == "gyro" ? PlantKind::kGyro : PlantKind::kFull;
  if (vm.count("loop")) {
    if (o.scenario != Scenario::kAttitudeSweep && o.scenario != Scenario::kPositionSweep)
      throw UsageError("--loop names the loop attitude-sweep or position-sweep measures");
    o.sweep_loop = vm["loop"].as<std::string>();
    const auto& l = o.sweep_loop;
    if (o.scenario == Scenario::kAttitudeSweep && l != "roll" && l != "pitch" && l != "heading" && l != "yaw")
      throw UsageError("--loop must be roll, pitch or heading for attitude-sweep, found " + l);
    if (o.scenario == Scenario::kPositionSweep && l != "x" && l != "y")
      throw UsageError("--loop must be x or y for position-sweep, found " + l);
  }
  o.seed = vm["seed"].as<std::uint64_t>();
  o.rate_hz = vm["rate"].as<double>();
  RequireWithin("rate", o.rate_hz, 1, kMaxSimRateHz, " Hz");
  o.duration = RangeOption(vm, "duration", 1e-3, 1e9, 0);
  if (o.duration * o.rate_hz > static_cast<double>(kMaxSimSamples)) {
    throw UsageError(
        fmt::format("--duration {:g} s at --rate {:g} Hz is {:.4g} samples, above the {} M samples a "
                    "simulated flight may have",
                    o.duration, o.rate_hz, o.duration * o.rate_hz, kMaxSimSamples / 1'000'000));
  }
  o.wind = DefaultWind();
  if (vm.count("wind")) {
    const double w = vm["wind"].as<double>();
    RequireWithin("wind", w, 0, 100, " m/s");
    o.wind.mean = o.wind.mean.normalized() * w;
    o.wind.gust_std = 0.4 * w;
  }
  o.wind.gust_std = RangeOption(vm, "gust", 0, 100, o.wind.gust_std);
  if (vm.count("no-noise")) o.sensors.noiseless = true;
  o.sensors.rate_noise = RangeOption(vm, "rate-noise", 0, 10, o.sensors.rate_noise);
  o.sensors.accel_noise = RangeOption(vm, "accel-noise", 0, 100, o.sensors.accel_noise);
  if (vm.count("vibration")) {
    // RMS[:HZ]
    const std::string text = vm["vibration"].as<std::string>();
    const auto colon = text.find(':');
    const std::optional<double> rms = ParseDouble(text.substr(0, colon));
    const std::optional<double> hz = colon == std::string::npos
                                         ? std::optional<double>(o.sensors.vibration_hz)
                                         : ParseDouble(text.substr(colon + 1));
    if (!rms || !hz || !(*rms >= 0 && *rms <= 100) || !(*hz > 0 && *hz <= 1e5))
      throw UsageError("--vibration must be RMS[:HZ]: 0..100 m/s^2, 0..100000 Hz, e.g. 0.35:87, found \"" +
                       text + "\"");
    o.sensors.accel_vibration = *rms;
    o.sensors.vibration_hz = *hz;
  }
  const std::string gains = vm["gains"].as<std::string>();
  if (gains != "thesis" && gains != "tuned")
    throw UsageError("--gains must be tuned or thesis, found " + gains);
  o.tuned_gains = gains == "tuned";
  if (vm.count("profile")) {
    const LogReadResult p = LoadLog("simulate", vm["profile"].as<std::string>(), false);
    o.profile = ChirpOptionsFromMetadata(p.data);
    if (!vm.count("axis")) throw UsageError("--profile needs --axis ua|ue|uth|ur");
    o.profile_axis = vm["axis"].as<std::string>();
  }
  const VehicleFile v = VehicleFile::Load(vm["params"].as<std::string>());
  const std::string out = vm["output"].as<std::string>();
  // Hardware in the loop: the controllers on a real-time 20 ms clock (absolute deadlines), the
  // servo commands out through the serial driver, the identified gyro-in-the-loop model as the vehicle.
  std::unique_ptr<SerialPort> port;
  ServoMap smap;
  ServoProtocol proto = ServoProtocol::kPololu;
  std::unique_ptr<DeadlineTicker> ticker;
  if (vm.count("hil")) {
    if (!vm.count("port")) throw UsageError("--hil needs the servo controller's serial device: --port DEV");
    if (!v.params.servo)
      throw Error(v.path, "servo is missing: --hil needs the servo section (channels, pulse_us)");
    smap.channels = v.params.servo->channels;
    smap.min_us = v.params.servo->pulse_min_us;
    smap.center_us = v.params.servo->pulse_center_us;
    smap.max_us = v.params.servo->pulse_max_us;
    const std::string pr = vm["servo-protocol"].as<std::string>();
    if (pr != "pololu" && pr != "minissc") throw UsageError("--servo-protocol must be pololu or minissc");
    proto = pr == "pololu" ? ServoProtocol::kPololu : ServoProtocol::kMiniSsc;
    port = std::make_unique<SerialPort>(vm["port"].as<std::string>(), vm["baud"].as<int>());
    ticker = std::make_unique<DeadlineTicker>(o.rate_hz);
    o.tick_hook = [&](std::size_t k, const GyroInputs& u, double* period, double* compute, bool* missed) {
      const double woke_before = ticker->last_wake();
      const auto bytes =
          ServoCommands(smap, proto, {{"ua", u.ua}, {"ue", u.ue}, {"uth", u.uth}, {"ur", u.ur}});
      const double since = ticker->Now();  // a port that takes nothing for a second has stalled
      if (!port->Write(bytes.data(), bytes.size(), [&] { return ticker->Now() - since < 1.0; }))
        throw Error(port->device(), "the servo controller's port went away or took nothing for 1 s");
      *compute = ticker->Now() - woke_before;  // from the tick's wake-up to the commands out
      *missed = ticker->SleepUntilNext();
      *period = k == 0 ? NAN : ticker->last_wake() - woke_before;
    };
  }
  SimResult r = Simulate(v, o);
  r.log.set_source(out);
  LogWriteOptions wo;
  wo.significant_digits = vm["digits"].as<int>();
  WriteLogFile(r.log, out, wo);
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    std::string msg;
    if (!PlotLog(dir, "flight", "crossid simulate " + vm["scenario"].as<std::string>(), r.log,
                 {{"phi", "ref_phi", "theta", "ref_theta"},
                  {"p", "q", "r"},
                  {"x", "y", "ref_x", "ref_y"},
                  {"ua", "ue", "uth", "ur"}},
                 &msg)) {
      Warn("simulate", msg);
    }
  }
  const SimSummary& s = r.summary;
  if (vm.count("json")) {
    PrintJson({{"output", out},
               {"samples", r.log.size()},
               {"duration", s.duration},
               {"diverged", s.diverged},
               {"period_jitter_rms", s.period_jitter_rms},
               {"period_max", s.period_max},
               {"compute_max", s.compute_max},
               {"missed_deadlines", s.missed_deadlines},
               {"max_attitude_error_deg", s.max_attitude_error_deg},
               {"rms_attitude_error_deg", s.rms_attitude_error_deg},
               {"max_position_error_m", s.max_position_error_m},
               {"rms_position_error_m", s.rms_position_error_m},
               {"max_tilt_deg", s.max_tilt_deg}});
  } else {
    std::cout << fmt::format("{}: {} s of {} ({} plant, gyro {}), {} samples", out, s.duration,
                             vm["scenario"].as<std::string>(), plant, mode, r.log.size());
    if (s.max_attitude_error_deg > 0) {
      std::cout << fmt::format("; attitude error {:.2f} deg max, {:.2f} RMS", s.max_attitude_error_deg,
                               s.rms_attitude_error_deg);
    }
    if (s.max_position_error_m > 0) {
      std::cout << fmt::format("; position error {:.2f} m max, {:.2f} RMS", s.max_position_error_m,
                               s.rms_position_error_m);
    }
    std::cout << "\n";
    if (port) {
      std::cout << fmt::format(
          "  HIL loop: period jitter {:.3f} ms RMS, longest period {:.2f} ms, compute up to {:.3f} ms, "
          "{} missed deadlines\n",
          1e3 * s.period_jitter_rms, 1e3 * s.period_max, 1e3 * s.compute_max, s.missed_deadlines);
    }
  }
  if (s.diverged)
    throw Error(
        out, fmt::format("the flight diverged at t = {:.2f} s (the log holds it up to there)", s.duration));
  return 0;
}

}  // namespace

Command SimulateCommand() {
  Command c;
  c.name = "simulate";
  c.summary = "fly the flight core (gyro-in-the-loop or full 6-DOF model) and log the flight";
  c.usage =
      "crossid simulate -p VEHICLE --scenario NAME -o LOG [--gyro-mode hover|cruise] [--plant gyro|full]\n"
      "                 [--duration S] [--seed N] [--wind MS] [--profile FILE --axis AXIS] [--gains "
      "thesis|tuned]\n"
      "       crossid simulate -p VEHICLE --process NAME --like LOG -o OUT [--setpoint CH] [--injection CH] "
      "[--range T0:T1]";
  c.examples = {
      "crossid simulate -p quad.yaml --scenario position-hold -o hold.log --duration 30",
      "crossid simulate -p quad.yaml --scenario attitude-sweep --loop roll -o sweep.log --gains tuned"};
  c.description =
      "Scenarios: trim-hover, chirp-roll, chirp-pitch, chirp-yaw, chirp-throttle (a pilot flies three "
      "sweeps\n"
      "on one channel in manual mode), attitude-regulation, attitude-tracking (a sinusoid reference),\n"
      "attitude-sweep (a sweep added to the autopilot's roll, pitch or heading output, --loop; 0.1 Hz to\n"
      "0.4 of --rate), position-hold (the autopilot of chapter 4, engaged at 5 s with a bumpless switch),\n"
      "position-sweep (position hold with a sweep added to the x or y loop's acceleration command, --loop;\n"
      "0.03 to 3 Hz). The log holds every default column plus vn ve vd, the autopilot outputs ctl_*, the\n"
      "position loop's ctl_an ctl_ae and acc_n acc_e (with the sweep), the references ref_*, baro_alt,\n"
      "gps_alt and sat (a motor saturated). Everything random is seeded by --seed.\n"
      "--process NAME: process.NAME of the vehicle file flown through LOG's own rate controller "
      "(ArduPilot's\n"
      "ATC_ parameters, Betaflight 4.2's header) from LOG's setpoint and injection, as validate "
      "--closed-loop\n"
      "simulates it; OUT holds them, the simulated output and command, and LOG's own as NAME_logged.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("params,p", po::value<std::string>(), "vehicle file")(
        "scenario", po::value<std::string>(), "what to fly")(
        "loop", po::value<std::string>(),
        "the loop a sweep measures: roll, pitch, heading (attitude-sweep), x, y (position-sweep)")(
        "process", po::value<std::string>(), "process.NAME flown through --like LOG's own controller")(
        "like", po::value<std::string>(),
        "with --process: the flight whose setpoint, injection and controller fly it")(
        "setpoint", po::value<std::string>(),
        "with --process: the loop's reference (default the axis's rate target)")(
        "injection", po::value<std::string>(),
        "with --process: added to the command (default sid_targ on a SystemID "
        "sweep; none)")("range", po::value<std::string>(),
                        "with --process: the part of --like LOG flown, T0:T1")(
        "output,o", po::value<std::string>(), "output log")(
        "gyro-mode", po::value<std::string>()->default_value("hover"), "hover or cruise")(
        "plant", po::value<std::string>()->default_value("gyro"), "gyro (identified models) or full (6-DOF)")(
        "duration", po::value<double>(), "s (default: the scenario's; at most 2 M samples at --rate)")(
        "seed", po::value<std::uint64_t>()->default_value(1), "seed of wind, sensors and pilot")(
        "rate", po::value<double>()->default_value(50), "avionics loop rate, Hz (1 .. 2000)")(
        "wind", po::value<double>(), "mean wind speed, m/s (default 1.5, gusts 0.6)")(
        "gust", po::value<double>(), "gust standard deviation, m/s")("no-noise", "perfect sensors")(
        "rate-noise", po::value<double>(), "gyro white noise, rad/s rms (default 0.01)")(
        "accel-noise", po::value<double>(), "accelerometer white noise, m/s^2 rms (default 0.15)")(
        "vibration", po::value<std::string>(),
        "accelerometer vibration RMS[:HZ], m/s^2 rms at HZ (default 87 Hz; aliased at the loop rate)")(
        "gains", po::value<std::string>()->default_value("tuned"), "tuned, or thesis (Table 4.1 as printed)")(
        "profile", po::value<std::string>(), "a crossid chirp profile for the pilot to fly")(
        "axis", po::value<std::string>(), "the input the profile is flown on: ua, ue, uth, ur")(
        "plot", po::value<std::string>(),
        "also draw the flight into DIR (gnuplot: flight.svg, .png, .gp, .dat)")(
        "digits", po::value<int>()->default_value(7), "significant digits of the logged numbers (0: exact)")(
        "hil", "hardware in the loop: real-time 20 ms loop, servo commands out through --port")(
        "port", po::value<std::string>(), "the servo controller's serial device (--hil)")(
        "baud", po::value<int>()->default_value(9600), "its baud rate")(
        "servo-protocol", po::value<std::string>()->default_value("pololu"), "pololu or minissc")(
        "json", "print the summary as one JSON object");
    return d;
  };
  c.run = RunSimulate;
  return c;
}

}  // namespace crossid::cli
