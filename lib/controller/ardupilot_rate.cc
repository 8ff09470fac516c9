#include "controller/ardupilot_rate.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numbers>

#include "common/error.h"

namespace crossid {
namespace {

// AP_Math's calc_lowpass_alpha_dt: a first-order lowpass's gain per step, 1 (none) for a cutoff of 0.
double Alpha(double dt, double cutoff_hz) {
  if (cutoff_hz <= 0 || dt <= 0) return 1.0;
  const double rc = 1.0 / (2 * std::numbers::pi * cutoff_hz);
  return dt / (dt + rc);
}

// The loop of ArduPilotRateLoop: x = [T, E, Dv, I] (+ [attitude, the last rate] first with the attitude
// loop: the attitude integrates the measured rate by the trapezoid, as the EKF's delta angles integrate
// the gyro between two loops; the rectangle rule's half sample of phase biased a SystemID sweep's slow
// pole by 2 %).
class AcPidLoop : public LoopStep {
 public:
  AcPidLoop(const ArduPilotRateGains& g, double h, bool attitude) : g_(g), h_(h), attitude_(attitude) {}
  int states() const override { return attitude_ ? 6 : 4; }
  int free_states() const override { return attitude_ ? 2 : 1; }
  std::vector<std::string> free_state_names() const override {
    if (attitude_) return {"integrator0", "attitude0"};
    return {"integrator0"};
  }
  // AC_PID's reset on the first loop: T = target, E = T - y, the derivative 0; the integrator and the
  // attitude as given. The state before sample 0 that the first step turns into exactly that.
  void Start(double r0, double y0, const double* free, double* x) const override {
    const int o = attitude_ ? 2 : 0;
    double target = r0;
    if (attitude_) {
      x[0] = free[1];
      x[1] = y0;
      target = g_.angle_P * (r0 - (free[1] + h_ * y0));
    }
    x[o + 0] = target;
    x[o + 1] = target - y0;
    x[o + 2] = 0;
    x[o + 3] = free[0];
  }
  double Step(double* x, double r, double y) const override {
    const int o = attitude_ ? 2 : 0;
    double target = r;
    if (attitude_) {
      x[0] += h_ * 0.5 * (y + x[1]);  // the attitude, from the rate the loop measures
      x[1] = y;
      target = g_.angle_P * (r - x[0]);
    }
    AcPidState s{x[o + 0], x[o + 1], x[o + 2], x[o + 3], false};
    ArduPilotRateGains g = g_;
    g.IMAX = 0;  // the linear form has no limit (StepAcPid: IMAX 0 is none)
    const AcPidTerms t = StepAcPid(g, h_, target, y, false, &s);
    x[o + 0] = s.target;
    x[o + 1] = s.error;
    x[o + 2] = s.derivative;
    x[o + 3] = s.integrator;
    return t.out;
  }

