#include "tune/verify.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "frequency/response.h"

namespace crossid {

VehicleFile WithGains(const VehicleFile& vehicle, const ControlGains& g) {
  VehicleFile v = vehicle;
  LoopGains& t = v.params.control.tuned;
  t.roll = FileUnits(AutopilotLoop::kRoll, g.roll);
  t.pitch = FileUnits(AutopilotLoop::kPitch, g.pitch);
  t.heading = FileUnits(AutopilotLoop::kHeading, g.heading);
  t.x = g.x;
  t.y = g.y;
  return v;
}

FrequencyResponseEstimate MeasureLoopAtPlantInput(std::span<const double> u, std::span<const double> v,
                                                  double rate_hz, double f_max_hz) {
  if (u.size() != v.size()) throw Error("the controller's output and the plant's input differ in length");
  std::vector<double> d(u.size());
  for (std::size_t k = 0; k < u.size(); ++k) d[k] = v[k] - u[k];
  CompositeOptions co;
  co.f_max_hz = f_max_hz;
  // L = -H(d -> u) / H(d -> u + d): the injection is the one input the loop's noise does not reach.
  FrequencyResponseEstimate l = ClosedLoopResponse(CompositeFrequencyResponse({{d, v}}, rate_hz, co),
                                                   CompositeFrequencyResponse({{d, u}}, rate_hz, co));
  for (auto& h : l.h) h = -h;
  return l;
}

FlightCheck CheckInFlightCore(const VehicleFile& vehicle, const ControlGains& gains, AutopilotLoop loop,
                              const LoopFigures& figures, const FlightCheckOptions& o) {
  const LoopMargins& predicted = figures.margins;
  const bool position = IsPositionLoop(loop);
  const double limit = position ? 3.0 : 0.5;  // Autopilot's output limits
  SimOptions s;
  s.scenario = position ? Scenario::kPositionSweep : Scenario::kAttitudeSweep;
  s.sweep_loop = AutopilotLoopName(loop);
  s.gyro_mode = o.mode;
  s.plant = o.plant;
  s.seed = o.seed;
  s.rate_hz = o.rate_hz;
  s.wind = DefaultWind();
  s.tuned_gains = true;
  s.sweep_amplitude =
      std::clamp(5 * (std::isfinite(figures.command_noise_rms) ? figures.command_noise_rms : 0.0),
                 0.05 * limit, 0.25 * limit);
  const SimResult r = Simulate(WithGains(vehicle, gains), s);
  FlightCheck c;
  c.scenario =
      fmt::format("{} --loop {}, amplitude {:.3g} ({} plant, seed {})", ScenarioName(s.scenario),
                  s.sweep_loop, s.sweep_amplitude, o.plant == PlantKind::kGyro ? "gyro" : "full", o.seed);
  c.predicted = predicted;
  if (r.summary.diverged) {
    c.diverged = true;
    c.why = "the flight diverged";
    return c;
  }
  const double t1 = position ? 210 : 130;
  const Dataset d = r.log.Slice(10, t1);
  static const char* const kChannels[5][2] = {
      {"ctl_ua", "ua"}, {"ctl_ue", "ue"}, {"ctl_ur", "ur"}, {"ctl_an", "acc_n"}, {"ctl_ae", "acc_e"}};
  const auto& ch = kChannels[static_cast<int>(loop)];
  const FrequencyResponseEstimate l =
      MeasureLoopAtPlantInput(d.Get(ch[0]), d.Get(ch[1]), o.rate_hz, position ? 3.0 : 0.4 * o.rate_hz);
  c.measured = BrokenLoopMargins(l, o.min_coherence);
  const LoopMargins& m = c.measured;
  std::vector<std::string> off;
  const auto check = [&off](const char* what, double meas, double err, double pred, double allow,
                            const char* unit) {
    if (!std::isfinite(meas) || !std::isfinite(pred)) return;
    const double e = std::isfinite(err) ? err : 0.0;
    if (std::abs(meas - pred) > 3 * e + allow)
      off.push_back(fmt::format("{} {:.3g} {} measured, {:.3g} predicted (+- {:.2g})", what, meas, unit, pred,
                                3 * e + allow));
  };
  if (!std::isfinite(m.crossover_hz) || !std::isfinite(m.phase_margin_deg)) {
    c.why = "the flight's coherent band holds no crossover: " + m.note;
    return c;
  }
  check("crossover", m.crossover_hz, m.crossover_error_hz, predicted.crossover_hz,
        0.1 * predicted.crossover_hz, "Hz");
  check("phase margin", m.phase_margin_deg, m.phase_margin_error_deg, predicted.phase_margin_deg, 5.0, "deg");
  check("gain margin", m.gain_margin_db, m.gain_margin_error_db, predicted.gain_margin_db, 2.0, "dB");
  c.agree = off.empty();
  if (!c.agree) {
    for (const auto& s2 : off) c.why += (c.why.empty() ? "" : "; ") + s2;
  }
  return c;
}

HoldScore FlyPositionHold(const VehicleFile& vehicle, const ControlGains& gains, GyroMode mode,
                          PlantKind plant, std::uint64_t seed, double wind_ms) {
  SimOptions s;
  s.scenario = Scenario::kPositionHold;
  s.gyro_mode = mode;
  s.plant = plant;
  s.seed = seed;
  s.wind = DefaultWind();
  s.wind.mean = s.wind.mean.normalized() * wind_ms;
  s.tuned_gains = true;
  const SimResult r = Simulate(WithGains(vehicle, gains), s);
  HoldScore h{r.summary.max_position_error_m, r.summary.rms_position_error_m, r.summary.diverged, {}, {}, {}};
  const auto& t = r.log.t();
  const auto &x = r.log.Get("x"), &y = r.log.Get("y"), &rx = r.log.Get("ref_x"), &ry = r.log.Get("ref_y");
  const GyroPlantParams gp = GyroParamsFromVehicle(vehicle);
  const auto &ua = r.log.Get("ctl_ua"), &ue = r.log.Get("ctl_ue");
  std::size_t on = 0, at_limit = 0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (!std::isfinite(rx[k]) || !std::isfinite(ua[k])) continue;
    ++on;
    if (std::abs(ua[k] - gp.ua0) > 0.499 || std::abs(ue[k] - gp.ue0) > 0.499) ++at_limit;
  }
  h.saturated = on ? static_cast<double>(at_limit) / static_cast<double>(on) : 0.0;
  const auto every = static_cast<std::size_t>(std::max(1.0, std::round(0.1 * s.rate_hz)));
  for (std::size_t k = 0; k < t.size(); k += every) {
    if (!std::isfinite(rx[k])) continue;
    h.t.push_back(t[k]);
    h.north_m.push_back(x[k] - rx[k]);
    h.east_m.push_back(y[k] - ry[k]);
  }
  return h;
}

}  // namespace crossid
