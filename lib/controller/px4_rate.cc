#include "controller/px4_rate.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include "common/error.h"

namespace crossid {
namespace {

const char* const kRateName[] = {"ROLLRATE", "PITCHRATE", "YAWRATE"};
const char* const kIntLim[] = {"MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM"};
const char* const kAngleP[] = {"MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P"};
const char* const kAxis[] = {"roll", "pitch", "yaw"};

// PX4's LowPassFilter2p (a 2nd-order Butterworth by the bilinear transform, prewarped at the cutoff),
// coefficients for a sample rate fs: b0 b1 b2 a1 a2.
struct Biquad {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};
Biquad Butterworth2(double fs, double fc) {
  Biquad q;
  if (!(fc > 0) || !(fs > 0) || fc >= fs / 2) return q;  // none (PX4 disables a cutoff at or past Nyquist)
  const double ohm = std::tan(std::numbers::pi * fc / fs);
  const double c = 1 + 2 * std::cos(std::numbers::pi / 4) * ohm + ohm * ohm;
  q.b0 = ohm * ohm / c;
  q.b1 = 2 * q.b0;
  q.b2 = q.b0;
  q.a1 = 2 * (ohm * ohm - 1) / c;
  q.a2 = (1 - 2 * std::cos(std::numbers::pi / 4) * ohm + ohm * ohm) / c;
  return q;
}

// The loop of Px4RateLoop: x = [last rate, integrator, z1, z2] (+ [attitude, the last rate] first with
// the attitude loop, the trapezoid of the measured rate as ArduPilotRateLoop's).
class Px4Loop : public LoopStep {
 public:
  Px4Loop(const Px4RateGains& g, double h, bool attitude) : g_(g), h_(h), attitude_(attitude) {}
  int states() const override { return attitude_ ? 6 : 4; }
  int free_states() const override { return attitude_ ? 2 : 1; }
  std::vector<std::string> free_state_names() const override {
    if (attitude_) return {"integrator0", "attitude0"};
    return {"integrator0"};
  }
  // The first loop starts the derivative from the rate it reads (no kick), the integrator as given.
  void Start(double, double y0, const double* free, double* x) const override {
    const int o = attitude_ ? 2 : 0;
    if (attitude_) {
      x[0] = free[1];
      x[1] = y0;
    }
    x[o + 0] = y0;
    x[o + 1] = free[0];
    x[o + 2] = 0;
    x[o + 3] = 0;
  }
  double Step(double* x, double r, double y) const override {
    const int o = attitude_ ? 2 : 0;
    double sp = r;
    if (attitude_) {
      x[0] += h_ * 0.5 * (y + x[1]);
      x[1] = y;
      sp = g_.angle_P * (r - x[0]);
    }
    Px4RateState s{x[o + 0], x[o + 1], x[o + 2], x[o + 3], false};
    const Px4RateTerms t = StepPx4Rate(g_, h_, sp, y, true, &s);
    x[o + 0] = s.last_rate;
    x[o + 1] = s.integrator;
    x[o + 2] = s.z1;
    x[o + 3] = s.z2;
    return t.out;
  }