 private:
  ArduPilotRateGains g_;
  double h_;
  bool attitude_;
};

}  // namespace

const char* ArduPilotAxisName(int axis) {
  static const char* const kNames[] = {"RLL", "PIT", "YAW"};
  return kNames[std::clamp(axis, 0, 2)];
}

std::string ArduPilotRateGains::Describe() const {
  std::string s = fmt::format(
      "ArduPilot AC_PID {}: P {:g} I {:g} D {:g} FF {:g} D_FF {:g} IMAX {:g}, FLTT {:g} FLTE "
      "{:g} FLTD {:g} Hz",
      axis, P, I, D, FF, D_FF, IMAX, FLTT, FLTE, FLTD);
  if (angle_P > 0) s += fmt::format("; ATC_ANG_{}_P {:g}", axis, angle_P);
  if (!absent.empty()) {
    s += "; not in the log, taken as 0:";
    for (const std::string& a : absent) s += " " + a;
  }
  return s;
}

ArduPilotRateGains ArduPilotRateGainsFromParameters(const std::vector<std::pair<std::string, double>>& params,
                                                    int axis, const std::string& source) {
  std::map<std::string, double> p;
  for (const auto& [k, v] : params) p[k] = v;
  ArduPilotRateGains g;
  g.axis = ArduPilotAxisName(axis);
  const std::string rat = "ATC_RAT_" + g.axis + "_";
  for (const char* need : {"P", "I", "D"}) {
    if (!p.count(rat + need))
      throw Error(source,
                  fmt::format("the log holds no {}{}: no ArduCopter rate controller to model (its PARM "
                              "messages are where the gains are read)",
                              rat, need));
  }
  const auto read = [&](const std::string& name, double* out) {
    const auto it = p.find(name);
    if (it == p.end()) {
      g.absent.push_back(name);
      *out = 0;
    } else {
      *out = it->second;
    }
  };
  for (const auto& [k, v] : p)
    if (!std::isfinite(v) && (k.rfind("ATC_", 0) == 0 || k == "SCHED_LOOP_RATE"))
      throw Error(source, fmt::format("{} is {}: not a controller's number", k, v));
  g.P = p[rat + "P"];
  g.I = p[rat + "I"];
  g.D = p[rat + "D"];
  read(rat + "FF", &g.FF);
  read(rat + "D_FF", &g.D_FF);
  read(rat + "IMAX", &g.IMAX);
  read(rat + "FLTT", &g.FLTT);
  read(rat + "FLTE", &g.FLTE);
  read(rat + "FLTD", &g.FLTD);
  const auto ang = p.find("ATC_ANG_" + g.axis + "_P");
  if (ang != p.end()) g.angle_P = ang->second;
  const auto loop = p.find("SCHED_LOOP_RATE");
  if (loop != p.end()) g.loop_hz = loop->second;
  return g;
}

std::vector<std::pair<std::string, double>> ArduPilotParametersOfHeader(
    const std::vector<std::pair<std::string, std::string>>& header) {
  std::vector<std::pair<std::string, double>> out;
  for (const auto& [k, v] : header) {
    if (k.rfind("ap_", 0) != 0) continue;
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (end != v.c_str() && *end == '\0')
      out.emplace_back(k.substr(3), x);  // nan and inf kept: refused by name
  }
  return out;
}

AcPidTerms StepAcPid(const ArduPilotRateGains& g, double dt, double target, double measurement, bool limit,
                     AcPidState* s) {
  const double target_last = s->target;
  double target_derivative = 0;
  if (s->reset) {
    s->reset = false;
    s->target = target;
    s->error = s->target - measurement;
    s->derivative = 0;
  } else {
    s->target += Alpha(dt, g.FLTT) * (target - s->target);
    const double error_last = s->error;
    s->error += Alpha(dt, g.FLTE) * ((s->target - measurement) - s->error);
    if (dt > 0) {
      s->derivative += Alpha(dt, g.FLTD) * ((s->error - error_last) / dt - s->derivative);
      target_derivative = (s->target - target_last) / dt;
    }
  }
  // update_i: a zero I gain clears the integrator; at a motor limit it may only shrink.
  if (g.I != 0 && dt > 0) {
    const bool shrinking = (s->integrator > 0 && s->error < 0) || (s->integrator < 0 && s->error > 0);
    if (!limit || shrinking) {
      s->integrator += s->error * g.I * dt;
      if (g.IMAX > 0) s->integrator = std::clamp(s->integrator, -g.IMAX, g.IMAX);
    }
  } else {
    s->integrator = 0;
  }
  AcPidTerms t;
  t.target = s->target;
  t.error = s->error;
  t.P = s->error * g.P;
  t.D = s->derivative * g.D;
  t.I = s->integrator;
  t.FF = s->target * g.FF;
  t.DFF = target_derivative * g.D_FF;
  t.out = t.P + t.I + t.D + t.FF + t.DFF;
  return t;
}

LinearLoopController ArduPilotRateLoop(const ArduPilotRateGains& g, double h, bool attitude_loop) {
  if (attitude_loop && !(g.angle_P > 0))
    throw Error(
        fmt::format("the log holds no ATC_ANG_{}_P: the attitude loop cannot be modelled; give the rate "
                    "target as the loop's reference",
                    g.axis));
  const AcPidLoop loop(g, h, attitude_loop);
  return Linearised(loop, h, g.Describe() + (attitude_loop ? ", the attitude loop closed" : ""));
}

}  // namespace crossid
