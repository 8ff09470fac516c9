// crossid identify MODEL ...: the identification commands, one subcommand per model.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <type_traits>
#include <variant>

#include "cli.h"
#include "common/error.h"
#include "common/numbers.h"
#include "excitation/chirp.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "frequency/fit.h"
#include "identify_fit.h"
#include "preprocess/trim.h"
#include "report/report.h"
#include "vehicle/vehicle_file.h"
#include "vehicle_trims.h"

namespace crossid::cli {
namespace {

int RunTrim(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give the hover LOG");
  if (!vm.count("range")) throw UsageError("give the steady hover window with --range T0:T1");
  if (!vm.count("params")) throw UsageError("give the vehicle file to write with -p VEHICLE");
  const std::string path = vm["log"].as<std::vector<std::string>>()[0];
  const std::string vehicle = vm["params"].as<std::string>();
  const auto range = RangeArgument(vm);
  TrimOptions opt;
  opt.max_rate_rms = OptionOr(vm, "max-rate", opt.max_rate_rms);
  opt.max_input_std = OptionOr(vm, "max-input-std", opt.max_input_std);
  opt.max_attitude_std = OptionOr(vm, "max-attitude-std", opt.max_attitude_std);
  const LogReadResult in = LoadLog("identify trim", path, vm.count("skip-bad-lines") > 0);
  const TrimResult r = EstimateHoverTrim(in.data.Slice(range.first, range.second), opt);
  YAML::Node up;
  up["trim"] = TrimSection(r.mean, r.std, {path, r.t0, r.t1});
  MergeIntoVehicleFile(vehicle, up);
  if (vm.count("json")) {
    nlohmann::json j = {
        {"vehicle", vehicle}, {"log", path}, {"t0", r.t0}, {"t1", r.t1}, {"samples", r.samples}};
    for (const auto& [k, v] : r.mean) j["trim"][k] = v;
    for (const auto& [k, v] : r.std) j["std"][k] = v;
    PrintJson(j);
  } else {
    std::cout << fmt::format("hover trim from {} {:.2f}-{:.2f} s ({} samples) -> {}\n", path, r.t0, r.t1,
                             r.samples, vehicle);
    for (const auto& [k, v] : r.mean)
      std::cout << fmt::format("  {:<6} {:>10.5f}  (std {:.5f})\n", k, v, r.std.at(k));
  }
  return 0;
}

Command TrimCommand() {
  Command c;
  c.name = "trim";
  c.summary = "hover trims (Table 3.4) from a steady hover window; writes the trim section";
  c.usage = "crossid identify trim LOG --range T0:T1 -p VEHICLE [--max-rate R] [--max-input-std S] [--json]";
  c.examples = {"crossid identify trim data/flights/trim_hover.log --range 5:25 -p quad.yaml"};
  c.description =
      "Averages every input and state of Table 3.4 over the window and merges them into the\n"
      "vehicle file's trim section (inputs, attitude, rates, velocity, acceleration, motors, std,\n"
      "source). A window that is not a steady hover is refused, saying which figure is too large:\n"
      "a body rate RMS above --max-rate (0.15 rad/s), a stick spread above --max-input-std (0.03),\n"
      "a roll / pitch spread above --max-attitude-std (0.05 rad).";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("range", po::value<std::string>(), "the hover window T0:T1, s")(
        "params,p", po::value<std::string>(), "vehicle file to write (merged)")(
        "max-rate", po::value<double>(), "largest body-rate RMS of a steady hover, rad/s")(
        "max-input-std", po::value<double>(), "largest stick spread of a steady hover")(
        "max-attitude-std", po::value<double>(), "largest roll / pitch spread, rad")(
        "json", "print the result as one JSON object");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunTrim;
  c.positional = "log";
  c.max_positional = 1;
  return c;
}

// ---- thrust, yaw, gyro: output-error fits -------------------------------------------

po::options_description FitOptionsDescription() {
  po::options_description d("options");
  d.add_options()("params,p", po::value<std::string>(),
                  "vehicle file: read for known numbers, written with the result")(
      "range", po::value<std::string>(), "limit each log to T0:T1 (s)")(
      "lowpass", po::value<double>(), "zero-phase Butterworth prefilter on input and output (Hz)")(
      "order", po::value<int>()->default_value(4), "order of the prefilter")(
      "detrend", po::value<std::string>()->default_value("none"),
      "none: estimate offsets and initial state; trim: subtract the vehicle file's trims, offsets fixed at "
      "0")("min-fit", po::value<double>(),
           "an extra bar: a fit below this (percent) is not usable (default none: the verdict rests on the "
           "residual tests)")("max-delay", po::value<double>()->default_value(0.5), "delay search range (s)")(
      "dry-run", "fit and report, but do not write the vehicle file")(
      "domain", po::value<std::string>()->default_value("time"),
      "time (output error) or frequency (CIFER's cost on the composite frequency response)")(
      "min-coherence", po::value<double>(), "frequency domain: the band's coherence bar (default 0.6)")(
      "fmin", po::value<double>(),
      "frequency domain: the lowest frequency fitted, Hz (default: the response's; set it to the sweep's "
      "start)")("fmax", po::value<double>(),
                "frequency domain: the highest frequency fitted, Hz (default: half Nyquist)")(
      "max-cost", po::value<double>(),
      "frequency domain: the largest CIFER cost J of a usable fit (default 100)")(
      "plot", po::value<std::string>(),
      "frequency domain: draw the response with the model into DIR (gnuplot: fit_SECTION.svg, ...)")(
      "verify", po::value<std::vector<std::string>>()->composing(),
      "frequency domain: a flight not used in the fit, for the time-domain verification (repeatable)")(
      "reference", po::value<std::string>(),
      "frequency domain, closed-loop flights: the loop's reference or injected sweep; the plant's response "
      "as (reference -> output) / (reference -> input)")(
      "closed-loop",
      "fit the plant through the log's own controller (ArduPilot's, Betaflight 4.2's or PX4's rate "
      "controller from the log's parameters; for identify gyro, chapter 4's autopilot from the vehicle "
      "file), simulated with it from --setpoint and --injection: the indirect method (docs/closed-loop.md)")(
      "setpoint", po::value<std::string>(),
      "with --closed-loop: the loop's reference (default the axis's rate target "
      "sp_p, sp_q, sp_r; an attitude "
      "target ref_phi, ref_theta, ref_psi closes the attitude loop too)")(
      "injection", po::value<std::string>(),
      "with --closed-loop: a signal added to the controller's command (default sid_targ on a SystemID sweep "
      "of "
      "the axis's mixer; none: nothing)")("gains", po::value<std::string>(),
                                          "identify gyro --closed-loop: the autopilot gains the flight flew, "
                                          "tuned (the default) or thesis (Table "
                                          "4.1)")(
      "joint",
      "with --closed-loop: the joint input-output method (the simulated command's residual against the "
      "logged command beside the output's; the indirect fit printed beside)")(
      "output-shift", po::value<double>(),
      "s: each output sample was measured this long after its time stamp (e.g. one loop); the delay is then "
      "the physical one")(
      "intersample", po::value<std::string>(),
      "foh (input linear between samples, the default) or zoh (held: a slow digital controller's commands)")(
      "json", "print the result as one JSON object");
  AddVerdictOptions(d);
  AddLogReadOptions(d);
  return d;
}

// The frequency-domain fit's starts (FrequencyFitResult::starts), for --json.
nlohmann::json StartsJson(const FrequencyFitResult& ff) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < ff.starts.size(); ++i) {
    const FrequencyStart& st = ff.starts[i];
    out.push_back({{"origin", st.origin},
                   {"values", st.values},
                   {"start_cost", JsonNumber(st.start_cost)},
                   {"cost", JsonNumber(st.cost)},
                   {"converged", st.converged},
                   {"kept", i == ff.kept_start}});
  }
  return out;
}

