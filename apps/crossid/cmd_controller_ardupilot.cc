// crossid controller LOG.bin: ArduPilot's rate controller (controller/ardupilot_rate.h) checked
// against a DataFlash log: the PID messages' terms (PIDR, PIDP, PIDY: P and FF from the logged error
// and target, the error from target and actual), and, where RATE is logged at the loop's rate, the
// whole loop replayed on the logged rate target and rate against the logged command.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>

#include "cli.h"
#include "common/error.h"
#include "controller/ardupilot_rate.h"
#include "controller/betaflight_rate.h"
#include "dataflash/dataflash.h"

namespace crossid::cli {

std::vector<int> ControllerAxes(const po::variables_map& vm);  // cmd_controller.cc

namespace {

constexpr const char* kAxes[3] = {"roll", "pitch", "yaw"};
constexpr const char* kPidTypes[3] = {"PIDR", "PIDP", "PIDY"};
constexpr double kDeg = std::numbers::pi / 180;

// A term recomputed from the logged fields of the same message, against the logged one: the float32
// the firmware wrote, so agreement is to its resolution (a relative 1e-6, and 1e-7 absolute).
struct Check {
  std::string term, how;
  std::size_t frames = 0, within = 0;
  double max_error = 0, rms_logged = 0;
};

Check CheckTerm(const std::string& term, const std::string& how, const std::vector<double>& logged,
                const std::vector<double>& recomputed) {
  Check c{term, how, logged.size(), 0, 0, 0};
  double sq = 0;
  for (std::size_t i = 0; i < logged.size(); ++i) {
    const double e = std::abs(logged[i] - recomputed[i]);
    c.max_error = std::max(c.max_error, e);
    c.within += e <= 1e-6 * std::max(std::abs(logged[i]), std::abs(recomputed[i])) + 1e-7;
    sq += logged[i] * logged[i];
  }
  c.rms_logged = logged.empty() ? 0 : std::sqrt(sq / static_cast<double>(logged.size()));
  return c;
}

struct AxisResult {
  int axis = 0;
  ArduPilotRateGains gains;
  std::vector<Check> checks;
  // The loop replayed on RATE (when it is logged at the loop's rate).
  bool replayed = false;
  std::string replay_note;
  TermAgreement out;
  /// The loop read the rate of the row before (a logger stamping the loop's start).
  bool previous_gyro = false;
  double replay_t0_us = 0, replay_t1_us = 0;  ///< the stretch logged every loop
};

// The RATE columns of an axis: target, rate, command.
void RateColumns(int axis, std::string* des, std::string* rate, std::string* out) {
  static const char* const kDes[] = {"RDes", "PDes", "YDes"};
  static const char* const kRate[] = {"R", "P", "Y"};
  static const char* const kOut[] = {"ROut", "POut", "YOut"};
  *des = kDes[axis];
  *rate = kRate[axis];
  *out = kOut[axis];
}

// The SystemID chirp added to this axis's mixer input at RATE's times (SIDD.Targ while SID_AXIS is
// 10 + axis: mixer roll, pitch, yaw), 0 elsewhere; nearest SIDD row within half a loop.
std::vector<double> Injection(const DataflashLog& log, int axis, const std::vector<double>& t_us,
                              double loop_s) {
  std::vector<double> d(t_us.size(), 0.0);
  double sid_axis = 0;
  for (const auto& [k, v] : log.parameters)
    if (k == "SID_AXIS") sid_axis = v;
  const DataflashType* s = log.Find("SIDD");
  if (!s || static_cast<int>(sid_axis) != 10 + axis) return d;
  const int tc = s->Column("TimeUS"), gc = s->Column("Targ");
  if (tc < 0 || gc < 0) return d;
  std::vector<double> st(s->count), sv(s->count);
  for (std::size_t i = 0; i < s->count; ++i) {
    st[i] = log.Value(*s, i, tc);
    sv[i] = log.Value(*s, i, gc);
  }
  for (std::size_t k = 0; k < t_us.size(); ++k) {
    const auto it = std::lower_bound(st.begin(), st.end(), t_us[k]);
    std::size_t best = st.size();
    double gap = 0.5 * loop_s * 1e6;
    for (auto j : {it, it == st.begin() ? it : it - 1}) {
      if (j == st.end()) continue;
      const double g = std::abs(*j - t_us[k]);
      if (g <= gap) {
        gap = g;
        best = static_cast<std::size_t>(j - st.begin());
      }
    }
    if (best < st.size()) d[k] = sv[best];
  }
  return d;
}

AxisResult CheckAxis(const DataflashLog& log, int axis, const std::string& path) {
  AxisResult r;
  r.axis = axis;
  r.gains = ArduPilotRateGainsFromParameters(log.parameters, axis, path);
  const ArduPilotRateGains& g = r.gains;
  if (const DataflashType* t = log.Find(kPidTypes[axis]); t && t->count > 0) {
    const int tar = t->Column("Tar"), act = t->Column("Act"), err = t->Column("Err"), p = t->Column("P"),
              ff = t->Column("FF"), dmod = t->Column("Dmod"), ic = t->Column("I");
    if (tar < 0 || act < 0 || err < 0 || p < 0 || ff < 0)
      throw Error(path, fmt::format("{} lacks Tar, Act, Err, P or FF", kPidTypes[axis]));
    std::vector<double> P, Pr, F, Fr, E, Er, I, Ir;
    for (std::size_t i = 0; i < t->count; ++i) {
      const double mod = dmod >= 0 ? log.Value(*t, i, dmod) : 1.0;
      P.push_back(log.Value(*t, i, p));
      Pr.push_back(static_cast<float>(g.P) * static_cast<float>(log.Value(*t, i, err)) *
                   static_cast<float>(mod));
      F.push_back(log.Value(*t, i, ff));
      Fr.push_back(static_cast<float>(log.Value(*t, i, tar)) * static_cast<float>(g.FF));
      E.push_back(log.Value(*t, i, err));
      Er.push_back(static_cast<float>(log.Value(*t, i, tar)) - static_cast<float>(log.Value(*t, i, act)));
      if (ic >= 0 && g.IMAX > 0) {
        I.push_back(log.Value(*t, i, ic));
        Ir.push_back(std::clamp(I.back(), -g.IMAX, g.IMAX));
      }
    }
    r.checks.push_back(CheckTerm("P", "P Err Dmod", P, Pr));
    r.checks.push_back(CheckTerm("FF", "FF Tar", F, Fr));
    if (g.FLTE == 0) r.checks.push_back(CheckTerm("Err", "Tar - Act (FLTE 0)", E, Er));
    if (!I.empty()) r.checks.push_back(CheckTerm("I", "within +-IMAX", I, Ir));
  }
  // The loop replayed where RATE is logged every loop.
  const DataflashType* rt = log.Find("RATE");
  if (!rt || rt->count < 3) {
    r.replay_note = "no RATE messages: no loop replay";
    return r;
  }
  std::string des, rate, out;
  RateColumns(axis, &des, &rate, &out);
  const int tc = rt->Column("TimeUS"), dc = rt->Column(des), rc = rt->Column(rate), oc = rt->Column(out);
  if (tc < 0 || dc < 0 || rc < 0 || oc < 0) {
    r.replay_note = "RATE lacks the axis's columns: no loop replay";
    return r;
  }
  std::vector<double> ta(rt->count);
  for (std::size_t i = 0; i < rt->count; ++i) ta[i] = log.Value(*rt, i, tc);
  // The longest stretch logged every loop (a log may hold RATE slower outside a mode or a sweep).
  const double loop_us = g.loop_hz > 0 ? 1e6 / g.loop_hz : 0;
  std::size_t best0 = 0, best1 = 0;
  for (std::size_t i = 0, start = 0; i < ta.size(); ++i) {
    const bool every =
        i + 1 < ta.size() && loop_us > 0 && std::abs(ta[i + 1] - ta[i] - loop_us) <= 0.1 * loop_us;
    if (!every) {
      if (i + 1 - start > best1 - best0) best0 = start, best1 = i + 1;
      start = i + 1;
    }
  }
  if (best1 - best0 < 100) {
    const double dt_all = (ta.back() - ta.front()) * 1e-6 / static_cast<double>(ta.size() - 1);
    r.replay_note = fmt::format(
        "RATE is logged at {:.3g} Hz, not every loop ({:g} Hz, SCHED_LOOP_RATE): no loop "
        "replay (the PID's state between messages is not in the log)",
        1 / dt_all, g.loop_hz);
    return r;
  }
  const std::size_t n = best1 - best0;
  std::vector<double> t(n), sp(n), y(n), u(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = best0 + k;
    t[k] = ta[i];
    sp[k] = log.Value(*rt, i, dc) * kDeg;
    y[k] = log.Value(*rt, i, rc) * kDeg;
    u[k] = log.Value(*rt, i, oc);
  }
  r.replay_t0_us = t.front();
  r.replay_t1_us = t.back();
  const double dt = 1 / g.loop_hz;
  const std::vector<double> d = Injection(log, axis, t, dt);
  // The gyro the loop read: this row's (the firmware logs the loop it ran) or, for a logger that stamps
  // a loop's start and samples its rate at the end, the row before; the one that agrees is reported.
  const auto replay = [&](bool previous) {
    AcPidState s;
    std::vector<double> pred(t.size()), logged(t.size());
    for (std::size_t k = 0; k < t.size(); ++k) {
      const double gyro = previous ? y[k == 0 ? 0 : k - 1] : y[k];
      pred[k] = StepAcPid(g, 1 / g.loop_hz, sp[k], gyro, false, &s).out;
      logged[k] = u[k] - d[k];
    }
    // The integrator's value before the log (the loop ran before it): the mean difference over the
    // first second, taken out.
    const std::size_t n0 = std::min<std::size_t>(t.size(), static_cast<std::size_t>(g.loop_hz));
    double off = 0;
    for (std::size_t k = 0; k < n0; ++k) off += (logged[k] - pred[k]) / static_cast<double>(n0);
    for (double& v : pred) v += off;
    return CompareTerm(pred, logged, 0);
  };
  const TermAgreement same = replay(false), before = replay(true);
  r.replayed = true;
  r.previous_gyro = before.rms_error < same.rms_error;
  r.out = r.previous_gyro ? before : same;
  return r;
}

}  // namespace

int RunArduPilotController(const po::variables_map& vm, const std::string& path) {
  const DataflashLog log = ReadDataflash(path, {{"SIDD", "SIDS", "PIDR", "PIDP", "PIDY", "RATE"}});
  const std::vector<int> axes = ControllerAxes(vm);
  if (vm.count("log"))
    throw UsageError("--log picks one of a blackbox file's logs; a DataFlash file holds one");
  std::vector<AxisResult> rs;
  for (int a : axes) {
    // An axis without its gains (a cut log) is named, not fatal, unless every axis lacks them.
    try {
      rs.push_back(CheckAxis(log, a, path));
    } catch (const Error&) {
      if (vm.count("axis")) throw;
    }
  }
  if (rs.empty())
    throw Error(path, "the log holds no ATC_RAT_ gains: no ArduCopter rate controller to model");
  if (vm.count("json")) {
    nlohmann::json j;
    j["log"] = path;
    j["firmware"] = "ArduPilot";
    for (const AxisResult& r : rs) {
      nlohmann::json ax;
      ax["controller"] = r.gains.Describe();
      ax["absent"] = r.gains.absent;
      for (const Check& c : r.checks)
        ax["checks"][c.term] = {{"recomputed_as", c.how},
                                {"frames", c.frames},
                                {"within_resolution", c.within},
                                {"max_error", c.max_error},
                                {"rms_logged", c.rms_logged}};
      ax["replayed"] = r.replayed;
      if (r.replayed) {
        ax["replay"] = {
            {"samples", r.out.frames},      {"rms_logged", r.out.rms_logged},
            {"rms_error", r.out.rms_error}, {"correlation", r.out.correlation},
            {"max_error", r.out.max_error}, {"gyro", r.previous_gyro ? "previous row" : "same row"},
            {"t0_us", r.replay_t0_us},      {"t1_us", r.replay_t1_us}};
      } else {
        ax["replay_note"] = r.replay_note;
      }
      j["axes"][kAxes[r.axis]] = ax;
    }
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format(
      "{}: ArduPilot DataFlash log, rate controller AC_PID (controller/ardupilot_rate.h)\n", path);
  for (const AxisResult& r : rs) {
    std::cout << fmt::format("{}: {}\n", kAxes[r.axis], r.gains.Describe());
    for (const Check& c : r.checks)
      std::cout << fmt::format(
          "  {:<4} = {:<20} {} of {} messages to the logged float's resolution (max error "
          "{:.3g}, rms logged {:.3g})\n",
          c.term, c.how, c.within, c.frames, c.max_error, c.rms_logged);
    if (r.replayed) {
      const double share = r.out.rms_logged > 0 ? 100 * r.out.rms_error / r.out.rms_logged : 0;
      std::cout << fmt::format(
          "  loop replayed on RATE ({} loops, TimeUS {:.0f}-{:.0f}, the gyro of the {}): command rms {:.3g}, "
          "error rms {:.3g} ({:.2g} %), correlation {:.5f}, max error {:.3g}\n",
          r.out.frames, r.replay_t0_us, r.replay_t1_us, r.previous_gyro ? "row before" : "same row",
          r.out.rms_logged, r.out.rms_error, share, r.out.correlation, r.out.max_error);
    } else {
      std::cout << "  " << r.replay_note << "\n";
    }
  }
  return 0;
}

}  // namespace crossid::cli
