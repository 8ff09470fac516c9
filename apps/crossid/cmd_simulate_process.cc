// crossid simulate --process NAME[,NAME...] --like LOG: process models flown by the flight core
// (flight/process_flight.h) with a flight's own controller and the flight's setpoints and injections
// (fit/closed_loop.h), the body rates integrated into the attitude, written as a log beside the
// flight's own outputs, commands and attitude, so that every command that reads a log (frf, step,
// margins, info, validate) reads the simulated flight as it reads the real one (docs/closed-loop.md).
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <iostream>
#include <numbers>

#include "cli.h"
#include "common/error.h"
#include "common/numbers.h"
#include "fit/closed_loop_log.h"
#include "fit/estimator.h"
#include "flight/process_flight.h"
#include "log/log_writer.h"
#include "preprocess/signal.h"
#include "validate/validate.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

constexpr const char* kRate[] = {"p", "q", "r"};
constexpr const char* kAngle[] = {"phi", "theta", "psi"};

// The log's channel at the record's samples (t0 + k h), NaN where the log does not reach.
std::vector<double> AtSamples(const Dataset& log, const std::string& ch, double t0, double h, std::size_t n) {
  std::vector<double> tq(n);
  for (std::size_t k = 0; k < n; ++k) tq[k] = t0 + static_cast<double>(k) * h;
  const Samples& t = log.t();
  std::vector<double> inside;
  for (double x : tq) inside.push_back(std::clamp(x, t.front(), t.back()));
  std::vector<double> v = InterpolateLinear(t, log.Get(ch), inside);
  for (std::size_t k = 0; k < n; ++k)
    if (tq[k] < t.front() - 0.5 * h || tq[k] > t.back() + 0.5 * h) v[k] = NAN;
  return v;
}

// How the flown angle follows the logged one, both unwrapped (a heading crossing south is no error of
// 2 pi): its rms error in degrees, and the NRMSE fit where the flight moves the angle (a spread of a
// degree or more; a held angle's fit is the ratio of two small numbers).
std::string AngleAgreement(const char* name, std::vector<double> logged, std::vector<double> flown) {
  UnwrapInPlace(logged, 2 * std::numbers::pi);
  UnwrapInPlace(flown, 2 * std::numbers::pi);
  double se = 0, mean = 0, var = 0;
  std::size_t m = 0;
  for (std::size_t k = 0; k < logged.size(); ++k)
    if (std::isfinite(logged[k]) && std::isfinite(flown[k])) {
      se += (logged[k] - flown[k]) * (logged[k] - flown[k]);
      mean += logged[k];
      ++m;
    }
  if (m == 0) return fmt::format("{} not logged over the flight", name);
  mean /= static_cast<double>(m);
  for (double v : logged)
    if (std::isfinite(v)) var += (v - mean) * (v - mean);
  const double rms_deg = std::sqrt(se / static_cast<double>(m)) * 180 / std::numbers::pi;
  const double spread_deg = std::sqrt(var / static_cast<double>(m)) * 180 / std::numbers::pi;
  if (spread_deg < 1)
    return fmt::format("{} rms error {:.2g} deg (the flight holds it within {:.2g} deg)", name, rms_deg,
                       spread_deg);
  return fmt::format("{} {:.1f} % (rms error {:.2g} deg)", name, FitPercent(logged, flown), rms_deg);
}

}  // namespace