// A line when the time-domain estimate was not the best start: where the fit from it ended, and
// from the grid's.
std::string StartsText(const FrequencyFitResult& ff) {
  if (ff.kept_start == 0) return "";
  double grid = INFINITY;
  std::size_t n = 0;
  for (const FrequencyStart& st : ff.starts) {
    if (st.origin != "grid") continue;
    grid = std::min(grid, st.cost);
    ++n;
  }
  return fmt::format(
      "  started from the time-domain estimate the fit ends at J = {:.1f}; the best of {} starts on a coarse "
      "grid ends at J = {:.1f} and is kept{}\n",
      ff.starts.front().cost, n, grid,
      ff.starts.back().origin == "refit" ? " (refitted on the response whose windows follow it)" : "");
}

// identify ... --domain frequency: the model fitted to the flights' composite frequency response with
// CIFER's cost (frequency/fit.h), started from the time-domain estimate `td`, verified in the
// time domain on the flights (and on --verify flights not used), written as the time-domain fit is.
int RunFrequencyJob(const po::variables_map& vm, const FitJob& job, const std::vector<Experiment>& ex,
                    const FitResult& td, const FitOptions& fo, const ExperimentOptions& eo,
                    const std::string& vpath, std::vector<Samples> references,
                    std::optional<std::pair<double, double>> excited) {
  const std::string cmd = job.spec.gyro_mode ? "identify gyro" : "identify " + job.spec.name;
  FrequencyFitOptions o;
  o.references = std::move(references);
  o.max_delay_s = fo.max_delay_s;
  o.min_coherence = RangeOption(vm, "min-coherence", 0, 0.99, o.min_coherence);
  o.f_max_hz = RangeOption(vm, "fmax", 1e-3, 1e6, 0);
  o.f_min_hz = RangeOption(vm, "fmin", 0, 1e6, 0);
  if (o.f_max_hz > 0 && o.f_min_hz >= o.f_max_hz)
    throw UsageError(fmt::format("--fmin {} must be below --fmax {}", o.f_min_hz, o.f_max_hz));
  o.composite.f_max_hz = o.f_max_hz;
  // The band the logs' sweep excites, unless --fmin / --fmax say otherwise: below a sweep's start
  // the input is the loop's own (the controller answering the output), and the plain response's
  // windows still find coherent bins there, a few dB and degrees off (issue 28: on the ArduPilot
  // SystemID sweep they took d 17 % off its truth). With --reference the ratio of the two responses
  // to the reference has no such bias, and those bins carry the slow pole: the response's own band.
  // The response is computed as before; only the fit keeps to the band.
  bool from_band = false;
  if (vm.count("reference")) excited.reset();
  if (excited && !vm.count("fmin") && !(vm.count("fmax") && o.f_max_hz <= excited->first)) {
    o.f_min_hz = excited->first;
    from_band = true;
  }
  if (excited && !vm.count("fmax") && excited->second > o.f_min_hz) {
    o.f_max_hz = excited->second;
    from_band = true;
  }
  o.max_cost = RangeOption(vm, "max-cost", 1, 1e6, o.max_cost);
  o.max_relative_std = fo.max_relative_std;
  const FrequencyFitResult ff = FitFrequencyDomain(ex, job.structure, td.model, o);
  // The time-domain verification: each flight simulated with the frequency-domain model.
  const auto verify = [&](const Experiment& e) {
    return FitPercent(e.y, SimulateWithEstimatedInitialState(e, job.structure, ff.model));
  };
  std::vector<double> fits;
  for (std::size_t i = 0; i < ex.size(); ++i) fits.push_back(FitPercent(ex[i].y, ff.simulated[i]));
  std::vector<std::pair<std::string, double>> held_out;
  if (vm.count("verify")) {
    for (const auto& path : vm["verify"].as<std::vector<std::string>>()) {
      const LogReadResult in = LoadLog(cmd, path, vm.count("skip-bad-lines") > 0);
      held_out.emplace_back(path, verify(MakeExperiment(in.data, job.spec, eo)));
    }
  }
  if (vm.count("plot")) {  // drawn whatever the verdict: a refused fit is worth seeing
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    std::vector<std::complex<double>> model, start;
    for (double f : ff.response.freq_hz) {
      model.push_back(FrequencyResponse(ff.model, 2 * std::numbers::pi * f));
      start.push_back(FrequencyResponse(td.model, 2 * std::numbers::pi * f));
    }
    std::string name = "fit_" + job.section, msg;
    std::replace(name.begin(), name.end(), '.', '_');
    if (!PlotFrequencyResponse(dir, name,
                               fmt::format("{} ({}): J = {:.1f}", job.spec.name, job.spec.equation, ff.cost),
                               ff.response, {{"frequency-domain fit", model}, {"time-domain fit", start}},
                               o.min_coherence, &msg, {ff.band_lo_hz, ff.band_hi_hz}))
      Warn(cmd, msg);
  }
  for (const FitWarning& w : ff.warnings) Warn(cmd, w.message);
  // A refused fit is printed too (with --json: usable false and the reasons), then refused.
  const bool usable = ff.IsUsable();
  FitResult as;  // what the vehicle file's writers take
  as.model = ff.model;
  as.model_std = ff.model_std;
  double mean = 0;
  for (double f : fits) mean += f / static_cast<double>(fits.size());
  FitRecord record{mean, {}};
  for (const auto& e : ex) record.sources.push_back({e.source, e.t0, e.t1});
  const bool dry = vm.count("dry-run") > 0;
  if (!dry && usable) {
    MergeIntoVehicleFile(
        vpath, VehicleUpdate(job, as, record),
        job.section == "rotor" ? std::vector<std::string>{} : std::vector<std::string>{job.section});
  }
  const auto refuse = [&] {
    if (!usable) throw VerdictError(ex[0].source, ff.problems.front().message + "; nothing written");
    return 0;
  };
  if (vm.count("json")) {
    nlohmann::json j;
    j["model"] = job.spec.name;
    j["equation"] = job.spec.equation;
    j["domain"] = "frequency";
    if (vm.count("reference")) j["reference"] = vm["reference"].as<std::string>();
    j["vehicle"] = vpath;
    j["section"] = job.section;
    j["written"] = !dry && usable;
    j["usable"] = usable;
    j["reasons"] = Reasons(ff.problems);
    for (const FrequencyParameter& p : ff.parameters) {
      j["parameters"][p.name] = {{"value", p.value},
                                 {"std", JsonNumber(p.std)},
                                 {"std_percent", JsonNumber(p.std_percent)},
                                 {"cramer_rao", JsonNumber(p.cramer_rao)},
                                 {"cramer_rao_percent", JsonNumber(p.cramer_rao_percent)},
                                 {"insensitivity_percent", JsonNumber(p.insensitivity_percent)}};
    }
    for (const ParameterEstimate& p : td.parameters)
      j["time_domain"][p.name] = {{"value", p.value}, {"std", JsonNumber(p.std)}};
    j["cost"] = ff.cost;
    j["band_hz"] = {ff.band_lo_hz, ff.band_hi_hz};
    if (excited) j["excitation_band_hz"] = {excited->first, excited->second};
    j["points"] = ff.points;
    j["iterations"] = ff.iterations;
    j["starts"] = StartsJson(ff);
    j["fit"] = mean;
    j["fit_per_experiment"] = fits;
    for (const auto& [path, f] : held_out) j["verification"].push_back({{"log", path}, {"fit", f}});
    PrintJson(j);
    return refuse();
  }
  std::cout << fmt::format(
      "{} ({}), frequency domain{}: {} frequencies with coherence >= {:g} in {:.3g}-{:.3g} Hz, {} "
      "iterations\n",
      job.spec.name, job.spec.equation,
      vm.count("reference") ? fmt::format(" (closed loop: the plant as ({0} -> output) / ({0} -> input))",
                                          vm["reference"].as<std::string>())
                            : std::string(),
      ff.points, o.min_coherence, ff.band_lo_hz, ff.band_hi_hz, ff.iterations);
  if (from_band) {
    std::cout << fmt::format(
        "  fitted within {:g}-{:g} Hz, the band the logs' sweep excites (--fmin, --fmax to change it)\n",
        o.f_min_hz, o.f_max_hz > 0 ? o.f_max_hz : ff.band_hi_hz);
  }
  for (const FrequencyParameter& p : ff.parameters) {
    const ParameterEstimate* t = nullptr;
    for (const ParameterEstimate& q : td.parameters)
      if (q.name == p.name) t = &q;
    std::cout << fmt::format(
        "  {:<6} {:>12.6g}  +- {:<10.3g} ({:.1f} %; CR {:.3g}, {:.1f} %, insensitivity {:.1f} %){}\n", p.name,
        p.value, p.std, p.std_percent, p.cramer_rao, p.cramer_rao_percent, p.insensitivity_percent,
        t ? fmt::format("; time domain {:.6g} +- {:.3g}", t->value, t->std) : "");
  }
  std::cout << fmt::format("  CIFER cost J = {:.1f} ({}); time-domain fit of the flights {:.1f} %\n", ff.cost,
                           ff.cost > o.max_cost ? fmt::format("above the bar of {:g}", o.max_cost)
                           : ff.cost <= 50      ? std::string("excellent, <= 50")
                                                : fmt::format("acceptable, <= {:g}", o.max_cost),
                           mean);
  std::cout << StartsText(ff);
  for (const auto& [path, f] : held_out)
    std::cout << fmt::format("  verified on {}: fit {:.1f} %\n", path, f);
  std::cout << WrittenLine(usable, dry, vpath, job.section);
  return refuse();
}

