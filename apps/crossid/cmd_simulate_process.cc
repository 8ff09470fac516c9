// crossid simulate --process NAME --like LOG: a process model flown with a flight's own controller and
// the flight's setpoint and injection (fit/closed_loop.h), written as a log beside the flight's own
// output and command, so that every command that reads a log (frf, step, margins, info, validate) reads
// the simulated flight as it reads the real one (docs/closed-loop.md).
#include <fmt/format.h>

#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "common/numbers.h"
#include "fit/closed_loop_log.h"
#include "fit/estimator.h"
#include "log/log_writer.h"
#include "validate/validate.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {

int RunSimulateProcess(const po::variables_map& vm) {
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  if (!vm.count("like"))
    throw UsageError("--process flies a flight's setpoint through its controller: give --like LOG");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  if (vm.count("scenario"))
    throw UsageError("give --scenario (the flight core) or --process (a process model), not both");
  std::string name = vm["process"].as<std::string>();
  if (name.rfind("process.", 0) == 0) name = name.substr(8);
  const VehicleFile vf = VehicleFile::Load(vm["params"].as<std::string>());
  const ModelSpec spec = ProcessSpec(vf, name);
  const ProcessSectionModel& section = vf.params.processes.at(name);
  const std::string like = vm["like"].as<std::string>();
  const std::optional<std::string> setpoint =
      vm.count("setpoint") ? std::optional<std::string>(vm["setpoint"].as<std::string>()) : std::nullopt;
  const std::optional<std::string> injection =
      vm.count("injection") ? std::optional<std::string>(vm["injection"].as<std::string>()) : std::nullopt;
  const LogReadResult in = LoadLog("simulate", like, vm.count("skip-bad-lines") > 0, {});
  const ClosedLoopSignals sig = ClosedLoopSignalsOf(in.data, spec, setpoint, injection);
  ExperimentOptions eo;
  if (vm.count("range")) eo.range = RangeArgument(vm);
  eo.output_shift_s = section.output_shift;  // the output read as the fit read it
  const ClosedLoopExperiment e = MakeClosedLoopExperiment(in.data, spec, eo, sig);
  const LinearLoopController c = LogLoopController(in.data, spec, e.data.h, sig);
  std::vector<double> free;
  const ClosedLoopSimulation sim = SimulateClosedLoopWithEstimatedInitialState(e, c, section.model, &free);
  Dataset out(vm["output"].as<std::string>());
  std::vector<double>& t = out.mutable_t();
  for (std::size_t k = 0; k < e.data.y.size(); ++k)
    t.push_back(e.data.t0 + static_cast<double>(k) * e.data.h);
  out.AddChannel(sig.setpoint, e.reference);
  if (!sig.injection.empty()) out.AddChannel(sig.injection, e.injection);
  out.AddChannel(spec.output, sim.y);
  out.AddChannel(spec.input, sim.u);
  out.AddChannel(spec.output + "_logged", e.data.y);
  out.AddChannel(spec.input + "_logged", e.data.u);
  out.metadata().Set("rate_hz", FormatDouble(1 / e.data.h));
  out.metadata().Set("source_format", "crossid-simulate-process");
  out.metadata().Set("note", fmt::format("process.{} ({}) flown through {} from {}'s {}{}; {} and {} are the "
                                         "flight's own (crossid simulate --process; docs/closed-loop.md)",
                                         name, section.structure, c.description, like, sig.setpoint,
                                         sig.injection.empty() ? "" : " and " + sig.injection,
                                         spec.output + "_logged", spec.input + "_logged"));
  // The controller's parameters travel with the log, so that the simulated flight is read as the real one.
  for (const auto& [k, v] : in.data.metadata().entries())
    if (k.rfind("ap_", 0) == 0 || k.rfind("bf_", 0) == 0 || k == "firmware" || k == "systemid")
      out.metadata().Set(k, v);
  WriteLogFile(out, out.source());
  std::cout << fmt::format(
      "{}: process.{} flown through {} from {} ({} samples at {:g} Hz); fit to the flight's "
      "{} {:.1f} %, to its {} {:.1f} %\n",
      out.source(), name, c.description, like, t.size(), 1 / e.data.h, spec.output,
      FitPercent(e.data.y, sim.y), spec.input, FitPercent(e.data.u, sim.u));
  return 0;
}

}  // namespace crossid::cli
