// crossid controller LOG.bbl --log N: the log's own rate controller (Betaflight 4.2's PID, from
// the header), replayed on the log's setpoint and gyro against the PID terms it logged
// (lib/controller/betaflight_rate.h): the check that the controller model is the firmware's before
// closed-loop identification goes through it.
#include <fmt/format.h>

#include <iostream>
#include <numbers>

#include "blackbox/blackbox.h"
#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "controller/betaflight_rate.h"
#include "dataflash/dataflash.h"
#include "preprocess/regimes.h"

namespace crossid::cli {

// cmd_controller_ardupilot.cc: the same for an ArduPilot DataFlash log.
int RunArduPilotController(const po::variables_map& vm, const std::string& path);
// cmd_controller_px4.cc: PX4's rate controller on a crossid log imported from a PX4 flight.
bool IsPx4Log(const Dataset& d);
int RunPx4Controller(const po::variables_map& vm, const LogReadResult& in);

// The axes --axis names (0 roll, 1 pitch, 2 yaw), all three without it.
std::vector<int> ControllerAxes(const po::variables_map& vm) {
  if (!vm.count("axis")) return {0, 1, 2};
  static const char* const kNames[3] = {"roll", "pitch", "yaw"};
  const std::string a = vm["axis"].as<std::string>();
  for (int i = 0; i < 3; ++i)
    if (a == kNames[i]) return {i};
  throw UsageError("--axis must be roll, pitch or yaw");
}

namespace {

const char* kAxes[3] = {"roll", "pitch", "yaw"};
const char* kTerms[4] = {"P", "I", "D", "F"};

// A main-frame field's column, or an error naming the log.
std::size_t Field(const BlackboxLog& log, const std::string& name, const std::string& path) {
  const int i = log.i.Find(name);
  if (i < 0) throw Error(path, fmt::format("log {} has no field {}: the replay needs it", log.index, name));
  return static_cast<std::size_t>(i);
}

std::vector<double> Column(const BlackboxLog& log, std::size_t field, double scale = 1.0) {
  std::vector<double> v(log.rows());
  for (std::size_t r = 0; r < v.size(); ++r) v[r] = static_cast<double>(log.Value(r, field)) * scale;
  return v;
}

// The frames a crash holds (preprocess/regimes.h: a body rate at 90 % of the gyro's full scale, from
// 0.25 s before to 0.5 s after): the firmware's gyro overflow and crash handling zero or bend the
// terms there, which the model leaves out.
// The log's frame times (us) and their mean interval (s), read once for every axis.
struct Frames {
  std::vector<double> time_us;
  double interval_s = 0;
};

std::vector<bool> OutsideCrashes(const BlackboxLog& log, const std::string& path, const Frames& frames,
                                 std::size_t* crashed) {
  const std::vector<double>& t = frames.time_us;
  std::vector<std::vector<double>> rates;
  RegimeSignals rs;
  rs.h = frames.interval_s;
  for (int a = 0; a < 3; ++a)
    rates.push_back(
        Column(log, Field(log, "gyroADC[" + std::to_string(a) + "]", path), std::numbers::pi / 180));
  for (int a = 0; a < 3; ++a) {
    rs.rates.push_back(rates[static_cast<std::size_t>(a)]);
    rs.rate_names.emplace_back(kAxes[a]);
  }
  rs.rate_full_scale = kGyroFullScale;
  std::vector<bool> use(t.size(), true);
  *crashed = 0;
  for (const IrregularStretch& c : FindIrregularStretches(rs)) {
    if (c.kind != IrregularStretch::Kind::kFullScale) continue;
    for (std::size_t k = c.begin; k < c.end && k < use.size(); ++k) *crashed += use[k], use[k] = false;
  }
  return use;
}

struct AxisReplay {
  int axis = 0;
  TermAgreement terms[4];
  TermAgreement free_i;  // the integral running free from the first frame
  double p_bound = 0, i_bound = 0;
  std::size_t below_tpa = 0;  // frames below the TPA breakpoint (P judged there)
};

AxisReplay ReplayAxis(const BlackboxLog& log, const BetaflightRateConfig& c, int axis,
                      const std::string& path, const Frames& frames, const std::vector<bool>& use) {
  const std::string a = std::to_string(axis);
  BetaflightAxisSignals s;
  s.time_us = frames.time_us;
  s.setpoint = Column(log, Field(log, "setpoint[" + a + "]", path));
  s.gyro = Column(log, Field(log, "gyroADC[" + a + "]", path));
  s.throttle = Column(log, Field(log, "rcCommand[3]", path));
  s.mixer = Column(log, Field(log, "setpoint[3]", path), 1e-3);
  s.stick = Column(log, Field(log, "rcCommand[" + a + "]", path));
  std::vector<std::vector<double>> logged;
  for (const char* t : kTerms) {
    const int f = log.i.Find(fmt::format("axis{}[{}]", t, axis));
    logged.push_back(f < 0 ? std::vector<double>(log.rows(), 0.0) : Column(log, static_cast<std::size_t>(f)));
  }
  const BetaflightTerms r = ReplayBetaflightRate(c, axis, s, logged[1], true);
  const BetaflightTerms free = ReplayBetaflightRate(c, axis, s, logged[1], false);
  AxisReplay out;
  out.axis = axis;
  out.i_bound = BetaflightIBound(c, axis, c.pid_hz * frames.interval_s);  // the loops of a frame
  out.p_bound = BetaflightPBound(c, axis);
  std::vector<bool> below(s.throttle.size());
  for (std::size_t k = 0; k < below.size(); ++k) {
    below[k] = use[k] && s.throttle[k] < c.tpa_breakpoint;
    out.below_tpa += below[k];
  }
  out.terms[0] = CompareTerm(r.P, logged[0], out.p_bound, below);
  out.terms[1] = CompareTerm(r.I, logged[1], out.i_bound, use);
  out.free_i = CompareTerm(free.I, logged[1], 0, use);
  out.terms[2] = CompareTerm(r.D, logged[2], 0, use);
  out.terms[3] = CompareTerm(r.F, logged[3], 0, use);
  return out;
}

int RunController(const po::variables_map& vm) {
  if (!vm.count("file"))
    throw UsageError(
        "give a Betaflight blackbox log (.bbl, .BFL), an ArduPilot DataFlash log (.bin) or a crossid log "
        "imported from PX4");
  const std::string path = vm["file"].as<std::vector<std::string>>()[0];
  if (LooksLikeDataflash(path)) return RunArduPilotController(vm, path);
  const int index = vm.count("log") ? vm["log"].as<int>() : 1;
  if (index < 1) throw UsageError("--log must be 1 or more");
  if (!LooksLikeBlackboxFile(path)) {
    // A crossid log imported from a PX4 flight (its px4_ parameter lines): PX4's rate controller.
    std::optional<LogReadResult> in;
    try {
      in = LoadLog("controller", path, false);
    } catch (const Error&) {
    }
    if (in && IsPx4Log(in->data)) return RunPx4Controller(vm, *in);
    throw Error(
        path,
        "neither a Betaflight blackbox log, an ArduPilot DataFlash log nor a crossid log imported from "
        "PX4: crossid controller reads .bbl / .BFL and .bin files, and PX4 flights through crossid import");
  }
  const std::string bytes = ReadWholeFile(path);
  const std::size_t count = FindBlackboxLogs(bytes).size();
  if (index > static_cast<int>(count))
    throw Error(path, fmt::format("holds {} log{}: --log {} is not one", count, count > 1 ? "s" : "", index));
  const BlackboxLog log = DecodeBlackbox(bytes, index, path);
  if (log.rows() < 2)
    throw Error(path, fmt::format("log {} holds {} main frames: nothing to replay", index, log.rows()));
  const BetaflightRateConfig c =
      BetaflightRateConfigFromHeaders(log.headers, fmt::format("{} log {}", path, index));
  const std::vector<int> axes = ControllerAxes(vm);
  Frames frames;
  frames.time_us = Column(log, Field(log, "time", path));
  frames.interval_s = (frames.time_us.back() - frames.time_us.front()) * 1e-6 /
                      static_cast<double>(frames.time_us.size() - 1);  // two frames at least (above)
  std::size_t crashed = 0;
  const std::vector<bool> use = OutsideCrashes(log, path, frames, &crashed);
  std::vector<AxisReplay> rs;
  for (int a : axes) rs.push_back(ReplayAxis(log, c, a, path, frames, use));
  if (vm.count("json")) {
    nlohmann::json j;
    j["log"] = path;
    j["index"] = index;
    j["firmware"] = c.firmware;
    j["pid_hz"] = c.pid_hz;
    j["frames"] = log.rows();
    j["crash_frames"] = crashed;  // left out of the comparison
    for (const AxisReplay& r : rs) {
      nlohmann::json ax;
      ax["gains"] = {{"P", c.P[r.axis]},
                     {"I", c.I[r.axis]},
                     {"D", c.D[r.axis]},
                     {"F", c.F[r.axis]},
                     {"d_min", c.d_min[r.axis]}};
      for (int t = 0; t < 4; ++t) {
        const TermAgreement& g = r.terms[t];
        nlohmann::json tj = {{"frames", g.frames},
                             {"rms_logged", g.rms_logged},
                             {"rms_error", g.rms_error},
                             {"correlation", g.correlation},
                             {"max_error", g.max_error}};
        if (g.bound > 0) tj["bound"] = g.bound, tj["within_bound"] = g.within_bound;
        if (t == 1)
          tj["free_running"] = {{"rms_error", r.free_i.rms_error}, {"correlation", r.free_i.correlation}};
        ax["terms"][kTerms[t]] = tj;
      }
      j["axes"][kAxes[r.axis]] = ax;
    }
    PrintJson(j);
    return 0;
  }
  const double every = c.pid_hz * frames.interval_s;
  std::cout << fmt::format("{} log {}: {}, rate PID at {:g} Hz, {} frames logged (one every {:.1f} loops)\n",
                           path, index, c.firmware, c.pid_hz, log.rows(), every);
  if (crashed)
    std::cout << fmt::format(
        "  {} frames of a crash (a body rate at the gyro's full scale) left out of the comparison\n",
        crashed);
  std::cout << fmt::format("{:<6} {:<4} {:>10} {:>10} {:>8} {:>9}  {}\n", "axis", "term", "rms logged",
                           "rms error", "corr", "max error", "agreement");
  for (const AxisReplay& r : rs) {
    for (int t = 0; t < 4; ++t) {
      const TermAgreement& g = r.terms[t];
      const double share = g.rms_logged > 0 ? 100 * g.rms_error / g.rms_logged : 0;
      std::string judged = fmt::format("{:.0f} % of the term's rms", share);
      if (t == 0)
        judged = fmt::format(
            "{:.1f} % of the {} frames below the TPA breakpoint within +-{:.2f} (the logged rounding)",
            100 * g.within_bound, r.below_tpa, g.bound);
      if (t == 1)
        judged = fmt::format(
            "one frame ahead: {:.1f} % within +-{:.2f}; free-running {:.0f} % of the term's rms",
            100 * g.within_bound, g.bound, g.rms_logged > 0 ? 100 * r.free_i.rms_error / g.rms_logged : 0);
      std::cout << fmt::format("{:<6} {:<4} {:>10.3g} {:>10.3g} {:>8.3f} {:>9.3g}  {}\n", kAxes[r.axis],
                               kTerms[t], g.rms_logged, g.rms_error, g.correlation, g.max_error, judged);
    }
  }
  std::cout << "  approximated from the log (docs/closed-loop.md): the loops between frames, TPA's raw "
               "throttle, F's RC-frame interpolation; not modelled: D-term notch and RPM filter, absolute "
               "control, launch control, crash and yaw-spin recovery\n";
  return 0;
}

}  // namespace

Command ControllerCommand() {
  Command c;
  c.name = "controller";
  c.summary =
      "a log's own rate controller (Betaflight 4.2's PID, ArduPilot's AC_PID, PX4's rate controller), "
      "replayed "
      "against its logged terms";
  c.usage =
      "crossid controller LOG.bbl [--log N] [--axis roll|pitch|yaw] [--json]\n"
      "       crossid controller LOG.bin [--axis roll|pitch|yaw] [--json]\n"
      "       crossid controller LOG [--axis roll|pitch|yaw] [--json]   (a crossid log imported from PX4)";
  c.examples = {"crossid controller btfl_001.bbl --log 3",
                "crossid controller btfl_001.bbl --log 3 --axis pitch --json"};
  c.description =
      "Reads the rate PID's settings from the log's header (rollPID, feedforward_weight, d_min, TPA, D-term\n"
      "lowpasses, iterm relax, anti-gravity, the PID loop rate) and runs the controller at the PID rate on "
      "the\n"
      "log's own setpoint and gyro, comparing its P, I, D and F with the terms the firmware logged. P is "
      "judged\n"
      "frame by frame below the TPA breakpoint within the logged rounding (1 + Kp); I, D and F by their rms\n"
      "error against the term's rms (docs/closed-loop.md gives what the log lets the replay reproduce).\n"
      "An ArduPilot DataFlash log: the gains from its PARM messages (ATC_RAT_*, ATC_ANG_*), the PID "
      "messages'\n"
      "P and FF recomputed from their own error and target (to the logged float's resolution), and where "
      "RATE\n"
      "is logged every loop the whole AC_PID replayed on RATE's target and rate against its command (less a\n"
      "SystemID sweep's chirp on that axis's mixer).\n"
      "A crossid log imported from a PX4 flight (its px4_ parameter lines: crossid import of a ULog, or of\n"
      "ulog2csv files with their parameters.octave): PX4's rate controller replayed on the log's rate\n"
      "setpoints and rates against its torque setpoints, in flight; an agreement (rms error, correlation,\n"
      "scale), as the log's topic rates allow.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("log", po::value<int>(), "the log N (1-based) of a file of several (default 1)")(
        "axis", po::value<std::string>(), "roll, pitch or yaw (default: all three)")(
        "json", "print the result as one JSON object");
    return d;
  };
  c.run = RunController;
  c.positional = "file";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