// What an import recorded that the data need (an ArduPilot log: the mixer's command held over each
// loop, the gyro sampled a loop after its stamp): used unless --intersample or --output-shift says
// otherwise, and said. The first log's; the logs of one fit come from one firmware.
void ApplyImportConventions(const std::string& path, const Metadata& md, const po::variables_map& vm,
                            ExperimentOptions* eo, ModelStructure* structure) {
  std::vector<std::string> used;
  if (const std::string* is = md.Find("intersample"); is && !vm.count("intersample") && *is == "zoh") {
    structure->zero_order_hold = true;
    used.emplace_back("--intersample zoh");
  }
  if (const std::string* os = md.Find("output_shift_s"); os && !vm.count("output-shift")) {
    const std::optional<double> shift = ParseDouble(*os);
    if (shift && std::isfinite(*shift) && *shift >= 0 && *shift <= 10) {
      eo->output_shift_s = *shift;
      used.push_back(fmt::format("--output-shift {}", *os));
    }
  }
  if (used.empty() || vm.count("json")) return;  // (the JSON's own fields say what was fitted)
  std::string what;
  for (const auto& u : used) what += (what.empty() ? "" : " ") + u;
  std::cout << fmt::format(
      "note: {}: fitted with {} as its import recorded (the input held over each loop, the "
      "output "
      "sampled a loop after its stamp); give --intersample foh --output-shift 0 to fit without\n",
      path, what);
}

