#include "validate/validate.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string_view>

#include "common/error.h"
#include "common/numbers.h"
#include "dataset/channels.h"
#include "dataset/summary.h"
#include "fit/closed_loop_log.h"
#include "fit/regime_verdict.h"
#include "fit/verdict.h"
#include "flight/gyro_plant.h"
#include "flight/simulator.h"

namespace crossid {

bool IsThesisVehicle(const VehicleFile& v) {
  const YAML::Node veh = v.root["vehicle"];
  if (!veh || !veh.IsMap() || !veh["mass"] || !veh["arm_length"]) return false;
  try {
    const double m = veh["mass"].as<double>(), l = veh["arm_length"].as<double>();
    return std::abs(m - 1.37) <= 0.01 * 1.37 && std::abs(l - 0.325) <= 0.01 * 0.325;
  } catch (const YAML::Exception&) {
    return false;
  }
}

void LimitsFromVehicle(const VehicleFile& v, ValidateOptions* o) {
  const YAML::Node lim = v.root["validation"] ? v.root["validation"]["limits"] : YAML::Node();
  if (lim && lim.IsMap()) {
    const auto number = [&](const char* key) -> std::optional<double> {
      if (!lim[key]) return std::nullopt;
      double x = 0;
      try {
        x = lim[key].as<double>();
      } catch (const YAML::Exception&) {
        x = -1;
      }
      if (!(x > 0) || !std::isfinite(x))
        throw Error(v.path, fmt::format("validation.limits.{} must be a positive number", key));
      return x;
    };
    if (const auto r = number("relative")) o->relative_limit = *r;
    if (const auto r = number("rate")) o->rate_limit = *r;
    if (const auto r = number("accel")) o->accel_limit = *r;
    if (const auto r = number("angle")) o->angle_limit = *r;
    o->limit_source = "the vehicle file's validation.limits";
    return;
  }
  if (IsThesisVehicle(v)) {
    o->limit_source = "the thesis's section 3.5, for its vehicle";
    return;
  }
  o->relative_limit = kDefaultRelativeLimit;
  o->limit_source = fmt::format(
      "{:g} % of the output's range: the default for a vehicle other than the thesis's; set "
      "validation.limits "
      "in the vehicle file",
      100 * kDefaultRelativeLimit);
}

namespace {

// The 5-95 % spread: the two order statistics alone (a sort of a 10-minute log took a tenth of
// validate's time).
double Spread(std::span<const double> v) {
  if (v.size() < 10) return 0;
  std::vector<double> s(v.begin(), v.end());
  const auto hi = s.begin() + static_cast<std::ptrdiff_t>(s.size() * 95 / 100);
  const auto lo = s.begin() + static_cast<std::ptrdiff_t>(s.size() * 5 / 100);
  std::nth_element(s.begin(), hi, s.end());
  std::nth_element(s.begin(), lo, hi);
  return *hi - *lo;
}

// The experiment options ValidateModel gives a model (--input is the gyro models': a process model
// reads the channels its section names).
ExperimentOptions ExperimentOptionsOf(const ModelSpec& spec, const ValidateOptions& o) {
  ExperimentOptions eo;
  eo.range = o.range;
  eo.lowpass_hz = o.lowpass_hz;
  const IdentifiedModel id = spec.model;
  if (!o.input.empty() && id != IdentifiedModel::kThrust && id != IdentifiedModel::kYaw &&
      id != IdentifiedModel::kProcess) {
    eo.input_override = o.input == "setpoint" ? "sp_" + spec.output : o.input;
  }
  return eo;
}

// What the full-model check reads: the sticks, the start's position and heading, what it compares.
const std::vector<std::string> kFullModelInputs = {"ua", "ue", "uth", "ur", "x", "y", "z", "psi"};
const std::vector<std::string> kFullModelOutputs = {"p", "q", "r", "acx", "acy", "acz"};

// The model of a vehicle file for one model: its structure, the model and its standard deviations.
struct VehicleModel {
  ModelStructure structure;
  ProcessModel model, std;
  std::string section;
};

// A parameter's standard deviation from its group's `std` map (checked by ReadVehicle when the
// file was loaded), or NaN when the file does not give one.
double StdOf(const YAML::Node& sec, const std::string& key) {
  if (!(sec && sec.IsMap() && sec["std"] && sec["std"].IsMap() && sec["std"][key] &&
        sec["std"][key].IsScalar())) {
    return NAN;
  }
  const std::optional<double> v = ParseDouble(sec["std"][key].Scalar());
  if (!v) throw Error("internal: a std entry that ReadVehicle accepted does not parse");
  return *v;
}

// Every declared parameter's standard deviation from the section's `std` map, in a model like `m`.
ProcessModel StdsOf(const YAML::Node& sec, const ProcessModel& m) {
  std::vector<double> v;
  for (const ParameterInfo& p : DeclaredParameters(m)) v.push_back(StdOf(sec, std::string(p.name)));
  return WithParameterValues(m, v);
}

VehicleModel FromVehicle(const VehicleFile& vf, const ModelSpec& spec) {
  const Vehicle& v = vf.params;
  VehicleModel m;
  m.structure.kind = ModelKind{spec.kind.model, false};  // a tied fit's model is the untied model
  auto first = [&](const std::optional<FirstOrderRate<>>& f, const std::string& sec, const YAML::Node& node) {
    if (!f) throw Error(vf.path, fmt::format("{} is missing: identify it first (crossid identify)", sec));
    m.section = sec;
    m.model = *f;
    m.std = StdsOf(node, m.model);
  };
  const YAML::Node g = vf.root["gyro"];
  auto node = [&](const char* mode, const char* key) {
    return g && g[mode] ? g[mode][key] : YAML::Node(YAML::NodeType::Undefined);
  };
  switch (spec.model) {
    case IdentifiedModel::kGyroHoverRoll:
    case IdentifiedModel::kGyroHoverPitch: {
      const bool roll = spec.model == IdentifiedModel::kGyroHoverRoll;
      const auto& h = roll ? v.gyro_hover.roll : v.gyro_hover.pitch;
      m.section = roll ? "gyro.hover.roll" : "gyro.hover.pitch";
      if (!h)
        throw Error(vf.path,
                    fmt::format("{} is missing: identify it first (crossid identify gyro)", m.section));
      m.model = *h;
      const YAML::Node n = node("hover", roll ? "roll" : "pitch");
      m.std = StdsOf(n, m.model);
      break;
    }
    case IdentifiedModel::kGyroHoverYaw:
      first(v.gyro_hover.yaw_rate, "gyro.hover.yaw_rate", node("hover", "yaw_rate"));
      break;
    case IdentifiedModel::kGyroCruiseRoll:
      first(v.gyro_cruise.roll_rate, "gyro.cruise.roll_rate", node("cruise", "roll_rate"));
      break;
    case IdentifiedModel::kGyroCruisePitch:
      first(v.gyro_cruise.pitch_rate, "gyro.cruise.pitch_rate", node("cruise", "pitch_rate"));
      break;
    case IdentifiedModel::kGyroCruiseYaw:
      first(v.gyro_cruise.yaw_rate, "gyro.cruise.yaw_rate", node("cruise", "yaw_rate"));
      break;
    case IdentifiedModel::kThrust: {
      m.section = "rotor";
      m.model = RotorThrust<>{vf.Require(v.rotor.K_f, "rotor.K_f", "identify it first"),
                              vf.Require(v.rotor.tau_f, "rotor.tau_f"), 0.0};
      m.std = StdsOf(vf.root["rotor"], m.model);
      break;
    }
    case IdentifiedModel::kProcess: {
      m.section = spec.name;  // "process.NAME"
      const auto it = v.processes.find(spec.name.substr(std::string_view("process.").size()));
      if (it == v.processes.end())
        throw Error(vf.path,
                    fmt::format("{} is missing: identify it first (crossid identify process)", m.section));
      m.model = it->second.model;
      m.structure.kind = spec.kind;
      m.structure.estimate_delay = it->second.delay;
      m.std = StdsOf(vf.root["process"][it->first], m.model);
      break;
    }
    case IdentifiedModel::kYaw: {
      m.section = "rotor";
      if (!v.vehicle.inertia) throw Error(vf.path, "vehicle.inertia is missing");
      const Inertia& J = *v.vehicle.inertia;
      m.structure.yaw = {J.Jzz, vf.Require(v.rotor.K_v, "rotor.K_v"),
                         vf.Require(v.rotor.tau_f, "rotor.tau_f"), (J.Jxx - J.Jyy) / J.Jzz};
      m.model = YawTorque<>{vf.Require(v.rotor.d, "rotor.d", "identify it first (crossid identify yaw)"),
                            m.structure.yaw};
      m.std = StdsOf(vf.root["rotor"], m.model);
      break;
    }
  }
  return m;
}

std::string Unit(const ModelSpec& s) {
  if (s.model == IdentifiedModel::kThrust) return "N";
  if (s.model == IdentifiedModel::kProcess)
    return std::string(ChannelUnit(s.output));  // "" if not a known one
  if (s.output == "phi" || s.output == "theta") return "rad";
  return "rad/s";
}

}  // namespace

namespace {

// The input a log's models follow: its `perturbed` metadata, else its most moved stick.
std::string PerturbedAxis(const Dataset& log) {
  const std::string where = log.source().empty() ? "log" : log.source();
  std::string axis;
  if (const std::string* p = log.metadata().Find("perturbed")) axis = *p;
  if (axis.empty()) {
    double best = 0;
    for (const std::string& c : ChoiceChannels()) {
      if (!log.Has(c)) continue;
      const double s = Spread(log.Get(c));
      if (s > best) {
        best = s;
        axis = c;
      }
    }
    if (best < 0.05) throw Error(where, "no input is excited: name the model to validate");
  }
  return axis;
}

// `out` and the channels `models` read, with the full-model check's when it runs: sorted, each once.
std::vector<std::string> WithChannelsOf(std::vector<std::string> out,
                                        const std::vector<IdentifiedModel>& models,
                                        const ValidateOptions& o) {
  for (IdentifiedModel id : models)
    for (const std::string& c : ChannelsRead(SpecOf(id), ExperimentOptionsOf(SpecOf(id), o)))
      out.push_back(c);
  for (const ModelSpec& p : o.processes) {
    for (const std::string& c : ChannelsRead(p, ExperimentOptionsOf(p, o))) out.push_back(c);
    if (o.closed_loop)  // the loop's signals (a channel the log lacks is named when it is needed)
      for (const std::string& c :
           ClosedLoopChannelsRead(p, ExperimentOptionsOf(p, o), o.setpoint, o.injection))
        out.push_back(c);
  }
  if (o.full_model) {
    out.insert(out.end(), kFullModelInputs.begin(), kFullModelInputs.end());
    out.insert(out.end(), kFullModelOutputs.begin(), kFullModelOutputs.end());
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

GyroMode GyroModeOf(const Dataset& log) {
  const std::string* gm = log.metadata().Find("gyro_mode");
  return gm ? ParseGyroMode(*gm).value_or(GyroMode::kHover) : GyroMode::kHover;
}

}  // namespace

const std::vector<std::string>& ChoiceChannels() {
  static const std::vector<std::string> sticks = {"ua", "ue", "ur", "uth"};
  return sticks;
}

std::vector<std::string> ChannelsForChoice(const Dataset& sticks, const ValidateOptions& o) {
  const std::string axis = PerturbedAxis(sticks);
  const GyroMode mode = GyroModeOf(sticks);
  std::vector<IdentifiedModel> candidates;
  if (axis == "ua") candidates = {GyroModel(mode, Axis::kRoll)};
  if (axis == "ue") candidates = {GyroModel(mode, Axis::kPitch)};
  if (axis == "ur") candidates = {GyroModel(mode, Axis::kYaw), IdentifiedModel::kYaw};
  if (axis == "uth") candidates = {IdentifiedModel::kThrust};
  std::vector<std::string> out;
  if (axis == "ur" || axis == "uth") out = {"m1", "m2", "m3", "m4"};  // what ModelsForLog compares there
  out = WithChannelsOf(std::move(out), candidates, o);
  std::erase_if(out, [](const std::string& c) {
    return std::find(ChoiceChannels().begin(), ChoiceChannels().end(), c) != ChoiceChannels().end();
  });
  return out;
}

std::vector<IdentifiedModel> ModelsForLog(const Dataset& log, const Vehicle& v) {
  const std::string where = log.source().empty() ? "log" : log.source();
  const std::string axis = PerturbedAxis(log);
  const GyroMode mode = GyroModeOf(log);
  const bool motors =
      log.Has("m1") && log.Has("m2") && log.Has("m3") && log.Has("m4") && Spread(log.Get("m1")) > 1e-6;
  const bool motor_diff = motors && [&] {
    std::vector<double> d(log.size());
    for (std::size_t k = 0; k < log.size(); ++k)
      d[k] = log.Get("m1")[k] - log.Get("m2")[k] + log.Get("m3")[k] - log.Get("m4")[k];
    return Spread(d) > 0.01;
  }();
  std::vector<IdentifiedModel> out;
  if (axis == "ua") out.push_back(GyroModel(mode, Axis::kRoll));
  if (axis == "ue") out.push_back(GyroModel(mode, Axis::kPitch));
  if (axis == "ur") {
    out.push_back(GyroModel(mode, Axis::kYaw));
    if (motor_diff && v.rotor.d) out.push_back(IdentifiedModel::kYaw);
  }
  if (axis == "uth" && motors && v.rotor.K_f) out.push_back(IdentifiedModel::kThrust);
  if (out.empty())
    throw Error(where, fmt::format("no model for the perturbed input {}: name the model to validate", axis));
  return out;
}

namespace {

// The first 1 - fraction of an experiment (to fit) and the rest (to validate on).
std::pair<Experiment, Experiment> SplitHoldout(const Experiment& e, double fraction) {
  const auto cut = static_cast<std::size_t>(std::floor((1.0 - fraction) * static_cast<double>(e.y.size())));
  if (cut < 50 || e.y.size() - cut < 50)
    throw Error(e.source, "the holdout split leaves too few samples on one side");
  Experiment fit_part = e, val_part = e;
  // Each part a range of the experiment's samples, not a copy.
  const std::size_t n = e.y.size();
  fit_part.u = e.u.Sub(0, cut);
  fit_part.y = e.y.Sub(0, cut);
  if (!e.w.empty()) fit_part.w = e.w.Sub(0, cut);
  fit_part.t1 = e.t0 + static_cast<double>(cut - 1) * e.h;
  val_part.u = e.u.Sub(cut, n - cut);
  val_part.y = e.y.Sub(cut, n - cut);
  if (!e.w.empty()) val_part.w = e.w.Sub(cut, n - cut);
  val_part.t0 = e.t0 + static_cast<double>(cut) * e.h;
  // The irregular stretches on either side of the cut, in each part's samples.
  fit_part.irregular.clear();
  val_part.irregular.clear();
  for (IrregularStretch st : e.irregular) {
    if (st.begin < cut) {
      IrregularStretch a = st;
      a.end = std::min(a.end, cut);
      fit_part.irregular.push_back(a);
    }
    if (st.end > cut) {
      st.begin = st.begin > cut ? st.begin - cut : 0;
      st.end -= cut;
      val_part.irregular.push_back(st);
    }
  }
  return {std::move(fit_part), std::move(val_part)};
}

// One model of the vehicle file on one log: simulated, compared, tested, judged.
ModelValidation ValidateModel(const VehicleFile& vf, const Dataset& log, const ModelSpec& spec,
                              const ValidateOptions& o) {
  const IdentifiedModel id = spec.model;
  VehicleModel vm = FromVehicle(vf, spec);
  ExperimentOptions eo = ExperimentOptionsOf(spec, o);
  if (id == IdentifiedModel::kProcess) {  // the output read as the fit read it (identify --output-shift)
    const auto it = vf.params.processes.find(spec.name.substr(std::string_view("process.").size()));
    if (it != vf.params.processes.end()) eo.output_shift_s = it->second.output_shift;
  }
  if (id == IdentifiedModel::kThrust) {
    eo.mass = vf.Require(vf.params.vehicle.mass, "vehicle.mass");
    eo.drag = vf.params.vehicle.drag.value_or(0.0);
  }
  Experiment e = MakeExperiment(log, spec, eo);
  RequireCompleteSamples(e);  // as identify: NaN windows are refused with the stretch to cut to
  ModelValidation mv;
  mv.model = spec.name;
  mv.equation = spec.equation;
  mv.section = vm.section;
  mv.log = e.source;
  mv.estimate = vm.model;
  mv.estimate_std = vm.std;
  mv.unit = Unit(spec);
  mv.input_name = e.input_name;
  mv.output_name = spec.model == IdentifiedModel::kThrust ? "thrust" : spec.output;
  if (o.holdout > 0) {
    // Fit on the first part, validate on the rest, both from this log.
    const auto [fit_part, val_part] = SplitHoldout(e, o.holdout);
    ModelStructure s = vm.structure;
    s.kind = ModelKind{spec.kind.model, false};  // a tied fit's model is the untied model
    // As `crossid identify` is best used: a delay for every model but yaw's integrator; a process
    // model's as its structure says.
    s.estimate_delay = spec.model == IdentifiedModel::kProcess ? vm.structure.estimate_delay
                                                               : spec.model != IdentifiedModel::kYaw;
    FitOptions fo;  // no fit bar: validate judges; the user's verdict options for the residuals
    fo.confidence = o.confidence;
    fo.max_model_error = o.max_model_error;
    fo.max_relative_std = o.max_relative_std;
    const FitResult fr = FitProcessModel({fit_part}, s, fo);
    if (!fr.IsUsable())
      throw Error(e.source, "the holdout fit is not usable: " + fr.problems.front().message);
    vm.structure = s;
    vm.model = fr.model;
    mv.estimate = fr.model;
    mv.estimate_std = fr.model_std;
    mv.holdout = true;
    e = val_part;
  }
  mv.t0 = e.t0;
  mv.t1 = e.t1;
  if (o.closed_loop && id == IdentifiedModel::kProcess) {
    // Through the log's own controller from the loop's setpoint and injection; the residuals are
    // tested against that excitation, which the loop's noise does not reach.
    if (o.holdout > 0) throw Error(e.source, "--holdout does not go with the closed-loop validation");
    const ClosedLoopSignals sig = ClosedLoopSignalsOf(log, spec, o.setpoint, o.injection);
    const ClosedLoopExperiment ce = MakeClosedLoopExperiment(log, spec, eo, sig);
    const LinearLoopController c = LogLoopController(log, spec, e.h, sig);
    mv.yhat = SimulateClosedLoopWithEstimatedInitialState(ce, c, vm.model).y;
    e.u = ce.injection.empty() ? ce.reference : ce.injection;
    mv.input_name = ce.injection.empty() ? ce.reference_name : ce.injection_name;
    mv.notes.push_back(
        fmt::format("simulated through {} from {}{}", c.description, sig.setpoint,
                    sig.injection.empty() ? "" : " with " + sig.injection + " added to the command"));
  } else {
    mv.yhat = SimulateWithEstimatedInitialState(e, vm.structure, vm.model);
  }
  mv.y = e.y;
  mv.u = e.u;
  mv.w = e.w;
  mv.t.resize(e.y.size());
  for (std::size_t k = 0; k < e.y.size(); ++k) mv.t[k] = e.t0 + static_cast<double>(k) * e.h;
  double sq = 0;
  for (std::size_t k = 0; k < e.y.size(); ++k) {
    const double r = e.y[k] - mv.yhat[k];
    sq += r * r;
    mv.max_error = std::max(mv.max_error, std::abs(r));
  }
  mv.rmse = std::sqrt(sq / static_cast<double>(e.y.size()));
  mv.fit = FitPercent(e.y, mv.yhat);
  mv.min_fit = o.min_fit;
  mv.limit = o.max_error                       ? *o.max_error
             : id == IdentifiedModel::kProcess ? std::numeric_limits<double>::infinity()
             : o.relative_limit                ? *o.relative_limit * Summarise(e.y).Range()
             : mv.unit == "N"                  ? o.accel_limit * eo.mass
             : mv.unit == "rad"                ? o.angle_limit
                                               : o.rate_limit;
  mv.limit_source = o.max_error ? std::string("--max-error") : o.limit_source;
  ResidualTestOptions ro;
  ro.lags = o.lags;
  ro.confidence = o.confidence;
  ro.max_model_error = o.max_model_error;
  ro.h = e.h;
  ro.time_scale_s = TimeScale(mv.estimate);
  ro.delay_s = DelayOf(mv.estimate);
  mv.residuals = AnalyseResiduals({{e.y, mv.yhat, e.u}}, ro);
  if (o.closed_loop && id == IdentifiedModel::kProcess) ReadAsExternalExcitation(&mv.residuals);
  const ResidualAnalysis& ra = mv.residuals;
  // The verdict: the thesis's error limit (section 3.5), the residuals independent of the input
  // at the stated confidence (a model that misses the input's effect by more than the bar), the
  // parameters determined; the user's fit bar and, with --strict, whiteness, when asked for.
  if (mv.max_error > mv.limit) {
    mv.reasons.push_back(fmt::format("the error reaches {:.3g} {}, beyond the limit of {:.3g} {} ({})",
                                     mv.max_error, mv.unit, mv.limit, mv.unit, mv.limit_source));
    mv.decided_by.push_back("limit");
  }
  if (!ra.independent) {
    mv.reasons.push_back(ra.DependenceReason());
    mv.decided_by.push_back("independence");
  }
  {
    const std::vector<ParameterInfo> declared = DeclaredParameters(mv.estimate);
    const std::vector<double> values = ParameterValues(mv.estimate), stds = ParameterValues(mv.estimate_std);
    for (std::size_t i = 0; i < declared.size(); ++i) {
      if (Undetermined(declared[i], values[i], stds[i], o.max_relative_std, e.h)) {
        mv.reasons.push_back(UndeterminedReason(declared[i], values[i], stds[i], o.max_relative_std, e.h));
        mv.decided_by.push_back("determined");
      }
    }
  }
  {
    // As identify judges a fit: a crash in the flight, or saturated motors or an idle input where
    // the model does not hold (fit/regime_verdict.h); the stretches left in are notes.
    std::vector<FitProblem> regime;
    std::vector<FitWarning> left_in;
    JudgeRegimes({e}, {mv.yhat}, &regime, &left_in);
    for (const FitProblem& p : regime) {
      mv.reasons.insert(mv.reasons.begin(), p.message);
      mv.decided_by.insert(mv.decided_by.begin(), "regime");
    }
    for (const FitWarning& w : left_in) mv.notes.push_back(w.message);
  }
  if (o.min_fit && !(mv.fit >= *o.min_fit)) {
    mv.reasons.push_back(
        fmt::format("fit {:.1f} % is below the minimum {:g} % (--min-fit; {:.1f} % is "
                    "attainable with this noise)",
                    mv.fit, *o.min_fit, ra.attainable_fit));
    mv.decided_by.push_back("min-fit");
  }
  if (o.strict && !ra.white) {
    mv.reasons.push_back("the residuals are not white (strict verdict): " + ra.reading);
    mv.decided_by.push_back("whiteness");
  }
  if (mv.reasons.empty()) mv.decided_by.push_back("residuals independent, within limits");
  mv.pass = mv.reasons.empty();
  return mv;
}

// The gyro-in-the-loop plant driven by the log's recorded sticks (Figures 3.32-3.35). False, with
// a note, when the vehicle file or the log cannot give the check.
bool CheckFullModel(const VehicleFile& vf, const Dataset& log, const ValidateOptions& o, FullModelCheck* fc,
                    std::vector<std::string>* notes) {
  GyroPlantParams gp;
  try {
    gp = GyroParamsFromVehicle(vf);
  } catch (const Error& e) {
    notes->push_back(std::string("no full-model check: ") + e.reason());
    return false;
  }
  const std::string* gm = log.metadata().Find("gyro_mode");
  const GyroMode mode = gm ? ParseGyroMode(*gm).value_or(GyroMode::kHover) : GyroMode::kHover;
  Dataset d = o.range ? log.Slice(o.range->first, o.range->second) : log;
  fc->log = log.source();
  fc->mode = Name(mode);
  fc->channels = kFullModelOutputs;
  for (const auto& c : fc->channels) {
    if (!d.Has(c)) {
      notes->push_back(fmt::format("{}: no full-model check: no channel {}", log.source(), c));
      fc->channels.clear();
      break;
    }
  }
  if (fc->channels.empty()) return false;
  GyroPlant plant(gp, mode);
  plant.Reset(
      {d.Has("x") ? d.Get("x")[0] : 0, d.Has("y") ? d.Get("y")[0] : 0, d.Has("z") ? d.Get("z")[0] : 0},
      d.Has("psi") ? d.Get("psi")[0] : 0);
  fc->measured.assign(6, {});
  fc->predicted.assign(6, {});
  const auto &ua = d.Get("ua"), &ue = d.Get("ue"), &uth = d.Get("uth"), &ur = d.Get("ur");
  for (std::size_t k = 0; k < d.size(); ++k) {
    fc->t.push_back(d.t()[k]);
    const VehicleState& s = plant.state();
    const double pred[6] = {s.rate(0), s.rate(1), s.rate(2), s.accel(0), s.accel(1), s.accel(2)};
    for (int c = 0; c < 6; ++c) {
      fc->measured[static_cast<std::size_t>(c)].push_back(
          d.Get(fc->channels[static_cast<std::size_t>(c)])[k]);
      fc->predicted[static_cast<std::size_t>(c)].push_back(pred[c]);
    }
    if (k + 1 < d.size())
      plant.Step(GyroInputs{ua[k], ue[k], uth[k], ur[k]}, d.t()[k + 1] - d.t()[k], {0, 0, 0});
  }
  for (int c = 0; c < 6; ++c) {
    double sq = 0, mx = 0;
    const auto& m = fc->measured[static_cast<std::size_t>(c)];
    const auto& p = fc->predicted[static_cast<std::size_t>(c)];
    for (std::size_t k = 0; k < m.size(); ++k) {
      if (!std::isfinite(m[k])) continue;
      sq += (m[k] - p[k]) * (m[k] - p[k]);
      mx = std::max(mx, std::abs(m[k] - p[k]));
    }
    const double lim = o.relative_limit ? *o.relative_limit * Summarise(m).Range()
                       : c < 3          ? o.rate_limit
                                        : o.accel_limit;
    fc->rmse.push_back(std::sqrt(sq / static_cast<double>(m.size())));
    fc->max_error.push_back(mx);
    fc->limit.push_back(lim);
    if (mx > lim) {
      fc->pass = false;
      fc->reasons.push_back(fmt::format("{} error reaches {:.3g}, beyond +-{:.3g} {}",
                                        fc->channels[static_cast<std::size_t>(c)], mx, lim,
                                        c < 3 ? "rad/s" : "m/s^2"));
    }
  }
  return true;
}

}  // namespace

std::vector<std::string> ChannelsValidated(const ValidateOptions& o) {
  std::vector<IdentifiedModel> models = o.models;
  std::vector<std::string> out;
  if (models.empty() && o.processes.empty()) {
    for (IdentifiedModel id :
         {IdentifiedModel::kThrust, IdentifiedModel::kYaw, IdentifiedModel::kGyroHoverRoll,
          IdentifiedModel::kGyroHoverPitch, IdentifiedModel::kGyroHoverYaw, IdentifiedModel::kGyroCruiseRoll,
          IdentifiedModel::kGyroCruisePitch, IdentifiedModel::kGyroCruiseYaw})
      models.push_back(id);
    out = {"ua", "ue", "ur", "uth", "m1", "m2", "m3", "m4"};  // what ModelsForLog compares
  }
  return WithChannelsOf(std::move(out), models, o);
}

LogReadResult ReadLogForValidation(const std::string& path, const ValidateOptions& o, bool skip_bad_lines) {
  LogReadOptions opt;
  opt.skip_bad_lines = skip_bad_lines;
  const bool named = !o.models.empty() || !o.processes.empty();
  opt.columns = named ? ChannelsValidated(o) : ChoiceChannels();
  LogReadResult first = ReadLog(path, opt);
  if (named) return first;
  opt.columns = ChannelsForChoice(first.data, o);
  if (opt.columns.empty()) return first;
  LogReadResult rest = ReadLog(path, opt);
  if (rest.data.t() != first.data.t()) {
    opt.columns = ChannelsValidated(o);
    return ReadLog(path, opt);
  }
  for (Channel& c : first.data.mutable_channels())
    if (!rest.data.Has(c.name)) rest.data.AddChannel(c.name, std::move(c.values));
  return rest;
}

ModelSpec ProcessSpec(const VehicleFile& vf, const std::string& name) {
  const auto it = vf.params.processes.find(name);
  if (it == vf.params.processes.end()) {
    std::string known;
    for (const auto& [n, p] : vf.params.processes) known += (known.empty() ? "process." : ", process.") + n;
    throw Error(vf.path, fmt::format("process.{} is missing: identify it first (crossid identify process){}",
                                     name, known.empty() ? "" : "; the file has " + known));
  }
  const ProcessSectionModel& p = it->second;
  ModelSpec spec = SpecOf(IdentifiedModel::kProcess);
  spec.name = "process." + name;
  spec.input = p.input;
  spec.output = p.output;
  spec.excitation = p.input;
  spec.equation = p.structure;
  bool delay = false;
  spec.kind = ProcessKind(*ParseProcessStructure(p.structure, &delay));  // checked when the file was read
  return spec;
}

ValidationReport Validate(const VehicleFile& vf, const std::vector<Dataset>& logs, const ValidateOptions& o) {
  ValidationReport rep;
  for (const Dataset& log : logs) {
    std::vector<ModelSpec> specs;
    const bool named = !o.models.empty() || !o.processes.empty();
    for (IdentifiedModel id : named ? o.models : ModelsForLog(log, vf.params)) specs.push_back(SpecOf(id));
    specs.insert(specs.end(), o.processes.begin(), o.processes.end());
    for (const ModelSpec& spec : specs) {
      ModelValidation mv = ValidateModel(vf, log, spec, o);
      rep.pass = rep.pass && mv.pass;
      rep.models.push_back(std::move(mv));
    }
    if (o.full_model && log.Has("ua") && log.Has("ue") && log.Has("uth") && log.Has("ur")) {
      FullModelCheck fc;
      if (CheckFullModel(vf, log, o, &fc, &rep.notes)) {
        rep.pass = rep.pass && fc.pass;
        rep.full.push_back(std::move(fc));
      }
    }
  }
  return rep;
}

}  // namespace crossid
