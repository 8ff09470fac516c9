#include "tune/autopilot_loops.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>

#include "common/error.h"
#include "flight/environment.h"
#include "flight/simulator.h"

namespace crossid {
namespace {

using C = std::complex<double>;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTableToSi = (180.0 / std::numbers::pi) / 500.0;  // AttitudeGainsFromTable's factor

AttitudeLoop AttitudeOf(AutopilotLoop loop) {
  switch (loop) {
    case AutopilotLoop::kRoll:
    case AutopilotLoop::kY:  // the east acceleration is the roll angle's
      return AttitudeLoop::kRoll;
    case AutopilotLoop::kPitch:
    case AutopilotLoop::kX:
      return AttitudeLoop::kPitch;
    case AutopilotLoop::kHeading:
      break;
  }
  return AttitudeLoop::kHeading;
}

std::string RateSection(GyroMode mode, AttitudeLoop a) {
  if (mode == GyroMode::kHover) return "gyro.hover.yaw_rate";
  return fmt::format("gyro.cruise.{}_rate", a == AttitudeLoop::kRoll    ? "roll"
                                            : a == AttitudeLoop::kPitch ? "pitch"
                                                                        : "yaw");
}

// The PID of Autopilot::Update per unit gain at z = e^{jwT}: the integral's ki T / (1 - z^-1) and the
// reference's difference (1 - z^-1) / T.
C IntegralOf(double w, double T) { return T / (1.0 - std::exp(C(0.0, -w * T))); }
// The reference's rate as Autopilot::Update forms it: differenced, then the first-order filter
// a / (1 - (1 - a) z^-1), a = T / (kReferenceRateTau + T).
C DifferenceOf(double w, double T) {
  const C zi = std::exp(C(0.0, -w * T));
  const double a = T / (kReferenceRateTau + T);
  return (1.0 - zi) / T * a / (1.0 - (1.0 - a) * zi);
}

// The attitude loop around one rate model: L, R per unit kp, kd, ki and the plant's angle.
LoopBasisPoint AttitudePoint(const AttitudePlant& plant, double w) {
  const double T = plant.interval();
  const AttitudePlantResponse p = plant.At(w);
  const C i = IntegralOf(w, T);
  return {{p.angle, p.rate, i * p.angle},
          {p.angle, DifferenceOf(w, T) * p.angle, i * p.angle},
          p.angle,
          {1.0, 1.0, i}};
}

// The closed attitude loop reference -> angle with the given gains.
C AttitudeClosed(const AttitudePlant& plant, const PidGains& g, double w) {
  const LoopBasisPoint b = AttitudePoint(plant, w);
  const C l = g.kp * b.L[0] + g.kd * b.L[1] + g.ki * b.L[2];
  return (g.kp * b.R[0] + g.kd * b.R[1] + g.ki * b.R[2]) / (1.0 + l);
}

// The position loop per unit kp, kd, ki around an acceleration response a(w) per unit command.
LoopBasisPoint PositionPoint(C a, double w, double T) {
  const C s(0.0, w);
  const C x = a / (s * s), v = a / s, i = IntegralOf(w, T);
  return {{x, v, i * x}, {x, 0.0, i * x}, x, {1.0, 1.0, i}};
}

// The INS's noise the loops read (the flight core's sensors, docs/flight-core.md): kp and ki on the
// angle (position), kd on the measured rate (velocity).
LoopSensors AttitudeSensors() {
  const SensorOptions o;
  return {{0, 1, 0}, {o.angle_noise, o.rate_noise}, {"angle", "rate"}};
}
LoopSensors PositionSensors() {
  const SensorOptions o;
  return {{0, 1, 0}, {o.gps_noise, o.velocity_noise}, {"position", "velocity"}};
}

std::vector<double> ParamsOf(const FirstOrderRate<>& m) { return {m.K, m.tau, m.delay}; }
std::vector<double> ParamsOf(const GyroHover<>& m) { return {m.K, m.tau1, m.tau2, m.delay}; }

}  // namespace

AutopilotLoop ParseAutopilotLoop(const std::string& name) {
  if (name == "roll") return AutopilotLoop::kRoll;
  if (name == "pitch") return AutopilotLoop::kPitch;
  if (name == "heading" || name == "yaw") return AutopilotLoop::kHeading;
  if (name == "x") return AutopilotLoop::kX;
  if (name == "y") return AutopilotLoop::kY;
  throw Error(fmt::format("unknown loop \"{}\": use roll, pitch, heading, x or y", name));
}

const char* AutopilotLoopName(AutopilotLoop loop) {
  switch (loop) {
    case AutopilotLoop::kRoll:
      return "roll";
    case AutopilotLoop::kPitch:
      return "pitch";
    case AutopilotLoop::kHeading:
      return "heading";
    case AutopilotLoop::kX:
      return "x";
    case AutopilotLoop::kY:
      break;
  }
  return "y";
}

bool IsPositionLoop(AutopilotLoop loop) { return loop == AutopilotLoop::kX || loop == AutopilotLoop::kY; }

std::vector<double> SectionStd(const YAML::Node& root, const std::string& dotted,
                               const std::vector<std::string>& names) {
  YAML::Node n = YAML::Clone(root);
  for (const std::string& key : SplitDottedKey(dotted)) {
    if (!n.IsMap() || !n[key]) return std::vector<double>(names.size(), 0.0);
    n = n[key];
  }
  std::vector<double> s(names.size(), 0.0);
  if (!n.IsMap() || !n["std"] || !n["std"].IsMap()) return s;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const YAML::Node v = n["std"][names[i]];
    double x = 0;
    if (v && v.IsScalar() && YAML::convert<double>::decode(v, x) && std::isfinite(x) && x > 0) s[i] = x;
  }
  return s;
}