int RunFitJob(const po::variables_map& vm, FitJob job, const std::string& input_override = "") {
  if (!vm.count("log")) throw UsageError("give at least one LOG");
  if (!vm.count("params")) throw UsageError("give the vehicle file with -p VEHICLE");
  const auto logs = vm["log"].as<std::vector<std::string>>();
  const std::string vpath = vm["params"].as<std::string>();
  const VehicleFile vf = VehicleFile::LoadOrNew(vpath);  // a first section creates the file
  const Vehicle& v = vf.params;
  const std::string cmd = job.spec.gyro_mode ? "identify gyro" : "identify " + job.spec.name;
  if (job.spec.model == IdentifiedModel::kProcess && job.spec.input == job.spec.output) {
    throw UsageError(fmt::format("--input and --output are the same channel ({})", job.spec.input));
  }
  ExperimentOptions eo;
  if (vm.count("range")) eo.range = RangeArgument(vm);
  CheckFilterOptions(vm);
  eo.lowpass_hz = OptionOr(vm, "lowpass", 0);
  eo.order = vm["order"].as<int>();
  eo.input_override = input_override;
  eo.output_shift_s = RangeOption(vm, "output-shift", 0, 10, 0);
  const std::string detrend = vm["detrend"].as<std::string>();
  if (detrend == "trim") {
    eo.trims = TrimMap(v);
    if (eo.trims.empty())
      throw Error(vpath, "has no trim section for --detrend trim: run crossid identify trim first");
    job.structure.estimate_offsets = false;
  } else if (detrend != "none") {
    throw UsageError("--detrend must be none or trim for identify");
  }
  if (job.spec.model == IdentifiedModel::kThrust) {
    eo.mass = vf.Require(v.vehicle.mass, "vehicle.mass", "weigh the vehicle and add it");
    if (!vm.count("no-drag")) eo.drag = v.vehicle.drag.value_or(0.0);
  }
  if (job.spec.model == IdentifiedModel::kYaw) {
    const Inertia& J =
        v.vehicle.inertia
            ? *v.vehicle.inertia
            : throw Error(vpath, "vehicle.inertia is missing: measure it first (crossid inertia)");
    job.structure.yaw.Jzz = J.Jzz;
    job.structure.yaw.coupling = (J.Jxx - J.Jyy) / J.Jzz;
    job.structure.yaw.K_v =
        vf.Require(v.rotor.K_v, "rotor.K_v", "measure it on the thrust stand (crossid identify static)");
    job.structure.yaw.tau_f =
        vf.Require(v.rotor.tau_f, "rotor.tau_f", "identify it first (crossid identify thrust)");
  }
  if (vm.count("intersample")) {
    const std::string is = vm["intersample"].as<std::string>();
    if (is != "foh" && is != "zoh") throw UsageError("--intersample must be foh or zoh");
    job.structure.zero_order_hold = is == "zoh";
  }
  FitOptions fo;
  if (vm.count("min-fit")) {
    fo.min_fit_percent = vm["min-fit"].as<double>();
    if (*fo.min_fit_percent > 100) throw UsageError("--min-fit must be at most 100 %");
  }
  fo.max_delay_s = vm["max-delay"].as<double>();
  const VerdictOptions vo = VerdictOptionsFrom(vm);
  fo.confidence = vo.confidence;
  fo.max_model_error = vo.max_model_error;
  fo.max_relative_std = vo.max_relative_std;
  std::string why;
  if (!fo.IsValid(&why)) throw UsageError(why);
  const std::string domain = vm["domain"].as<std::string>();
  if (domain != "time" && domain != "frequency") throw UsageError("--domain must be time or frequency");
  const bool frequency = domain == "frequency";
  for (const char* only : {"min-coherence", "fmin", "fmax", "max-cost", "verify", "plot", "reference"}) {
    if (vm.count(only) && !frequency)
      throw UsageError(fmt::format("--{} goes with --domain frequency", only));
  }
  for (const char* only : {"setpoint", "injection", "joint", "gains"}) {
    if (vm.count(only) && !vm.count("closed-loop"))
      throw UsageError(fmt::format("--{} goes with --closed-loop", only));
  }
  if (vm.count("closed-loop")) {
    if (job.spec.model != IdentifiedModel::kProcess && !job.spec.gyro_mode)
      throw UsageError("--closed-loop goes with identify process and identify gyro");
    if (frequency)
      throw UsageError(
          "--closed-loop is the time-domain fit through the controller; in the frequency domain the loop's "
          "reference gives the plant: --reference CH");
    return RunClosedLoopFit(vm, job, logs, eo, fo, vpath);
  }
  std::vector<Experiment> ex;
  std::vector<Samples> references;  // --reference: each log's, cut and filtered as its input
  const std::string reference = vm.count("reference") ? vm["reference"].as<std::string>() : "";
  if (!reference.empty() && job.spec.model == IdentifiedModel::kThrust)
    throw UsageError(
        "--reference takes a model of one input channel (not thrust, whose input is the four motors)");
  // Only the channels the model reads (and the reference) are parsed (LogReadOptions::columns).
  std::vector<std::string> columns = ChannelsRead(job.spec, eo);
  if (!reference.empty()) columns.push_back(reference);
  // The band every log's input was designed to excite, when each says (its sweep's or chirp's).
  std::optional<std::pair<double, double>> excited;
  bool every_excited = true;
  for (const auto& path : logs) {
    LogReadResult in = LoadLog(cmd, path, vm.count("skip-bad-lines") > 0, columns);
    CheckLowpassForLog(vm, in.data);
    WarnRangeBeyondLog(cmd, vm, in.data);
    if (&path == &logs.front()) ApplyImportConventions(path, in.data.metadata(), vm, &eo, &job.structure);
    {
      std::vector<std::string> needed = ChannelsNeeded(job.spec, eo);
      if (!reference.empty()) needed.push_back(reference);
      SuggestChannels(path, in, needed);
    }
    if (const auto band = ExcitationBand(in.data.metadata()); !band) {
      every_excited = false;
    } else {
      excited =
          excited ? std::pair{std::min(excited->first, band->first), std::max(excited->second, band->second)}
                  : *band;
    }
    if (job.spec.gyro_mode) {
      const char* mode = Name(*job.spec.gyro_mode);
      if (const std::string* m = in.data.metadata().Find("gyro_mode"); m && *m != mode) {
        Warn(cmd, fmt::format("{}: the log says gyro_mode {}, fitting the {} model", path, *m, mode));
      }
    }
    if (reference.empty()) {
      ex.push_back(MakeExperiment(std::move(in.data), job.spec, eo));  // the log is not needed after
      continue;
    }
    ex.push_back(MakeExperiment(in.data, job.spec, eo));
    if (reference == ex.back().input_name || reference == job.spec.output)
      throw UsageError("--reference must be a third channel (the loop's setpoint or injected sweep)");
    ExperimentOptions ro = eo;
    ro.input_override = reference;
    ro.trims.clear();
    references.push_back(MakeExperiment(in.data, job.spec, ro).u);
  }
  const FitResult r = FitProcessModel(ex, job.structure, fo);
  if (!every_excited) excited.reset();
  if (frequency) return RunFrequencyJob(vm, job, ex, r, fo, eo, vpath, std::move(references), excited);
  if (!r.IsUsable()) {
    // What was estimated, though not written, on stdout (with --json: usable false and the
    // reasons); why, on stderr.
    if (vm.count("json")) {
      PrintJson(FitJson(job, r, ex, vpath, true));
    } else {
      PrintFitText(job, r, ex, vpath, true);
    }
    const FitProblem& p = r.problems.front();
    const std::string what = WhatToDo(job, p);
    throw VerdictError(ex[0].source,
                       (what.empty() ? p.message : p.message + ": " + what) + ClosedLoopAdvice(job, r));
  }
  FitRecord record{r.fit_percent, {}};
  for (const auto& e : ex) record.sources.push_back({e.source, e.t0, e.t1});
  YAML::Node up = VehicleUpdate(job, r, record);
  if (job.spec.model == IdentifiedModel::kProcess && eo.output_shift_s > 0)
    SetSectionKey(up, job.section, "output_shift", YAML::Node(FormatDouble(eo.output_shift_s)));
  const bool dry = vm.count("dry-run") > 0;
  // A gyro axis is one model: replace it whole. The rotor section also holds ground results.
  if (!dry) {
    MergeIntoVehicleFile(
        vpath, up,
        job.section == "rotor" ? std::vector<std::string>{} : std::vector<std::string>{job.section});
  }
  for (const auto& w : r.warnings) {
    // Two poles the data cannot separate: the tied form has one time constant.
    const bool poles = w.kind == FitWarning::Kind::kCorrelated && w.first == "tau1" && w.second == "tau2";
    Warn(cmd, w.message + (poles ? " (try --tie-poles)" : ""));
  }
  if (vm.count("json")) {
    PrintJson(FitJson(job, r, ex, vpath, dry));
  } else {
    PrintFitText(job, r, ex, vpath, dry);
  }
  return 0;
}

