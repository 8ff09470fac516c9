#include "fit/experiments.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/suggest.h"
#include "dataset/timing.h"
#include "preprocess/preprocess.h"

namespace crossid {

ModelSpec SpecOf(IdentifiedModel m, bool tie) {
  const ModelKind second = tie ? ModelKind::kSecondOrderTied : ModelKind::kSecondOrder;
  switch (m) {
    case IdentifiedModel::kThrust:
      return {m, "thrust", "m1+m2+m3+m4", "thrust", "throttle", "eqs. 3.19, 3.22", ModelKind::kThrust};
    case IdentifiedModel::kYaw:
      return {m, "yaw", "m1-m2+m3-m4", "r", "rudder", "eq. 3.23", ModelKind::kYaw};
    case IdentifiedModel::kGyroHoverRoll:
      return {m, "gyro-hover-roll", "ua", "phi", "roll", "eq. 3.24", second, GyroMode::kHover};
    case IdentifiedModel::kGyroHoverPitch:
      return {m, "gyro-hover-pitch", "ue", "theta", "pitch", "eq. 3.25", second, GyroMode::kHover};
    case IdentifiedModel::kGyroHoverYaw:
      return {m, "gyro-hover-yaw", "ur", "r", "yaw", "eq. 3.26", ModelKind::kFirstOrder, GyroMode::kHover};
    case IdentifiedModel::kGyroCruiseRoll:
      return {
          m, "gyro-cruise-roll", "ua", "p", "roll", "eq. 3.27", ModelKind::kFirstOrder, GyroMode::kCruise};
    case IdentifiedModel::kGyroCruisePitch:
      return {
          m, "gyro-cruise-pitch", "ue", "q", "pitch", "eq. 3.28", ModelKind::kFirstOrder, GyroMode::kCruise};
    case IdentifiedModel::kGyroCruiseYaw:
      return {m, "gyro-cruise-yaw", "ur", "r", "yaw", "eq. 3.29", ModelKind::kFirstOrder, GyroMode::kCruise};
    case IdentifiedModel::kProcess:  // the channels and the structure are the caller's
      return {m, "process", "", "", "input", "procest", ProcessKind(ProcessStructure::kP1)};
  }
  throw Error("unknown model");
}

IdentifiedModel ParseModelName(const std::string& n) {
  std::vector<std::string> names;
  for (auto m :
       {IdentifiedModel::kThrust, IdentifiedModel::kYaw, IdentifiedModel::kGyroHoverRoll,
        IdentifiedModel::kGyroHoverPitch, IdentifiedModel::kGyroHoverYaw, IdentifiedModel::kGyroCruiseRoll,
        IdentifiedModel::kGyroCruisePitch, IdentifiedModel::kGyroCruiseYaw}) {
    if (SpecOf(m).name == n) return m;
    names.push_back(SpecOf(m).name);
  }
  throw Error(fmt::format(
      "unknown model \"{}\"{}: thrust, yaw or gyro-MODE-AXIS (gyro-hover-roll, gyro-cruise-yaw, ...)", n,
      DidYouMean(n, names)));
}

IdentifiedModel GyroModel(GyroMode mode, Axis axis) {
  const bool hover = mode == GyroMode::kHover;
  switch (axis) {
    case Axis::kRoll:
      return hover ? IdentifiedModel::kGyroHoverRoll : IdentifiedModel::kGyroCruiseRoll;
    case Axis::kPitch:
      return hover ? IdentifiedModel::kGyroHoverPitch : IdentifiedModel::kGyroCruisePitch;
    case Axis::kYaw:
      return hover ? IdentifiedModel::kGyroHoverYaw : IdentifiedModel::kGyroCruiseYaw;
  }
  throw Error("unknown axis");
}

std::optional<GyroMode> ParseGyroMode(const std::string& name) {
  for (GyroMode m : {GyroMode::kHover, GyroMode::kCruise}) {
    if (name == Name(m)) return m;
  }
  // The plain names (issue 31): the gyro holding an attitude (the thesis's hover mode, an angle
  // out) or a rate (its cruise mode).
  if (name == "attitude") return GyroMode::kHover;
  if (name == "rate") return GyroMode::kCruise;
  return std::nullopt;
}

std::optional<Axis> ParseAxis(const std::string& name) {
  for (Axis a : {Axis::kRoll, Axis::kPitch, Axis::kYaw}) {
    if (name == Name(a)) return a;
  }
  return std::nullopt;
}

std::vector<std::string> ChannelsNeeded(const ModelSpec& spec, const ExperimentOptions& o) {
  const std::string input = o.input_override.empty() ? spec.input : o.input_override;
  switch (spec.model) {
    case IdentifiedModel::kThrust:
      if (o.input_override.empty()) return {"m1", "m2", "m3", "m4", "acz", "phi", "theta"};
      return {input, "acz", "phi", "theta"};
    case IdentifiedModel::kYaw:
      return {"m1", "m2", "m3", "m4", "r", "p", "q"};
    default:
      return {input, spec.output};
  }
}

std::vector<std::string> ChannelsRead(const ModelSpec& spec, const ExperimentOptions& o) {
  std::vector<std::string> read = ChannelsNeeded(spec, o);
  if (spec.model == IdentifiedModel::kThrust) read.insert(read.end(), {"u", "v", "w"});
  // The regime check's (preprocess/regimes.h): the motors for their limits, and for a crash the body
  // rates, or only the output when it is one (a crash reaches full scale on every axis: on the real
  // Betaflight crashes p, q and r all did; each column parsed costs a long log a few percent).
  const bool rate_output = spec.output == "p" || spec.output == "q" || spec.output == "r";
  for (const char* c : {"p", "q", "r", "m1", "m2", "m3", "m4"}) {
    if (rate_output && c[0] != 'm') continue;
    if (std::find(read.begin(), read.end(), c) == read.end()) read.push_back(c);
  }
  return read;
}

namespace {

// Throws naming the log when it lacks a channel the model needs.
void CheckChannels(const Dataset& log, const ModelSpec& spec, const ExperimentOptions& o) {
  const std::string where = log.source().empty() ? "log" : log.source();
  const std::vector<std::string> need = ChannelsNeeded(spec, o);
  for (const auto& c : need) {
    if (!log.Has(c)) {
      std::vector<std::string> have;
      for (const Channel& ch : log.channels()) have.push_back(ch.name);
      throw Error(where, fmt::format("no channel {}{}: the {} model ({}) needs {}", c, DidYouMean(c, have),
                                     spec.name, spec.equation, [&] {
                                       std::string s;
                                       for (const auto& n : need) s += (s.empty() ? "" : " ") + n;
                                       return s;
                                     }()));
    }
  }
}

// The experiment's irregular stretches (preprocess/regimes.h) from the processed log `d`: its body
// rates (the experiment's output when that is one of them: the log's channel was moved there) and
// motors, and the experiment's input.
std::vector<IrregularStretch> IrregularStretchesOf(const Dataset& d, const Experiment& e,
                                                   const ModelSpec& spec) {
  RegimeSignals s;
  s.h = e.h;
  s.input = e.u;
  s.input_name = e.input_name;
  for (const char* c : {"p", "q", "r"}) {
    const Samples* v = spec.output == c ? &e.y : d.Has(c) ? &d.Get(c) : nullptr;
    if (!v || v->size() != e.u.size()) continue;
    s.rates.push_back(*v);
    s.rate_names.emplace_back(c);
  }
  if (!s.rates.empty()) s.rate_full_scale = kGyroFullScale;
  for (const char* c : {"m1", "m2", "m3", "m4"}) {
    if (!d.Has(c) || d.Get(c).size() != e.u.size()) continue;
    s.motors.push_back(d.Get(c));
    s.motor_names.emplace_back(c);
  }
  return FindIrregularStretches(s);
}

// The experiment from `sub`, the log's channels the model reads (ChannelsRead), cut and filtered.
Experiment FromChannels(Dataset sub, const ModelSpec& spec, const ExperimentOptions& o) {
  const std::string where = sub.source().empty() ? "log" : sub.source();
  const std::string input = o.input_override.empty() ? spec.input : o.input_override;
  const std::vector<std::string> need = ChannelsNeeded(spec, o);
  PreprocessOptions po;
  po.range = o.range;
  po.lowpass_hz = o.lowpass_hz;
  po.order = o.order;
  po.channels = need;
  if (!o.trims.empty()) {
    po.detrend = DetrendKind::kTrim;
    po.trims = o.trims;
  }
  // (Not `AnalyseTiming(o.range ? slice : sub)`: that conditional copies sub.)
  const TimingReport tr =
      o.range ? AnalyseTiming(sub.Slice(o.range->first, o.range->second)) : AnalyseTiming(sub);
  if (tr.gap_count) {
    throw Error(
        where, fmt::format("{} gaps in the time base (first at t = {:.3f} s): the fit needs uniform samples; "
                           "choose a window without them or resample the log onto a uniform time base",
                           tr.gap_count, tr.events.front().t));
  }
  Dataset d = Preprocess(std::move(sub), po).data;
  // The processed channels are taken, not copied (each is used once below): a channel the
  // preprocessing left as it was is still the log's samples (an array in memory: no copy at all).
  const auto take = [&d](const std::string& c) { return d.Take(c); };
  Experiment e;
  e.source = where;
  e.t0 = d.t().front();
  e.t1 = d.t().back();
  e.h = 1.0 / d.NominalRate();
  e.input_name = input;
  e.excitation = spec.excitation;
  const std::size_t n = d.size();
  switch (spec.model) {
    case IdentifiedModel::kThrust: {
      if (!(o.mass > 0))
        throw Error(where, "the thrust model needs the vehicle mass (vehicle.mass in the vehicle file)");
      if (o.input_override.empty()) {
        std::vector<double> sum(n);
        const auto &m1 = d.Get("m1"), &m2 = d.Get("m2"), &m3 = d.Get("m3"), &m4 = d.Get("m4");
        for (std::size_t k = 0; k < n; ++k) sum[k] = m1[k] + m2[k] + m3[k] + m4[k];
        e.u = std::move(sum);
      } else {
        e.u = d.Get(input);
      }
      const auto &acz = d.Get("acz"), &phi = d.Get("phi"), &theta = d.Get("theta");
      std::vector<double> y(n);
      // ERRATA eq. 3.22: the log's acz already holds dw/dt + p v - q u.
      for (std::size_t k = 0; k < n; ++k)
        y[k] = o.mass * (o.gravity * std::cos(theta[k]) * std::cos(phi[k]) - acz[k]);
      // Eq. 3.9 keeps the drag that eq. 3.22 drops: m acz = m g c c - sum f - c |v| w.
      if (o.drag > 0 && d.Has("u") && d.Has("v") && d.Has("w")) {
        const auto &u = d.Get("u"), &v = d.Get("v"), &w = d.Get("w");
        for (std::size_t k = 0; k < n; ++k) {
          const double speed = std::sqrt(u[k] * u[k] + v[k] * v[k] + w[k] * w[k]);
          if (std::isfinite(speed)) y[k] -= o.drag * speed * w[k];
        }
      }
      e.y = std::move(y);
      break;
    }
    case IdentifiedModel::kYaw: {
      const auto &m1 = d.Get("m1"), &m2 = d.Get("m2"), &m3 = d.Get("m3"), &m4 = d.Get("m4");
      const auto &p = d.Get("p"), &q = d.Get("q");
      std::vector<double> u(n), w(n);
      for (std::size_t k = 0; k < n; ++k) {
        u[k] = m1[k] - m2[k] + m3[k] - m4[k];  // eq. 3.23: sum (-1)^(i+1) v_i
        w[k] = p[k] * q[k];
      }
      e.u = std::move(u);
      e.w = std::move(w);
      e.y = take("r");
      e.input_name = "m1-m2+m3-m4";
      break;
    }
    default:
      e.u = input == spec.output ? d.Get(input) : take(input);
      e.y = take(spec.output);
  }
  e.irregular = IrregularStretchesOf(d, e, spec);
  if (o.output_shift_s != 0) {
    // Row k's output was measured at t_k + shift: the output at t_k is the logged one at t_k - shift
    // (linear between rows); the samples the shift leaves without one are dropped from the start.
    const double s = o.output_shift_s / e.h;
    const auto whole = static_cast<std::size_t>(std::floor(s));
    const double frac = s - static_cast<double>(whole);
    const std::size_t drop = whole + (frac > 0 ? 1 : 0);
    if (drop + 20 > n) {
      throw Error(where, fmt::format("--output-shift {} s leaves fewer than 20 of the {} samples",
                                     o.output_shift_s, n));
    }
    std::vector<double> y(n - drop);
    for (std::size_t k = drop; k < n; ++k) {
      const double a = e.y[k - whole], b = frac > 0 ? e.y[k - whole - 1] : a;
      y[k - drop] = a + frac * (b - a);
    }
    e.y = std::move(y);
    e.u = e.u.Sub(drop, n - drop);
    if (!e.w.empty()) e.w = e.w.Sub(drop, n - drop);
    e.t0 += static_cast<double>(drop) * e.h;
    for (IrregularStretch& st : e.irregular) {
      st.begin = st.begin > drop ? st.begin - drop : 0;
      st.end = st.end > drop ? st.end - drop : 0;
    }
    std::erase_if(e.irregular, [](const IrregularStretch& st) { return st.end <= st.begin; });
  }
  return e;
}

}  // namespace

Experiment MakeExperiment(const Dataset& log, const ModelSpec& spec, const ExperimentOptions& o) {
  CheckChannels(log, spec, o);
  // Only the channels the model reads are cut and filtered (a long log has dozens more).
  Dataset sub;
  sub.set_source(log.source());
  sub.metadata() = log.metadata();
  sub.set_t(log.t());  // shared, not copied
  for (const auto& c : ChannelsRead(spec, o))
    if (log.Has(c)) sub.AddChannel(c, log.Get(c));
  return FromChannels(std::move(sub), spec, o);
}

Experiment MakeExperiment(Dataset&& log, const ModelSpec& spec, const ExperimentOptions& o) {
  CheckChannels(log, spec, o);
  Dataset sub;
  sub.set_source(log.source());
  sub.metadata() = log.metadata();
  sub.set_t(log.Take("t"));
  for (const auto& c : ChannelsRead(spec, o))
    if (log.Has(c) && !sub.Has(c)) sub.AddChannel(c, log.Take(c));
  return FromChannels(std::move(sub), spec, o);
}

}  // namespace crossid