void SetLoopGains(ControlGains* g, AutopilotLoop loop, const PidGains& p) {
  switch (loop) {
    case AutopilotLoop::kRoll:
      g->roll = p;
      return;
    case AutopilotLoop::kPitch:
      g->pitch = p;
      return;
    case AutopilotLoop::kHeading:
      g->heading = p;
      return;
    case AutopilotLoop::kX:
      g->x = p;
      return;
    case AutopilotLoop::kY:
      g->y = p;
      return;
  }
}

const PidGains& LoopGainsOf(const ControlGains& g, AutopilotLoop loop) {
  switch (loop) {
    case AutopilotLoop::kRoll:
      return g.roll;
    case AutopilotLoop::kPitch:
      return g.pitch;
    case AutopilotLoop::kHeading:
      return g.heading;
    case AutopilotLoop::kX:
      return g.x;
    case AutopilotLoop::kY:
      break;
  }
  return g.y;
}

PidGains FileUnits(AutopilotLoop loop, const PidGains& si) {
  if (IsPositionLoop(loop)) return si;
  return {si.kp / kTableToSi, si.kd / kTableToSi, si.ki / kTableToSi};
}

TuneProblem AutopilotTuneProblem(const VehicleFile& v, AutopilotLoop loop, const ControlGains& gains,
                                 const AutopilotTuneOptions& o) {
  const GyroPlantParams gp = GyroParamsFromVehicle(v);
  const double T = 1.0 / o.rate_hz;
  const AttitudeLoop att = AttitudeOf(loop);
  TuneProblem pr;
  pr.name = AutopilotLoopName(loop);
  pr.gain_names = {"kp", "kd", "ki"};
  const PidGains& g0 = LoopGainsOf(gains, loop);
  pr.start = {g0.kp, g0.kd, g0.ki};
  pr.free = {g0.kp > 0, g0.kd > 0, g0.ki > 0};
  pr.proportional = 0;
  pr.integral = 2;
  const bool hover_angle = o.mode == GyroMode::kHover && att != AttitudeLoop::kHeading;
  if (!IsPositionLoop(loop) || !hover_angle) {
    // The rate model the loop (or the position loop's attitude loop) closes around.
    const FirstOrderRate<>* rate = nullptr;
    try {
      rate = &LoopRateModel(gp, o.mode, att);
    } catch (const Error& e) {
      throw Error(v.path, e.what());
    }
    const std::string section = RateSection(o.mode, att);
    if (rate->K == 0) throw Error(v.path, fmt::format("{} is missing: identify it before tuning", section));
    pr.plant_names = {"K", "tau", "delay"};
    pr.plant = ParamsOf(*rate);
    pr.plant_std = SectionStd(v.root, section, pr.plant_names);
    pr.plant_min = {-kInf, 0.0, 0.0};
    pr.plant_extra = {0.0, 0.0, o.extra_delay_s};
    if (!IsPositionLoop(loop)) {
      pr.make = [rate_hz = o.rate_hz](const std::vector<double>& p, const std::string& name) {
        auto plant = std::make_shared<AttitudePlant>(FirstOrderRate<>{p[0], p[1], p[2]}, rate_hz);
        return LoopSample(
            name, [plant](double w) { return AttitudePoint(*plant, w); }, plant->interval(), 3, 0.005,
            AttitudeSensors());
      };
      pr.output_limit = 0.5;  // Autopilot's attitude PIDs: +-0.5 about the trim
      pr.f_min_hz = 0.05;
      pr.f_max_hz = 0.25 * o.rate_hz;
      pr.f_max_reason = "a quarter of the loop rate";
      return pr;
    }
    const PidGains inner =
        LoopGainsOf(gains, att == AttitudeLoop::kRoll ? AutopilotLoop::kRoll : AutopilotLoop::kPitch);
    pr.make = [rate_hz = o.rate_hz, inner, T](const std::vector<double>& p, const std::string& name) {
      auto plant = std::make_shared<AttitudePlant>(FirstOrderRate<>{p[0], p[1], p[2]}, rate_hz);
      return LoopSample(
          name, [plant, inner, T](double w) { return PositionPoint(AttitudeClosed(*plant, inner, w), w, T); },
          T, 3, 0.001, PositionSensors(), 60);
    };
    pr.output_limit = 3.0;  // Autopilot's position PIDs: +-3 m/s^2
    // The attitude loop's own crossover bounds the position loop's: a third of it keeps them apart.
    const auto plant = std::make_shared<AttitudePlant>(*rate, o.rate_hz);
    const LoopSample inner_loop(
        "estimate", [plant](double w) { return AttitudePoint(*plant, w); }, T, 3, 0.005);
    const LoopFigures f = FiguresOf(inner_loop, {inner.kp, inner.kd, inner.ki}, false);
    if (!f.stable)
      throw Error(v.path, fmt::format("the {} loop is not stable with its gains: tune it before the {} loop",
                                      AttitudeLoopName(att), pr.name));
    pr.f_min_hz = 0.005;
    pr.f_max_hz = f.margins.crossover_hz / 3;
    pr.f_max_reason = fmt::format("a third of the {} loop's crossover", AttitudeLoopName(att));
    return pr;
  }
  // Hover mode: the gyro's closed attitude loop through the autopilot's inverse static gain.
  const GyroHover<>& h = att == AttitudeLoop::kRoll ? gp.hover_roll : gp.hover_pitch;
  const std::string section = att == AttitudeLoop::kRoll ? "gyro.hover.roll" : "gyro.hover.pitch";
  if (h.K == 0) throw Error(v.path, fmt::format("{} is missing: identify it before tuning", section));
  pr.plant_names = {"K", "tau1", "tau2", "delay"};
  pr.plant = ParamsOf(h);
  pr.plant_std = SectionStd(v.root, section, pr.plant_names);
  pr.plant_min = {-kInf, 0.0, 0.0, 0.0};
  pr.plant_extra = {0.0, 0.0, 0.0, o.extra_delay_s};
  const double k_used = h.K;  // what the autopilot divides by
  pr.make = [T, k_used](const std::vector<double>& p, const std::string& name) {
    return LoopSample(
        name,
        [p, T, k_used](double w) {
          const C s(0.0, w);
          const C hold = w * T > 1e-9 ? (1.0 - std::exp(-s * T)) / (s * T) : C(1.0);
          const C a = p[0] / k_used * std::exp(-s * p[3]) / ((p[1] * s + 1.0) * (p[2] * s + 1.0)) * hold;
          return PositionPoint(a, w, T);
        },
        T, 3, 0.001, PositionSensors(), 60);
  };
  pr.output_limit = 3.0;
  pr.f_min_hz = 0.005;
  pr.f_max_hz = 1.0 / (2 * std::numbers::pi * (h.tau1 + h.tau2 + h.delay));
  pr.f_max_reason = "the hover attitude response's bandwidth";
  return pr;
}

}  // namespace crossid