FitJob GyroJob(const po::variables_map& vm) {
  if (!vm.count("mode"))
    throw UsageError("give the gyro mode: --mode rate|attitude (the thesis's cruise|hover)");
  if (!vm.count("axis")) throw UsageError("give the axis: --axis roll|pitch|yaw");
  const std::string mode_text = vm["mode"].as<std::string>(), axis_text = vm["axis"].as<std::string>();
  const std::optional<GyroMode> mode = ParseGyroMode(mode_text);
  const std::optional<Axis> axis = ParseAxis(axis_text);
  if (!mode)
    throw UsageError(
        fmt::format("--mode must be rate (cruise) or attitude (hover), found \"{}\"", mode_text));
  if (!axis) throw UsageError(fmt::format("--axis must be roll, pitch or yaw, found \"{}\"", axis_text));
  FitJob job;
  job.spec = SpecOf(GyroModel(*mode, *axis), vm.count("tie-poles") > 0);
  job.structure.kind = job.spec.kind;
  const bool angle = *mode == GyroMode::kHover && *axis != Axis::kYaw;
  job.structure.estimate_delay = angle ? !vm.count("no-delay") : vm.count("delay") > 0;
  job.section = fmt::format("gyro.{}.{}{}", Name(*mode), Name(*axis), angle ? "" : "_rate");
  return job;
}