 private:
  Px4RateGains g_;
  double h_;
  bool attitude_;
};

}  // namespace

std::string Px4RateParameter(int axis, const char* gain) {
  const int a = std::clamp(axis, 0, 2);
  if (std::string(gain) == "INT_LIM") return kIntLim[a];
  return fmt::format("MC_{}_{}", kRateName[a], gain);
}

bool IsPx4ControllerParameter(const std::string& n) {
  if (n == "IMU_DGYRO_CUTOFF" || n == "IMU_GYRO_RATEMAX" || n == "MC_DTERM_CUTOFF" || n == "IMU_GYRO_CUTOFF")
    return true;
  for (int a = 0; a < 3; ++a) {
    if (n == kIntLim[a] || n == kAngleP[a]) return true;
    if (n.rfind(fmt::format("MC_{}_", kRateName[a]), 0) == 0) return true;
  }
  return n.rfind("MC_TPA_", 0) == 0;
}

std::string Px4RateGains::Describe() const {
  std::string s =
      fmt::format("PX4 rate controller {}: P {:g} I {:g} D {:g} FF {:g} K {:g} ({}), INT_LIM {:g}, ",
                  kAxis[std::clamp(axis, 0, 2)], P, I, D, FF, K, K == 1 ? "parallel" : "ideal", int_lim);
  s += dgyro_cutoff_hz > 0 ? fmt::format("D lowpass {:g} Hz", dgyro_cutoff_hz) : std::string("no D lowpass");
  if (angle_P > 0) s += fmt::format("; {} {:g}", kAngleP[std::clamp(axis, 0, 2)], angle_P);
  if (!absent.empty()) {
    s += "; not in the log:";
    for (const auto& a : absent) s += " " + a;
  }
  return s;
}

Px4RateGains Px4RateGainsFromParameters(const std::vector<std::pair<std::string, double>>& params, int axis,
                                        const std::string& source) {
  std::map<std::string, double> last;
  for (const auto& [k, v] : params) last[k] = v;
  Px4RateGains g;
  g.axis = std::clamp(axis, 0, 2);
  for (const char* need : {"P", "I", "D"}) {
    const std::string name = Px4RateParameter(g.axis, need);
    if (!last.count(name))
      throw Error(
          fmt::format("{}: the log holds no {} (not a PX4 multicopter log, or its parameters were not "
                      "logged)",
                      source, name));
  }
  g.P = last.at(Px4RateParameter(g.axis, "P"));
  g.I = last.at(Px4RateParameter(g.axis, "I"));
  g.D = last.at(Px4RateParameter(g.axis, "D"));
  const auto optional = [&](const std::string& name, double fallback) {
    auto it = last.find(name);
    if (it != last.end()) return it->second;
    g.absent.push_back(name);
    return fallback;
  };
  g.FF = optional(Px4RateParameter(g.axis, "FF"), 0);
  g.K = last.count(Px4RateParameter(g.axis, "K")) ? last.at(Px4RateParameter(g.axis, "K")) : 1.0;
  g.int_lim = optional(kIntLim[g.axis], 0);
  if (last.count("IMU_DGYRO_CUTOFF"))
    g.dgyro_cutoff_hz = last.at("IMU_DGYRO_CUTOFF");
  else if (last.count("MC_DTERM_CUTOFF"))
    g.dgyro_cutoff_hz = last.at("MC_DTERM_CUTOFF");
  if (last.count(kAngleP[g.axis])) g.angle_P = last.at(kAngleP[g.axis]);
  if (last.count("IMU_GYRO_RATEMAX")) g.loop_hz = last.at("IMU_GYRO_RATEMAX");
  for (double v : {g.P, g.I, g.D, g.FF, g.K, g.int_lim, g.dgyro_cutoff_hz, g.angle_P})
    if (!std::isfinite(v))
      throw Error(fmt::format("{}: a {} rate-controller parameter is not a number", source, kAxis[g.axis]));
  return g;
}

std::vector<std::pair<std::string, double>> Px4ParametersOfHeader(
    const std::vector<std::pair<std::string, std::string>>& header) {
  std::vector<std::pair<std::string, double>> out;
  for (const auto& [k, v] : header) {
    if (k.rfind("px4_", 0) != 0) continue;
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (end != v.c_str() && *end == '\0') out.emplace_back(k.substr(4), x);
  }
  return out;
}

Px4RateTerms StepPx4Rate(const Px4RateGains& g, double dt, double rate_sp, double rate, bool linear,
                         Px4RateState* s) {
  const Biquad f = Butterworth2(dt > 0 ? 1 / dt : 0, g.dgyro_cutoff_hz);
  double derivative = 0;
  if (s->reset) {
    s->reset = false;
    s->z1 = s->z2 = 0;
  } else if (dt > 0) {
    derivative = (rate - s->last_rate) / dt;
  }
  s->last_rate = rate;
  // Direct form II: w = x - a1 z1 - a2 z2, y = b0 w + b1 z1 + b2 z2.
  const double w = derivative - f.a1 * s->z1 - f.a2 * s->z2;
  const double accel = f.b0 * w + f.b1 * s->z1 + f.b2 * s->z2;
  s->z2 = s->z1;
  s->z1 = w;
  Px4RateTerms t;
  t.error = rate_sp - rate;
  t.accel = accel;
  t.P = g.K * g.P * t.error;
  t.I = s->integrator;
  t.D = -g.K * g.D * accel;
  t.FF = g.FF * rate_sp;
  t.out = t.P + t.I + t.D + t.FF;
  // updateIntegral: after the output, with the i_factor and the limit (not in the linear form).
  double i_factor = 1;
  if (!linear) {
    const double ratio = t.error / (400 * std::numbers::pi / 180);
    i_factor = std::max(0.0, 1 - ratio * ratio);
  }
  const double next = s->integrator + i_factor * g.K * g.I * t.error * dt;
  if (std::isfinite(next))
    s->integrator = linear || !(g.int_lim > 0) ? next : std::clamp(next, -g.int_lim, g.int_lim);
  return t;
}

LinearLoopController Px4RateLoop(const Px4RateGains& g, double h, bool attitude_loop) {
  if (attitude_loop && !(g.angle_P > 0))
    throw Error(
        fmt::format("the log holds no {}: the attitude loop cannot be modelled; give the rate setpoint "
                    "as the loop's reference",
                    kAngleP[std::clamp(g.axis, 0, 2)]));
  const Px4Loop loop(g, h, attitude_loop);
  return Linearised(loop, h, g.Describe() + (attitude_loop ? ", the attitude loop closed" : ""));
}

}  // namespace crossid
