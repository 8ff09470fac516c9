// crossid controller LOG (a crossid log imported from a PX4 flight, its `px4_` parameter lines):
// PX4's rate controller (controller/px4_rate.h) replayed on the log's rate setpoint and rate against
// its logged torque setpoint (actuator_controls, the import's ctl_roll ...). A PX4 log holds no
// rate_ctrl_status of the 2016 flights, and their topics at 47-92 Hz (interpolated to the import's
// grid): the comparison is an agreement (rms error, correlation, scale), not a check to the logged
// resolution (docs/closed-loop.md).
#include <fmt/format.h>

#include <cmath>
#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "controller/betaflight_rate.h"
#include "controller/px4_rate.h"

namespace crossid::cli {

std::vector<int> ControllerAxes(const po::variables_map& vm);  // cmd_controller.cc

namespace {

constexpr const char* kAxes[3] = {"roll", "pitch", "yaw"};
constexpr const char* kSetpoint[3] = {"sp_p", "sp_q", "sp_r"};
constexpr const char* kRate[3] = {"p", "q", "r"};
constexpr const char* kCommand[3] = {"ctl_roll", "ctl_pitch", "ctl_yaw"};

struct Px4Replay {
  int axis = 0;
  Px4RateGains gains;
  std::string absent;  ///< a channel the log lacks ("" when replayed)
  TermAgreement out;
  double scale = 0;  ///< the least-squares factor from the replayed to the logged command
  double integrator0 = 0;
  std::size_t samples = 0;
};

// The controller run over the samples where the three channels are finite and the vehicle is flying
// (the thrust setpoint above PX4's takeoff threshold, 0.2, where the integrator runs), its integrator
// started from the first second's mean difference between the logged command and the replay without it.
Px4Replay Replay(const Dataset& d, int axis, const Px4RateGains& g) {
  Px4Replay out;
  out.axis = axis;
  out.gains = g;
  for (const char* ch : {kSetpoint[axis], kRate[axis], kCommand[axis]})
    if (!d.Has(ch)) {
      out.absent = ch;
      return out;
    }
  const Samples& sp = d.Get(kSetpoint[axis]);
  const Samples& rate = d.Get(kRate[axis]);
  const Samples& cmd = d.Get(kCommand[axis]);
  const Samples* thrust = d.Has("sp_thrust") ? &d.Get("sp_thrust") : nullptr;
  const double h =
      d.t().size() > 1 ? (d.t().back() - d.t().front()) / static_cast<double>(d.t().size() - 1) : 0;
  std::vector<bool> use(sp.size(), false);
  for (std::size_t k = 0; k < sp.size(); ++k)
    use[k] = std::isfinite(sp[k]) && std::isfinite(rate[k]) && std::isfinite(cmd[k]) &&
             (!thrust || (std::isfinite((*thrust)[k]) && (*thrust)[k] > 0.2));
  const auto run = [&](double i0, std::vector<double>* u) {
    Px4RateState s;
    s.integrator = i0;
    u->assign(sp.size(), NAN);
    bool running = false;
    for (std::size_t k = 0; k < sp.size(); ++k) {
      if (!use[k]) {
        running = false;
        continue;
      }
      if (!running) s.reset = true;
      running = true;
      (*u)[k] = StepPx4Rate(g, h, sp[k], rate[k], false, &s).out;
    }
  };
  std::vector<double> u;
  run(0.0, &u);
  // The integrator before the first sample: the first second's mean difference.
  double diff = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < u.size() && n < static_cast<std::size_t>(1 / std::max(h, 1e-6)); ++k)
    if (use[k]) diff += cmd[k] - u[k], ++n;
  out.integrator0 = n > 0 ? diff / static_cast<double>(n) : 0;
  run(out.integrator0, &u);
  std::vector<double> logged(cmd.size(), NAN);
  double uu = 0, ul = 0;
  for (std::size_t k = 0; k < cmd.size(); ++k)
    if (use[k]) {
      logged[k] = cmd[k];
      uu += u[k] * u[k];
      ul += u[k] * cmd[k];
      ++out.samples;
    }
  out.scale = uu > 0 ? ul / uu : NAN;
  out.out = CompareTerm(u, logged, 0, use);
  return out;
}

}  // namespace

bool IsPx4Log(const Dataset& d) { return !Px4ParametersOfHeader(d.metadata().entries()).empty(); }

int RunPx4Controller(const po::variables_map& vm, const LogReadResult& in) {
  const Dataset& d = in.data;
  const std::string& path = d.source();
  const auto params = Px4ParametersOfHeader(d.metadata().entries());
  std::vector<Px4Replay> axes;
  for (int a : ControllerAxes(vm)) axes.push_back(Replay(d, a, Px4RateGainsFromParameters(params, a, path)));
  const double rate_hz =
      d.t().size() > 1 ? static_cast<double>(d.t().size() - 1) / (d.t().back() - d.t().front()) : 0;
  if (vm.count("json")) {
    nlohmann::json j;
    j["log"] = path;
    j["firmware"] = "PX4";
    j["rate_hz"] = rate_hz;
    for (const Px4Replay& r : axes) {
      nlohmann::json a;
      a["controller"] = r.gains.Describe();
      if (!r.absent.empty()) {
        a["absent"] = r.absent;
      } else {
        a["replay"] = {{"samples", r.samples},
                       {"rms_logged", JsonNumber(r.out.rms_logged)},
                       {"rms_error", JsonNumber(r.out.rms_error)},
                       {"correlation", JsonNumber(r.out.correlation)},
                       {"max_error", JsonNumber(r.out.max_error)},
                       {"scale", JsonNumber(r.scale)},
                       {"integrator0", JsonNumber(r.integrator0)}};
      }
      j["axes"][kAxes[r.axis]] = a;
    }
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format(
      "{}: PX4, the rate controller replayed at the log's {:.4g} Hz on its rate setpoints and "
      "rates against its torque setpoints (actuator_controls)\n",
      path, rate_hz);
  for (const Px4Replay& r : axes) {
    std::cout << fmt::format("{}: {}\n", kAxes[r.axis], r.gains.Describe());
    if (!r.absent.empty()) {
      std::cout << fmt::format("  no channel {}: not replayed\n", r.absent);
      continue;
    }
    std::cout << fmt::format(
        "  {} samples in flight (thrust above 0.2): command rms {:.3g}, error rms {:.3g} ({:.0f} %), "
        "correlation "
        "{:.3f}, least-squares scale {:.3f}, max error {:.3g}\n",
        r.samples, r.out.rms_logged, r.out.rms_error,
        r.out.rms_logged > 0 ? 100 * r.out.rms_error / r.out.rms_logged : 0.0, r.out.correlation, r.scale,
        r.out.max_error);
  }
  return 0;
}

}  // namespace crossid::cli