int RunGyro(const po::variables_map& vm) {
  FitJob job = GyroJob(vm);
  std::string input;
  if (vm.count("input")) {
    input = vm["input"].as<std::string>();
    if (input == "stick") input.clear();
    // The rate setpoint of the axis, as crossid import names it (sp_p, sp_q, sp_r).
    if (input == "setpoint") input = "sp_" + job.spec.output;
  }
  return RunFitJob(vm, job, input);
}

int RunThrust(const po::variables_map& vm) {
  FitJob job;
  job.spec = SpecOf(IdentifiedModel::kThrust);
  job.structure.kind = ModelKind::kThrust;
  job.structure.estimate_delay = vm.count("delay") > 0;
  job.section = "rotor";
  return RunFitJob(vm, job, vm.count("input") ? vm["input"].as<std::string>() : "");
}

int RunYaw(const po::variables_map& vm) {
  FitJob job;
  job.spec = SpecOf(IdentifiedModel::kYaw);
  job.structure.kind = ModelKind::kYaw;
  job.section = "rotor";
  return RunFitJob(vm, job);
}

// A process model: the structure's name (with D: a delay), the channels, the section's name.
int RunProcess(const po::variables_map& vm) {
  if (!vm.count("structure"))
    throw UsageError("give the model structure: --structure P1|P1D|P2|P2D|P2DI|...");
  if (!vm.count("input") || !vm.count("output"))
    throw UsageError("give the channels: --input CH --output CH");
  const std::string text = vm["structure"].as<std::string>();
  bool delay = false;
  const std::optional<ProcessStructure> st = ParseProcessStructure(text, &delay);
  if (!st) {
    throw UsageError(fmt::format("--structure must be {}, found \"{}\"", ProcessStructureSyntax(), text));
  }
  FitJob job;
  job.spec = SpecOf(IdentifiedModel::kProcess);
  job.spec.input = vm["input"].as<std::string>();
  job.spec.output = vm["output"].as<std::string>();
  job.spec.equation = Name(*st);  // procest's name, with D after the poles when delayed: "P2DI"
  if (delay) job.spec.equation.insert(2, "D");
  job.spec.kind = ProcessKind(*st);
  job.structure.kind = job.spec.kind;
  job.structure.estimate_delay = delay;
  std::string name =
      vm.count("name") ? vm["name"].as<std::string>() : job.spec.input + "_to_" + job.spec.output;
  if (name.empty() || name.size() > 64 ||
      name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-") !=
          std::string::npos) {
    throw UsageError(fmt::format(
        "--name must be 1 to 64 letters, digits, '_' or '-' (the vehicle file's process.NAME), found \"{}\"",
        name));
  }
  job.section = "process." + name;
  job.spec.name = "process " + name;
  return RunFitJob(vm, job);
}

