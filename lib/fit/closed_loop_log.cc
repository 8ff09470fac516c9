#include "fit/closed_loop_log.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "common/error.h"
#include "controller/px4_rate.h"

namespace crossid {

int ProcessAxis(const std::string& input, const std::string& output) {
  static const char* const kCommand[] = {"ctl_roll", "ctl_pitch", "ctl_yaw"};
  static const char* const kRate[] = {"p", "q", "r"};
  static const char* const kRaw[] = {"sid_p", "sid_q", "sid_r"};
  for (const std::string& ch : {input, output}) {
    for (int a = 0; a < 3; ++a)
      if (ch == kCommand[a] || ch == kRate[a] || ch == kRaw[a]) return a;
  }
  return -1;
}

bool IsAttitudeTarget(const std::string& channel) {
  return channel == "ref_phi" || channel == "ref_theta" || channel == "ref_psi";
}

bool MixerSweepOf(const Metadata& md, int axis) {
  const std::string* s = md.Find("systemid");
  if (!s) return false;
  const std::size_t at = s->find("SID_AXIS ");
  if (at == std::string::npos) return false;
  return std::atoi(s->c_str() + at + 9) == 10 + axis;
}

ClosedLoopSignals ClosedLoopSignalsOf(const Dataset& log, const ModelSpec& spec,
                                      const std::optional<std::string>& setpoint,
                                      const std::optional<std::string>& injection) {
  const int axis = ProcessAxis(spec.input, spec.output);
  if (axis < 0)
    throw Error(
        fmt::format("the closed loop's axis of {} -> {} is not known (the mixer's ctl_roll, ctl_pitch or "
                    "ctl_yaw, or the body rate p, q, r)",
                    spec.input, spec.output));
  static const char* const kSetpoint[] = {"sp_p", "sp_q", "sp_r"};
  ClosedLoopSignals s;
  s.setpoint = setpoint ? *setpoint : kSetpoint[axis];
  if (injection) {
    s.injection = *injection == "none" ? "" : *injection;
  } else if (MixerSweepOf(log.metadata(), axis)) {
    s.injection = "sid_targ";
  }
  for (const std::string& ch : {s.setpoint, s.injection}) {
    if (!ch.empty() && (ch == spec.input || ch == spec.output))
      throw Error(
          fmt::format("the loop's setpoint and injection must be other channels than its input and "
                      "output ({})",
                      ch));
  }
  return s;
}

std::vector<std::string> ClosedLoopChannelsRead(const ModelSpec& spec, const ExperimentOptions& options,
                                                const std::optional<std::string>& setpoint,
                                                const std::optional<std::string>& injection) {
  static const char* const kSetpoint[] = {"sp_p", "sp_q", "sp_r"};
  std::vector<std::string> out = ChannelsRead(spec, options);
  const int axis = ProcessAxis(spec.input, spec.output);
  if (setpoint) out.push_back(*setpoint);
  if (!setpoint && axis >= 0) out.push_back(kSetpoint[axis]);
  out.push_back(injection && *injection != "none" ? *injection : "sid_targ");
  for (const char* throttle : {"sp_thrust", "uth"}) out.emplace_back(throttle);  // LogLoopController's
  return out;
}

ClosedLoopExperiment MakeClosedLoopExperiment(const Dataset& log, const ModelSpec& spec,
                                              const ExperimentOptions& options, const ClosedLoopSignals& s) {
  ClosedLoopExperiment e;
  e.data = MakeExperiment(log, spec, options);
  ExperimentOptions ro = options;
  ro.trims.clear();
  ro.input_override = s.setpoint;
  e.reference = MakeExperiment(log, spec, ro).u;
  e.reference_name = s.setpoint;
  if (!s.injection.empty()) {
    ro.input_override = s.injection;
    e.injection = MakeExperiment(log, spec, ro).u;
    e.injection_name = s.injection;
  }
  return e;
}

ArduPilotRateGains LogRateGains(const Dataset& log, int axis) {
  return ArduPilotRateGainsFromParameters(ArduPilotParametersOfHeader(log.metadata().entries()), axis,
                                          log.source());
}

double MedianOf(const Dataset& log, const char* channel, double fallback) {
  if (!log.Has(channel)) return fallback;
  std::vector<double> v;
  for (double x : log.Get(channel))
    if (std::isfinite(x)) v.push_back(x);
  if (v.empty()) return fallback;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

LinearLoopController LogLoopController(const Dataset& log, const ModelSpec& spec, double h,
                                       const ClosedLoopSignals& s) {
  const int axis = ProcessAxis(spec.input, spec.output);
  if (axis < 0) throw Error(log.source(), "the closed loop's axis is not known");
  const auto& md = log.metadata().entries();
  if (!ArduPilotParametersOfHeader(md).empty())
    return ArduPilotRateLoop(LogRateGains(log, axis), h, s.attitude_loop());
  const std::vector<std::pair<std::string, std::string>> bf = BetaflightHeadersOfMetadata(md);
  if (bf.size() > 1) {
    if (s.attitude_loop())
      throw Error(log.source(),
                  "Betaflight's level modes are not modelled: give the rate target as the loop's "
                  "reference (sp_p, sp_q, sp_r)");
    const BetaflightRateConfig c = BetaflightRateConfigFromHeaders(bf, log.source());
    // The operating point of what is not linear: the flight's median throttles (the mixer's, setpoint[3]
    // / 1000, for the dynamic lowpass; the RX's, rcCommand[3], for TPA).
    const double mixer = MedianOf(log, "sp_thrust", 0.5), rc = 1500 + 500 * MedianOf(log, "uth", 0.0);
    return BetaflightRateLoop(c, axis, mixer, rc);
  }
  const std::vector<std::pair<std::string, double>> px4 = Px4ParametersOfHeader(md);
  if (!px4.empty()) {
    const Px4RateGains g = Px4RateGainsFromParameters(px4, axis, log.source());
    // The loop at the gyro's rate (IMU_GYRO_RATEMAX) where the log's interval is a whole number of its
    // loops; else at the log's interval (a log imported at the loop's rate, --rate, runs it as flown).
    const double loops = g.loop_hz * h;
    if (g.loop_hz > 0 && loops >= 1.5 && std::abs(loops - std::round(loops)) < 1e-6) {
      LinearLoopController c = Px4RateLoop(g, 1 / g.loop_hz, s.attitude_loop());
      c.description += fmt::format(", at {:g} Hz", g.loop_hz);
      return c;
    }
    LinearLoopController c = Px4RateLoop(g, h, s.attitude_loop());
    c.description +=
        g.loop_hz > 0
            ? fmt::format(
                  ", at the log's {:.4g} Hz (the firmware's {:g} Hz is not a whole number of loops a sample)",
                  1 / h, g.loop_hz)
            : fmt::format(", at the log's {:.4g} Hz", 1 / h);
    return c;
  }
  throw Error(log.source(),
              "the log carries no controller crossid models: ArduPilot's ATC_ parameters (crossid "
              "import of a DataFlash log), Betaflight 4.2's header (of a blackbox log) or PX4's MC_ "
              "parameters (of a ULog, or ulog2csv files with their parameters.octave)");
}

}  // namespace crossid
