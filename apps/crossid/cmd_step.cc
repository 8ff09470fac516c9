// crossid step LOG --input CH --output CH: the step response of a loop estimated from a flight
// (lib/frequency/step_response.h), with rise time, overshoot and settling.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <iostream>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "dataset/timing.h"
#include "frequency/step_response.h"
#include "preprocess/regimes.h"
#include "report/plot.h"
#include "report/report.h"

namespace crossid::cli {
namespace {

// 0 for a response the data determine; else its first reason, naming the log, and exit status 3, a
// negative verdict (what was estimated is printed first, as identify prints a refused fit).
int Refuse(const std::string& path, const StepResponse& s) {
  if (s.IsUsable()) return 0;
  throw VerdictError(path, "the step response is not usable: " + s.reasons.front());
}

// The regime check's crash rule (preprocess/regimes.h) on the window's body rates: a rate at the
// gyro's full scale, with the longest stretch free of it; empty when there is none.
std::string CrashReason(const Dataset& d) {
  RegimeSignals rs;
  rs.h = d.size() > 1 ? (d.t().back() - d.t().front()) / static_cast<double>(d.size() - 1) : 0;
  for (const char* c : {"p", "q", "r"}) {
    if (!d.Has(c)) continue;
    rs.rates.push_back(d.Get(c));
    rs.rate_names.emplace_back(c);
  }
  rs.rate_full_scale = kGyroFullScale;
  const std::vector<IrregularStretch> found = FindIrregularStretches(rs);
  if (found.empty()) return "";
  const IrregularStretch& c = found.front();
  const auto [a, b] = LongestClearRun(d.size(), found);
  const double t0 = d.t()[c.begin], t1 = d.t()[c.end - 1];
  std::string range = "no stretch is free of it";
  if (b > a + 1)
    range = fmt::format("the longest stretch free of it is {:.2f}-{:.2f} s (--range {})", d.t()[a],
                        d.t()[b - 1], RangeTextInside(d.t()[a], d.t()[b - 1], rs.h));
  return fmt::format(
      "not one regime: {} reaches {:.1f} rad/s at {:.2f}-{:.2f} s{}, {}; {}", c.channel, c.peak, t0, t1,
      found.size() > 1 ? fmt::format(" ({} such stretches)", found.size()) : "", Describe(c.kind), range);
}

// PIDtoolbox's step response by throttle band: the log's throttle (uth, else sp_thrust) split into
// --throttle-bands N equal bands between its 1st and 99th percentiles, each band's windows alone.
struct ThrottleBand {
  std::string channel;
  double lo = 0, hi = 0;
  StepResponse step;
  std::string why;  ///< no response in the band, and why
};

std::vector<ThrottleBand> ByThrottle(const po::variables_map& vm, const std::string& path, const Dataset& d,
                                     const std::string& in, const std::string& out, double rate,
                                     const StepOptions& o) {
  const int n = vm["throttle-bands"].as<int>();
  if (n < 2 || n > 10) throw UsageError("--throttle-bands must be 2 to 10");
  const char* ch = d.Has("uth") ? "uth" : d.Has("sp_thrust") ? "sp_thrust" : nullptr;
  if (!ch) throw Error(path, "no throttle channel (uth or sp_thrust) for --throttle-bands");
  std::vector<double> v;
  for (double x : d.Get(ch))
    if (std::isfinite(x)) v.push_back(x);
  if (v.size() < 2) throw Error(path, fmt::format("{} has no finite samples for --throttle-bands", ch));
  std::sort(v.begin(), v.end());
  const double lo = v[v.size() / 100], hi = v[v.size() - 1 - v.size() / 100];
  if (!(hi > lo)) throw Error(path, fmt::format("{} does not vary: no throttle bands", ch));
  std::vector<double> throttle = d.Get(ch).ToVector();
  for (double& x : throttle)
    if (!std::isfinite(x)) x = lo - 1;  // a missing sample is in no band
  std::vector<ThrottleBand> bands;
  for (int b = 0; b < n; ++b) {
    ThrottleBand tb;
    tb.channel = ch;
    tb.lo = lo + (hi - lo) * b / n;
    tb.hi = b + 1 == n ? hi + 1e-9 * (hi - lo) : lo + (hi - lo) * (b + 1) / n;
    StepOptions bo = o;
    bo.band_signal = throttle;
    bo.band_lo = tb.lo;
    bo.band_hi = tb.hi;
    try {
      tb.step = EstimateStepResponse(d.Get(in), d.Get(out), rate, bo);
    } catch (const Error& e) {
      tb.why = std::string("no response: ") + e.what();
    }
    bands.push_back(std::move(tb));
  }
  return bands;
}

int RunStep(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give the LOG");
  if (!vm.count("input") || !vm.count("output"))
    throw UsageError("give the loop's channels with --input CH --output CH (e.g. --input sp_p --output p)");
  const std::string path = vm["log"].as<std::vector<std::string>>()[0];
  const std::string in = vm["input"].as<std::string>(), out = vm["output"].as<std::string>();
  StepOptions o;
  o.window_s = RangeOption(vm, "window", 1e-3, 1e5, o.window_s);
  o.length_s = RangeOption(vm, "length", 1e-4, 1e5, o.length_s);
  o.overlap = RangeOption(vm, "overlap", 0, 0.99, o.overlap);
  o.regularisation = RangeOption(vm, "regularisation", 1e-9, 1e3, o.regularisation);
  // Without --regularisation, lambda is the data's: the one whose estimate predicts best (cross-validated).
  o.regularisation_from_data = !vm.count("regularisation");
  o.max_taps = static_cast<std::size_t>(
      std::lround(RangeOption(vm, "max-taps", 16, 4096, static_cast<double>(o.max_taps))));
  // The body rates too, for the regime check (a crash in the window is no step response).
  LogReadResult read =
      LoadLog("step", path, vm.count("skip-bad-lines") > 0, {in, out, "p", "q", "r", "uth", "sp_thrust"});
  SuggestChannels(path, read, {in, out});
  Dataset d = std::move(read.data);
  if (vm.count("range")) {
    const auto [t0, t1] = RangeArgument(vm);
    WarnRangeBeyondLog("step", vm, d);
    d = d.Slice(t0, t1);
  }
  for (const std::string& ch : {in, out}) {
    if (!d.Has(ch)) throw Error(path, fmt::format("no channel {} (see crossid info {})", ch, path));
    const auto& v = d.Get(ch);
    const auto bad = std::find_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); });
    if (bad != v.end()) {
      const auto k = static_cast<std::size_t>(bad - v.begin());
      throw Error(path,
                  fmt::format("{} is missing (nan) at t = {:.3f} s (sample {}): cut it out with --range", ch,
                              d.t()[k], k + 1));
    }
  }
  const TimingReport tr = AnalyseTiming(d);
  if (!(tr.nominal_rate_hz > 0))
    throw Error(path, "no sample rate: the log needs rate_hz or a regular time base");
  if (tr.gap_count) {
    throw Error(path,
                fmt::format("{} gaps in the time base (first at t = {:.3f} s): choose a window without them "
                            "with --range",
                            tr.gap_count, tr.events.front().t));
  }
  std::string why;
  if (!o.IsValid(tr.nominal_rate_hz, &why)) throw UsageError(why);
  StepResponse s;
  try {
    s = EstimateStepResponse(d.Get(in), d.Get(out), tr.nominal_rate_hz, o);
  } catch (const Error& e) {
    throw Error(path, e.what());
  }
  if (const std::string crash = CrashReason(d); !crash.empty()) s.reasons.insert(s.reasons.begin(), crash);
  const std::vector<ThrottleBand> bands = vm.count("throttle-bands")
                                              ? ByThrottle(vm, path, d, in, out, tr.nominal_rate_hz, o)
                                              : std::vector<ThrottleBand>{};
  if (vm.count("csv")) {
    std::string text = "t,step,lo,hi\n";
    for (std::size_t k = 0; k < s.t.size(); ++k)
      text += fmt::format("{},{},{},{}\n", s.t[k], s.mean[k], s.lo[k], s.hi[k]);
    WriteFileAtomically(vm["csv"].as<std::string>(), text);
  }
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    Figure f;
    f.name = fmt::format("step_{}_{}", in, out);
    f.title = fmt::format("{} -> {}: step response of {} windows (95 % band)", in, out, s.windows_used);
    f.xlabel = "time (s)";
    PlotPanel p;
    p.ylabel = fmt::format("{} per unit {}", out, in);
    p.series.push_back({"95 % band", s.t, s.lo, s.hi, "lines", 5, 1.0});
    p.series.push_back({"step response", s.t, s.mean, {}, "lines", 1, 1.5});
    p.hlines = {s.final_value, 0.98 * s.final_value, 1.02 * s.final_value};
    f.panels = {p};
    std::string msg;
    AddToPlotPage(dir, f);
    if (!WriteFigure(dir, f, &msg)) Warn("step", msg);
  }
  if (vm.count("json")) {
    nlohmann::json j;
    j["log"] = path;
    j["input"] = in;
    j["output"] = out;
    j["sample_rate_hz"] = tr.nominal_rate_hz;
    j["windows_used"] = s.windows_used;
    j["windows_total"] = s.windows_total;
    j["decimation"] = s.decimation;
    j["response_rate_hz"] = tr.nominal_rate_hz / static_cast<double>(s.decimation);
    j["final_value"] = s.final_value;
    j["delay_s"] = JsonNumber(s.delay_s);
    j["t10_s"] = JsonNumber(s.t10_s);
    j["t90_s"] = JsonNumber(s.t90_s);
    j["rise_time_s"] = JsonNumber(s.rise_time_s);
    j["overshoot_percent"] = JsonNumber(s.overshoot_percent);
    j["settling_time_s"] = JsonNumber(s.settling_time_s);
    j["note"] = s.note;
    // A perfect loop's step with these settings on this input: what they can resolve.
    j["reference"] = {{"rise_time_s", JsonNumber(s.reference_rise_s)},
                      {"overshoot_percent", JsonNumber(s.reference_overshoot_percent)}};
    if (!bands.empty()) {
      j["throttle"] = bands.front().channel;
      for (const ThrottleBand& b : bands) {
        nlohmann::json e = {{"lo", b.lo}, {"hi", b.hi}, {"windows_used", b.step.windows_used}};
        if (b.why.empty()) {
          e["final_value"] = b.step.final_value;
          e["rise_time_s"] = JsonNumber(b.step.rise_time_s);
          e["overshoot_percent"] = JsonNumber(b.step.overshoot_percent);
          e["settling_time_s"] = JsonNumber(b.step.settling_time_s);
          e["usable"] = b.step.IsUsable();
        } else {
          e["why"] = b.why;
        }
        j["throttle_bands"].push_back(e);
      }
    }
    j["regularisation"] = s.regularisation;
    j["regularisation_from_data"] = s.regularisation_from_data;
    j["usable"] = s.IsUsable();
    j["reasons"] = s.reasons;
    j["t"] = s.t;
    j["step"] = s.mean;
    j["lo"] = s.lo;
    j["hi"] = s.hi;
    PrintJson(j);
    return Refuse(path, s);
  }
  std::cout << fmt::format(
      "{} -> {}: step response from {} of {} {:g} s windows ({} Hz{}; regularisation {:g}{})\n", in, out,
      s.windows_used, s.windows_total, o.window_s, tr.nominal_rate_hz,
      s.decimation > 1 ? fmt::format(", decimated by {} to {:g} Hz", s.decimation,
                                     tr.nominal_rate_hz / static_cast<double>(s.decimation))
                       : std::string(),
      s.regularisation, s.regularisation_from_data ? ", cross-validated on the data" : "");
  std::cout << fmt::format(
      "  final value {:.4g}, delay (50 %) {:.1f} ms, rise time (10-90 %) {:.1f} ms, overshoot {:.1f} %, "
      "settling "
      "(2 %) {:.1f} ms{}\n",
      s.final_value, 1000 * s.delay_s, 1000 * s.rise_time_s, s.overshoot_percent, 1000 * s.settling_time_s,
      s.note.empty() ? "" : " (" + s.note + ")");
  const std::string rise = std::isfinite(s.reference_rise_s)
                               ? fmt::format("{:.1f} ms", 1000 * s.reference_rise_s)
                               : std::string("under two samples");
  std::cout << fmt::format(
      "  a perfect loop with these settings on this input: rise time {}, overshoot {:.1f} % (what they "
      "resolve)\n",
      rise, s.reference_overshoot_percent);
  if (!s.IsUsable()) std::cout << "  not usable: " << fmt::format("{}", fmt::join(s.reasons, "; ")) << "\n";
  if (!bands.empty()) {
    std::cout << fmt::format("  by throttle ({}, as PIDtoolbox splits it):\n", bands.front().channel);
    for (const ThrottleBand& b : bands) {
      if (!b.why.empty()) {
        std::cout << fmt::format("    {:.3g} to {:.3g}: {}\n", b.lo, b.hi, b.why);
        continue;
      }
      std::cout << fmt::format(
          "    {:.3g} to {:.3g}: {} windows, final value {:.4g}, rise time {:.1f} ms, overshoot {:.1f} %, "
          "settling "
          "{:.1f} ms{}\n",
          b.lo, b.hi, b.step.windows_used, b.step.final_value, 1000 * b.step.rise_time_s,
          b.step.overshoot_percent, 1000 * b.step.settling_time_s,
          b.step.IsUsable() ? "" : " (not usable: " + b.step.reasons.front() + ")");
    }
  }
  return Refuse(path, s);
}

}  // namespace