Command ProcessCommand() {
  Command c;
  c.name = "process";
  c.summary = "a generic process model (MATLAB procest's structures) on any input / output channel pair";
  c.usage =
      "crossid identify process LOG... --input CH --output CH --structure "
      "P1|P1D|P2|P2D|P3D|P1DI|P2DI|P2DZ|P2DU "
      "[--name NAME] -p VEHICLE [options]";
  c.examples = {"crossid identify process flight.log --input ua --output p --structure P1D -p quad.yaml",
                "crossid identify process flight3.log --input ctl_roll --output p --structure P0DI "
                "--closed-loop --name roll -p quad.yaml"};
  c.description =
      "P1  K / (1 + Tp1 s)            P2  K / ((1 + Tp1 s)(1 + Tp2 s))    P3  three real poles\n"
      "I   an integrator: K / s ...   Z   a zero (1 + Tz s) (P2)          U   K / (1 + 2 Zeta Tw s + (Tw "
      "s)^2)\n"
      "D   a delay e^(-Td s), estimated (--max-delay). Written under process.NAME of the vehicle file\n"
      "(NAME: --name, default INPUT_to_OUTPUT) with the structure and channels. An ArduPilot SystemID\n"
      "mixer-axis sweep (crossid import --systemid N) is P2D from ctl_roll to sid_p: b = K / Tp1,\n"
      "d = 1 / Tp1, tau_m = Tp2 (docs/identification.md).";
  c.options = [] {
    po::options_description d = FitOptionsDescription();
    d.add_options()("input", po::value<std::string>(), "the input channel")(
        "output", po::value<std::string>(), "the output channel")("structure", po::value<std::string>(),
                                                                  "procest's names: P1D, P2DI, ...")(
        "name", po::value<std::string>(),
        "the vehicle file's section process.NAME (default INPUT_to_OUTPUT)");
    return d;
  };
  c.run = RunProcess;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

Command GyroCommand() {
  Command c;
  c.name = "gyro";
  c.summary =
      "gyro-in-the-loop models: attitude (hover: angle, 2nd order + delay) or rate (cruise: 1st order)";
  c.usage = "crossid identify gyro --mode rate|attitude --axis roll|pitch|yaw LOG... -p VEHICLE [options]";
  c.examples = {
      "crossid identify gyro --mode rate --axis roll --delay flight.log -p quad.yaml",
      "crossid identify gyro --mode rate --axis roll --delay --input setpoint flight3.log -p quad.yaml",
      "crossid identify gyro --mode attitude --axis pitch --tie-poles hover_pitch_est.log -p quad.yaml"};
  c.description =
      "hover, roll / pitch: angle = K / ((1 + tau1 s)(1 + tau2 s)) e^(-delay s) u (eqs. 3.24, 3.25),\n"
      "  with the delay estimated (--tie-poles for tau1 = tau2, --no-delay to drop it);\n"
      "hover, yaw and cruise, all axes: rate = K / (1 + tau s) u (eqs. 3.26-3.29), --delay to estimate one.\n"
      "Inputs ua / ue / ur, outputs phi / theta / r (hover) or p / q / r (cruise). Several LOGs are\n"
      "separate experiments fitted together, each with its own offset and initial state.\n"
      "--mode rate is the thesis's cruise mode, --mode attitude its hover mode (either name works).";
  c.options = [] {
    po::options_description d = FitOptionsDescription();
    d.add_options()(
        "mode", po::value<std::string>(),
        "rate (the gyro holds a rate: the thesis's cruise) or attitude (it holds an angle: hover)")(
        "axis", po::value<std::string>(), "roll, pitch or yaw")(
        "tie-poles", "hover roll / pitch: one time constant for both poles (tau1 = tau2, as Table 3.7)")(
        "delay", "first-order models: estimate a delay too")("no-delay", "hover roll / pitch: no delay")(
        "input", po::value<std::string>(),
        "the input: stick (default), setpoint (the axis's rate setpoint sp_p / sp_q / sp_r), or a channel");
    return d;
  };
  c.run = RunGyro;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

Command ThrustCommand() {
  Command c;
  c.name = "thrust";
  c.summary = "rotor thrust K_f, tau_f from throttle perturbation flights (eqs. 3.19, 3.22)";
  c.usage = "crossid identify thrust LOG... -p VEHICLE [options]";
  c.examples = {"crossid identify thrust data/flights/throttle_est.log -p quad.yaml"};
  c.description =
      "Input: the sum of the motor inputs m1 + m2 + m3 + m4; output: the total thrust from the body z\n"
      "acceleration, attitude and mass, sum f = m (g cos theta cos phi - acz). Model: sum f = K_f / (1 +\n"
      "tau_f s) sum v_i + offset. Needs vehicle.mass. Writes rotor.K_f, rotor.tau_f, std, fit.thrust.";
  c.options = [] {
    po::options_description d = FitOptionsDescription();
    d.add_options()("delay", "estimate a delay too (written as rotor.delay_f)")(
        "no-drag", "ignore vehicle.drag (eq. 3.22 as printed) even when the log has u v w")(
        "input", po::value<std::string>(), "one input channel instead of the motors' sum (e.g. uth)");
    return d;
  };
  c.run = RunThrust;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

Command YawCommand() {
  Command c;
  c.name = "yaw";
  c.summary = "reactive torque coefficient d from rudder perturbation flights (eq. 3.23)";
  c.usage = "crossid identify yaw LOG... -p VEHICLE [options]";
  c.examples = {"crossid identify yaw data/flights/rudder_est.log -p quad.yaml"};
  c.description =
      "dr/dt = (Jxx - Jyy)/Jzz p q + (d / Jzz) Omega, Omega = K_v / (1 + tau_f s) (m1 - m2 + m3 - m4 - b).\n"
      "Jxx, Jyy, Jzz, K_v and tau_f come from the vehicle file; d is the unknown, and the offset b of the\n"
      "logged differential (rotor imbalance) is estimated with each experiment's initial state.";
  c.options = FitOptionsDescription;
  c.run = RunYaw;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

}  // namespace

Command IdentifyCommand() {
  Command c;
  c.name = "identify";
  c.summary = "identify a model from logs and write it into the vehicle file";
  c.usage = "crossid identify MODEL LOG... -p VEHICLE [options]";
  c.examples = {"crossid identify gyro --mode rate --axis roll --delay flight.log -p quad.yaml",
                "crossid identify thrust throttle_est.log -p quad.yaml"};
  c.description =
      "Each model writes its own section of the vehicle file (merged, atomically), only when it succeeds.";
  c.subcommands = {TrimCommand(), ThrustCommand(),  YawCommand(),
                   GyroCommand(), ProcessCommand(), StaticCommand()};
  return c;
}

}  // namespace crossid::cli