int RunSimulateProcess(const po::variables_map& vm) {
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  if (!vm.count("like"))
    throw UsageError("--process flies a flight's setpoint through its controller: give --like LOG");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  if (vm.count("scenario"))
    throw UsageError("give --scenario (the flight core) or --process (a process model), not both");
  std::vector<std::string> names;
  for (std::string name : SplitList(vm["process"].as<std::string>())) {
    if (name.rfind("process.", 0) == 0) name = name.substr(8);
    if (name.empty()) throw UsageError("--process takes NAME or NAME,NAME,...: an empty name");
    names.push_back(name);
  }
  if (names.size() > 1 && (vm.count("setpoint") || vm.count("injection")))
    throw UsageError(
        "--setpoint and --injection name one axis's signals: give them with one --process model");
  const VehicleFile vf = VehicleFile::Load(vm["params"].as<std::string>());
  const std::string like = vm["like"].as<std::string>();
  const std::optional<std::string> setpoint =
      vm.count("setpoint") ? std::optional<std::string>(vm["setpoint"].as<std::string>()) : std::nullopt;
  const std::optional<std::string> injection =
      vm.count("injection") ? std::optional<std::string>(vm["injection"].as<std::string>()) : std::nullopt;
  const LogReadResult in = LoadLog("simulate", like, vm.count("skip-bad-lines") > 0, {});
  std::vector<ProcessAxisFlight> axes;
  std::vector<ModelSpec> specs;
  std::vector<ClosedLoopSignals> signals;
  for (const std::string& name : names) {
    const ModelSpec spec = ProcessSpec(vf, name);
    const ProcessSectionModel& section = vf.params.processes.at(name);
    const ClosedLoopSignals sig = ClosedLoopSignalsOf(in.data, spec, setpoint, injection);
    ExperimentOptions eo;
    if (vm.count("range")) eo.range = RangeArgument(vm);
    eo.output_shift_s = section.output_shift;  // the output read as the fit read it
    ProcessAxisFlight a;
    a.axis = ProcessAxis(spec.input, spec.output);
    a.name = name;
    a.experiment = MakeClosedLoopExperiment(in.data, spec, eo, sig);
    a.controller = LogLoopController(in.data, spec, a.experiment.data.h, sig);
    a.model = section.model;
    axes.push_back(std::move(a));
    specs.push_back(spec);
    signals.push_back(sig);
  }
  const Experiment& grid = axes.front().experiment.data;
  const std::size_t n0 = grid.y.size();
  // The axes not flown hold the flight's own rate; the attitude starts at the flight's.
  std::array<std::vector<double>, 3> held;
  Eigen::Vector3d initial = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    if (in.data.Has(kRate[k]))
      held[static_cast<std::size_t>(k)] = AtSamples(in.data, kRate[k], grid.t0, grid.h, n0);
    if (in.data.Has(kAngle[k])) initial(k) = AtSamples(in.data, kAngle[k], grid.t0, grid.h, 1)[0];
    if (!std::isfinite(initial(k))) initial(k) = 0;
  }
  for (int k = 0; k < 3; ++k)
    for (double& v : held[static_cast<std::size_t>(k)])
      if (!std::isfinite(v)) v = 0;
  const ProcessFlight flight = FlyProcessModels(axes, held, initial);
  const std::size_t n = flight.samples;

  Dataset out(vm["output"].as<std::string>());
  std::vector<double>& t = out.mutable_t();
  for (std::size_t k = 0; k < n; ++k) t.push_back(flight.t0 + static_cast<double>(k) * flight.h);
  const auto first = [n](std::span<const double> v) {
    return std::vector<double>(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(std::min(n, v.size())));
  };
  std::vector<std::string> flown;
  for (std::size_t i = 0; i < axes.size(); ++i) {
    const ClosedLoopExperiment& e = axes[i].experiment;
    const ModelSpec& spec = specs[i];
    out.AddChannel(signals[i].setpoint, first(e.reference));
    if (!signals[i].injection.empty()) out.AddChannel(signals[i].injection, first(e.injection));
    out.AddChannel(spec.output, first(flight.axes[i].y));
    out.AddChannel(spec.input, first(flight.axes[i].u));
    out.AddChannel(spec.output + "_logged", first(e.data.y));
    out.AddChannel(spec.input + "_logged", first(e.data.u));
    flown.push_back(fmt::format("process.{} ({}) through {} from {}{}", names[i],
                                vf.params.processes.at(names[i]).structure, axes[i].controller.description,
                                signals[i].setpoint,
                                signals[i].injection.empty() ? "" : " and " + signals[i].injection));
  }
  // The body rates the kinematics took, where no model's output already names them, and the attitude.
  for (int k = 0; k < 3; ++k)
    if (!out.Has(kRate[k])) out.AddChannel(kRate[k], flight.rate[static_cast<std::size_t>(k)]);
  std::vector<std::string> attitude_fits;
  for (int k = 0; k < 3; ++k) {
    out.AddChannel(kAngle[k], flight.attitude[static_cast<std::size_t>(k)]);
    if (in.data.Has(kAngle[k])) {
      std::vector<double> logged = AtSamples(in.data, kAngle[k], flight.t0, flight.h, n);
      attitude_fits.push_back(
          AngleAgreement(kAngle[k], logged, flight.attitude[static_cast<std::size_t>(k)]));
      out.AddChannel(std::string(kAngle[k]) + "_logged", std::move(logged));
    }
  }
  std::string held_note;
  for (int k = 0; k < 3; ++k) {
    bool is_flown = false;
    for (const auto& a : axes) is_flown |= a.axis == k;
    if (!is_flown)
      held_note += fmt::format("{}{}", held_note.empty() ? "" : ", ",
                               in.data.Has(kRate[k]) ? kRate[k] : std::string(kRate[k]) + " (0)");
  }
  out.metadata().Set("rate_hz", FormatDouble(1 / flight.h));
  out.metadata().Set("source_format", "crossid-simulate-process");
  out.metadata().Set(
      "note", fmt::format("{} from {}; the attitude integrated from the body rates{}; NAME_logged are the "
                          "flight's own (crossid simulate --process; docs/closed-loop.md)",
                          fmt::join(flown, "; "), like,
                          held_note.empty() ? "" : " (" + held_note + " the flight's own)"));
  // The controllers' parameters travel with the log, so that the simulated flight is read as the real one.
  for (const auto& [k, v] : in.data.metadata().entries())
    if (k.rfind("ap_", 0) == 0 || k.rfind("bf_", 0) == 0 || k == "firmware" || k == "systemid")
      out.metadata().Set(k, v);
  WriteLogFile(out, out.source());
  for (std::size_t i = 0; i < axes.size(); ++i) {
    const Experiment& d = axes[i].experiment.data;
    std::cout << fmt::format(
        "{}: process.{} flown through {} from {} ({} samples at {:g} Hz); fit to the flight's "
        "{} {:.1f} %, to its {} {:.1f} %\n",
        out.source(), names[i], axes[i].controller.description, like, n, 1 / flight.h, specs[i].output,
        FitPercent(first(d.y), first(flight.axes[i].y)), specs[i].input,
        FitPercent(first(d.u), first(flight.axes[i].u)));
  }
  std::cout << fmt::format(
      "{}: attitude integrated from the body rates{}{}\n", out.source(),
      held_note.empty() ? "" : " (" + held_note + " held at the flight's)",
      attitude_fits.empty() ? "; the flight logs no attitude to compare"
                            : "; fit to the flight's " + fmt::format("{}", fmt::join(attitude_fits, ", ")));
  return 0;
}

}  // namespace crossid::cli
