// crossid validate -p VEHICLE LOG...: the identified models against flights, with a verdict.
#include <fmt/format.h>

#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "report/report.h"
#include "validate/validate.h"

namespace crossid::cli {
namespace {

int RunValidate(const po::variables_map& vm) {
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  if (!vm.count("log")) throw UsageError("give at least one LOG");
  ValidateOptions o;
  std::vector<std::string> processes;  // --model process.NAME: resolved once the vehicle file is read
  if (vm.count("model")) {
    for (const auto& m : vm["model"].as<std::vector<std::string>>()) {
      if (m.starts_with("process.")) {
        if (m.size() == 8) throw UsageError("--model process.NAME needs the NAME identify process wrote");
        processes.push_back(m.substr(8));
        continue;
      }
      try {
        o.models.push_back(ParseModelName(m));
      } catch (const Error& e) {
        throw UsageError(std::string(e.what()) + ", or process.NAME");
      }
    }
  }
  if (vm.count("min-fit")) o.min_fit = vm["min-fit"].as<double>();
  if (vm.count("max-error")) o.max_error = vm["max-error"].as<double>();
  o.strict = vm.count("strict") > 0;
  {
    const VerdictOptions v = VerdictOptionsFrom(vm);
    o.confidence = v.confidence;
    o.max_model_error = v.max_model_error;
    o.max_relative_std = v.max_relative_std;
  }
  o.holdout = OptionOr(vm, "holdout", 0);
  if (o.holdout < 0 || o.holdout >= 0.9) throw UsageError("--holdout must be a fraction in [0, 0.9)");
  CheckFilterOptions(vm);
  o.lowpass_hz = OptionOr(vm, "lowpass", 0);
  o.full_model = !vm.count("no-full-model");
  if (vm.count("input"))
    o.input = vm["input"].as<std::string>() == "stick" ? "" : vm["input"].as<std::string>();
  if (vm.count("range")) o.range = RangeArgument(vm);
  o.closed_loop = vm.count("closed-loop") > 0;
  for (const char* only : {"setpoint", "injection"})
    if (vm.count(only) && !o.closed_loop) throw UsageError(fmt::format("--{} goes with --closed-loop", only));
  if (o.closed_loop) {
    if (processes.empty())
      throw UsageError("--closed-loop validates process.NAME models: name one with --model");
    if (o.holdout > 0) throw UsageError("--holdout does not go with --closed-loop");
    if (o.lowpass_hz > 0)
      throw UsageError(
          "--lowpass does not go with --closed-loop: the controller acts on the signals as logged");
    if (vm.count("setpoint")) o.setpoint = vm["setpoint"].as<std::string>();
    if (vm.count("injection")) o.injection = vm["injection"].as<std::string>();
  }
  const std::string vpath = vm["params"].as<std::string>();
  const VehicleFile vf = VehicleFile::Load(vpath);
  LimitsFromVehicle(vf, &o);  // the vehicle's own error limits (the thesis's for its vehicle)
  for (const std::string& name : processes) o.processes.push_back(ProcessSpec(vf, name));
  std::vector<Dataset> logs;
  for (const auto& p : vm["log"].as<std::vector<std::string>>()) {
    LogReadResult in = ReadLogForValidation(p, o, vm.count("skip-bad-lines") > 0);
    WarnAboutRead("validate", p, in.report);
    CheckLowpassForLog(vm, in.data);
    WarnRangeBeyondLog("validate", vm, in.data);
    logs.push_back(std::move(in.data));
  }
  const ValidationReport rep = Validate(vf, logs, o);
  std::optional<ReportResult> rr;
  const auto write_report = [&] {
    if (!vm.count("report")) return;
    rr = WriteValidationReport(vm["report"].as<std::string>(), vpath, rep, vf);
    if (!rr->plotted) Warn("validate", rr->message);
  };
  if (vm.count("json")) {
    write_report();  // the JSON names it
    nlohmann::json j;
    j["vehicle"] = vpath;
    j["pass"] = rep.pass;
    auto ms = nlohmann::json::array();
    for (const auto& m : rep.models) {
      nlohmann::json e = {{"model", m.model},
                          {"equation", m.equation},
                          {"log", m.log},
                          {"t0", m.t0},
                          {"t1", m.t1},
                          {"fit", m.fit},
                          {"rmse", m.rmse},
                          {"max_error", m.max_error},
                          {"limit", JsonNumber(m.limit)},
                          {"limit_source", m.limit_source},
                          {"unit", m.unit},
                          {"pass", m.pass},
                          {"reasons", m.reasons},
                          {"notes", m.notes},
                          {"decided_by", m.decided_by},
                          {"attainable_fit", JsonNumber(m.residuals.attainable_fit)},
                          {"noise_std", m.residuals.noise_std},
                          {"model_error_percent", m.residuals.model_error_percent},
                          {"holdout", m.holdout},
                          {"delay", DelayOf(m.estimate)},
                          {"residuals", ResidualJson(m.residuals)}};
      const std::vector<std::string> names = ParameterNames(m.estimate);
      const std::vector<double> values = ParameterValues(m.estimate), stds = ParameterValues(m.estimate_std);
      for (std::size_t i = 0; i < names.size(); ++i) {
        e["parameters"][names[i]] = {{"value", values[i]}, {"std", JsonNumber(stds[i])}};
      }
      ms.push_back(e);
    }
    j["models"] = ms;
    auto fs = nlohmann::json::array();
    for (const auto& f : rep.full) {
      nlohmann::json e = {{"log", f.log}, {"mode", f.mode}, {"pass", f.pass}, {"reasons", f.reasons}};
      for (std::size_t c = 0; c < f.channels.size(); ++c) {
        e["channels"][f.channels[c]] = {
            {"rmse", f.rmse[c]}, {"max_error", f.max_error[c]}, {"limit", f.limit[c]}};
      }
      fs.push_back(e);
    }
    j["full_model"] = fs;
    if (rr) j["report"] = rr->index;
    j["notes"] = rep.notes;
    PrintJson(j);
  } else {
    std::cout << fmt::format("{:<18} {:<28} {:>7} {:>7} {:>10} {:>10} {:>9} {:>6} {:>6}  {}\n", "model",
                             "log", "fit %", "attain", "rmse", "max err", "limit", "white", "indep",
                             "verdict");
    for (const auto& m : rep.models) {
      std::string log = m.log.size() > 28 ? "..." + m.log.substr(m.log.size() - 25) : m.log;
      std::cout << fmt::format(
          "{:<18} {:<28} {:>7.1f} {:>7.1f} {:>10.3g} {:>10.3g} {:>9.3g} {:>6} {:>6}  {}\n",
          m.model + (m.holdout ? "*" : ""), log, m.fit, m.residuals.attainable_fit, m.rmse, m.max_error,
          m.limit, m.residuals.white ? "yes" : "no", m.residuals.independent ? "yes" : "no",
          m.pass ? "passes" : "falls short: " + [&] {
            std::string r;
            for (const auto& x : m.reasons) r += (r.empty() ? "" : "; ") + x;
            return r;
          }());
      std::cout << fmt::format(
          "    noise {:.3g} {} (AR({})), model error {:.1f} % of the output (bar {:g} %); residuals: {}\n",
          m.residuals.noise_std, m.unit, m.residuals.noise.order(), m.residuals.model_error_percent,
          m.residuals.max_model_error, m.residuals.reading);
      for (const std::string& note : m.notes) std::cout << "    note: " << note << "\n";
    }
    for (const auto& f : rep.full) {
      std::string worst;
      for (std::size_t c = 0; c < f.channels.size(); ++c) {
        worst += fmt::format("{}{} {:.2g}/{:.2g}", worst.empty() ? "" : ", ", f.channels[c], f.max_error[c],
                             f.limit[c]);
      }
      std::cout << fmt::format("full model ({}) on {}: {} (max error / limit: {})\n", f.mode, f.log,
                               f.pass ? "passes" : "falls short", worst);
    }
    for (const auto& n : rep.notes) std::cout << "note: " << n << "\n";
    if (!rep.models.empty() && !o.max_error) std::cout << "limits: " << o.limit_source << "\n";
    if (o.holdout > 0)
      std::cout << "* parameters fitted on the first part of the log, validated on the rest\n";
    // The verdict is out before the report is written (it is what a user waits for).
    std::cout.flush();
    write_report();
    if (rr) std::cout << "report: " << rr->index << "\n";
  }
  if (!rep.pass) {
    // The verdict is on stdout (text or JSON); stderr says in one line why the exit status is 1.
    std::size_t short_models = 0, short_full = 0;
    for (const auto& m : rep.models) short_models += !m.pass;
    for (const auto& f : rep.full) short_full += !f.pass;
    std::string logs;
    for (const auto& l : vm["log"].as<std::vector<std::string>>()) logs += (logs.empty() ? "" : ", ") + l;
    std::cerr << fmt::format(
        "crossid validate: {}: {} of {} models and {} of {} full-model checks fall short\n", logs,
        short_models, rep.models.size(), short_full, rep.full.size());
  }
  return rep.pass ? 0 : kNegativeVerdict;
}

}  // namespace

Command ValidateCommand() {
  Command c;
  c.name = "validate";
  c.summary = "simulate the identified models on recorded flights, compare, test the residuals, judge";
  c.usage =
      "crossid validate -p VEHICLE LOG... [--model M]... [--report DIR] [--json] [--min-fit PCT] "
      "[--max-error X]\n"
      "                 [--strict] [--confidence C] [--max-model-error PCT] [--max-std PCT]\n"
      "                 [--holdout FRACTION] [--range T0:T1] [--lowpass HZ]";
  c.examples = {"crossid validate -p quad.yaml flight2.log --report report",
                "crossid validate -p quad.yaml --model gyro-cruise-roll --input setpoint flight2.log --range "
                "0:88 --no-full-model"};
  c.description =
      "For each log, the models its perturbed input and gyro mode call for (or --model: thrust, yaw,\n"
      "gyro-hover-roll, ..., gyro-cruise-yaw, or process.NAME as identify process wrote it) are simulated\n"
      "on the recorded input from an estimated initial\n"
      "state and compared with the measurement: fit % (NRMSE), RMSE, max error against the thesis's limits\n"
      "(rates 1 rad/s, accelerations 5 m/s^2, angles 5 degrees), and the residual tests: the noise the data\n"
      "holds (an AR model of the residual), the fit it allows, and whether the residuals depend on the "
      "input\n"
      "(prewhitened, at --confidence 0.99). A model passes within the limits when it misses no more than\n"
      "--max-model-error (5 %) of the output's spread that the input explains (docs/validation.md).\n"
      "The gyro-in-the-loop plant driven by the recorded sticks is checked on body rates and accelerations.\n"
      "Exit status 3 when any model falls short (1: the run failed). --report DIR writes index.html with "
      "the\n"
      "figures.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("params,p", po::value<std::string>(), "vehicle file")(
        "model", po::value<std::vector<std::string>>()->composing(), "model to validate (repeatable)")(
        "report", po::value<std::string>(), "write DIR/index.html with the figures (gnuplot)")(
        "json", "print the result as one JSON object")("min-fit", po::value<double>(),
                                                       "an extra bar: minimum fit, percent (default none)")(
        "max-error", po::value<double>(), "error limit for every model, in its output's unit")(
        "strict", "the whiteness test counts toward the verdict too")(
        "holdout", po::value<double>(), "fit on the first 1 - F of each log, validate on the rest")(
        "range", po::value<std::string>(), "limit each log to T0:T1")(
        "lowpass", po::value<double>(), "zero-phase prefilter on input and output, Hz")(
        "no-full-model", "skip the full-model check")(
        "input", po::value<std::string>(), "gyro models' input: stick (default), setpoint, or a channel")(
        "closed-loop",
        "process.NAME models through the log's own controller (ArduPilot's ATC_ parameters), simulated with "
        "it "
        "from --setpoint and --injection (docs/closed-loop.md)")(
        "setpoint", po::value<std::string>(),
        "with --closed-loop: the loop's reference (default the axis's rate target; ref_phi, ... closes the "
        "attitude loop too)")(
        "injection", po::value<std::string>(),
        "with --closed-loop: added to the command (default sid_targ on a SystemID sweep of "
        "the axis's mixer; none)");
    AddVerdictOptions(d);
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunValidate;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