Command StepCommand() {
  Command c;
  c.name = "step";
  c.summary = "the step response of a loop estimated from a flight (deconvolution, as PID-Analyzer does)";
  c.usage =
      "crossid step LOG --input CH --output CH [--range T0:T1] [--window S] [--length S] [--overlap F] "
      "[--regularisation L] [--max-taps N] [--json] [--csv FILE] [--plot DIR]";
  c.examples = {"crossid step flight3.log --input sp_p --output p",
                "crossid step flight3.log --input sp_q --output q --range 10:80 --json"};
  c.description =
      "The record is cut into --window s windows (2, --overlap 0.5); in each the impulse response of "
      "--length s\n"
      "(0.5) that best explains the output is found by least squares, (R + L mean(diag R) I) h = r\n"
      "(--regularisation L, 0.01; the input before each window taken from the record), integrated into a\n"
      "step response, and the windows where the input moves are averaged with a 95 % band. A response of\n"
      "more than --max-taps samples (250) is estimated on the record low-passed (zero phase) and decimated.\n"
      "Reported: final value, delay (50 %), rise time (10-90 %), overshoot and 2 % settling time.\n"
      "For a rate loop: --input sp_p --output p (the setpoint to the rate; crossid import names them).";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("input", po::value<std::string>(), "the loop's input (its setpoint)")(
        "output", po::value<std::string>(), "the loop's output")(
        "range", po::value<std::string>(), "only T0:T1 (s)")("window", po::value<double>(),
                                                             "deconvolution window, s (default 2)")(
        "length", po::value<double>(), "step response length, s (default 0.5, at most half the window)")(
        "overlap", po::value<double>(), "window overlap, fraction (default 0.5)")(
        "regularisation", po::value<double>(),
        "Tikhonov lambda, of the mean input power (default: the data's, cross-validated between the "
        "windows)")("max-taps", po::value<double>(),
                    "the response's samples at most, else decimated (16-4096, default 250)")(
        "throttle-bands", po::value<int>(),
        "also the step response in N throttle bands (2-10; uth or sp_thrust), as PIDtoolbox shows it")(
        "json", "print the result as one JSON object")("csv", po::value<std::string>(),
                                                       "write t, step, lo, hi to FILE")(
        "plot", po::value<std::string>(), "draw the step response into DIR (gnuplot: step_IN_OUT.svg, ...)");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunStep;
  c.positional = "log";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
