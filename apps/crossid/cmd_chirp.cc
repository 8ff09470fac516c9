// crossid chirp: excitation profiles (eq. 3.21) for the pilot, and the fit of a flown sweep.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "excitation/chirp.h"
#include "fit/chirp_fit.h"
#include "log/log_writer.h"
#include "preprocess/segment.h"
#include "report/report.h"

namespace crossid::cli {
namespace {

nlohmann::json ModelJson(const ChirpModelFit& m) {
  return {{"amplitude", m.amplitude},
          {"offset", m.offset},
          {"f0_hz", m.f0_hz},
          {"k_hz_per_s", m.k_hz_per_s},
          {"rms_residual", m.rms_residual},
          {"fit", m.fit_percent},
          {"phase_coefficients", m.phase_coefficients}};
}

int RunFit(const po::variables_map& vm) {
  const std::string path = vm["fit"].as<std::string>();
  if (!vm.count("channel")) throw UsageError("--fit needs the input channel: --channel NAME");
  const std::string channel = vm["channel"].as<std::string>();
  ChirpFitOptions opt;
  opt.phase_degree = vm["degree"].as<int>();
  std::string why;
  if (!opt.IsValid(&why)) throw UsageError(why);
  std::optional<ChirpOptions> profile;
  if (vm.count("profile"))
    profile = ChirpOptionsFromMetadata(LoadLog("chirp", vm["profile"].as<std::string>(), false).data);
  const LogReadResult in = LoadLog("chirp", path, vm.count("skip-bad-lines") > 0);
  std::vector<std::pair<double, double>> windows;
  if (vm.count("range")) {
    windows.push_back(RangeArgument(vm));
  } else {
    const SegmentResult seg = FindSegments(in.data, channel);
    if (seg.segments.empty()) {
      throw Error(path,
                  fmt::format("{}: no sweep found (no perturbation segment); give --range T0:T1", channel));
    }
    for (const auto& s : seg.segments) windows.emplace_back(s.t0, s.t1);
  }
  nlohmann::json all = nlohmann::json::array();
  for (const auto& [a, b] : windows) {
    const ChirpFitResult r = FitChirp(in.data.Slice(a, b), channel, opt, profile);
    if (vm.count("json")) {
      nlohmann::json j = {{"t0", r.t0},
                          {"t1", r.t1},
                          {"channel", channel},
                          {"zero_crossings", r.zero_crossings},
                          {"linear", ModelJson(r.linear)},
                          {"polynomial", ModelJson(r.polynomial)},
                          {"band_lo_hz", r.band_lo_hz},
                          {"band_hi_hz", r.band_hi_hz},
                          {"max_nonlinearity_hz", r.max_nonlinearity_hz},
                          {"tau", r.tau},
                          {"freq_hz", r.freq_hz},
                          {"freq_linear_hz", r.freq_linear_hz}};
      if (r.has_profile) {
        j["profile"] = {{"freq_hz", r.freq_profile_hz},
                        {"freq_rms_error_hz", r.profile_freq_rms_hz},
                        {"freq_max_error_hz", r.profile_freq_max_hz},
                        {"amplitude_ratio", r.amplitude_ratio},
                        {"rise_ratio", r.rise_ratio},
                        {"band_lo_hz", r.profile_band_lo_hz},
                        {"band_hi_hz", r.profile_band_hi_hz}};
      }
      all.push_back(j);
      continue;
    }
    std::cout << fmt::format("{} {}: sweep {:.2f}-{:.2f} s ({} zero crossings)\n", path, channel, r.t0, r.t1,
                             r.zero_crossings);
    std::cout << fmt::format("  eq. 3.21 (linear)   A {:.4f}  f0 {:.3f} Hz  k {:.4f} Hz/s  fit {:.1f} %\n",
                             r.linear.amplitude, r.linear.f0_hz, r.linear.k_hz_per_s, r.linear.fit_percent);
    std::cout << fmt::format(
        "  polynomial phase    A {:.4f}  f0 {:.3f} Hz  k {:.4f} Hz/s  fit {:.1f} % (degree {})\n",
        r.polynomial.amplitude, r.polynomial.f0_hz, r.polynomial.k_hz_per_s, r.polynomial.fit_percent,
        opt.phase_degree);
    std::cout << fmt::format(
        "  band covered        {:.3f}-{:.3f} Hz; frequency rise departs from linear by up to {:.3f} Hz\n",
        r.band_lo_hz, r.band_hi_hz, r.max_nonlinearity_hz);
    if (r.has_profile) {
      std::cout << fmt::format(
          "  against the profile frequency error {:.3f} Hz RMS ({:.3f} max); amplitude x{:.2f}; "
          "rise x{:.2f}; profile band {:.3f}-{:.3f} Hz\n",
          r.profile_freq_rms_hz, r.profile_freq_max_hz, r.amplitude_ratio, r.rise_ratio, r.profile_band_lo_hz,
          r.profile_band_hi_hz);
    }
    std::cout << "  instantaneous frequency (s: Hz):";
    for (std::size_t i = 0; i < r.tau.size(); ++i) {
      std::cout << fmt::format("{} {:.0f}: {:.2f}", i % 8 == 0 ? "\n   " : "", r.tau[i], r.freq_hz[i]);
    }
    std::cout << "\n";
  }
  if (vm.count("json")) PrintJson(all.size() == 1 ? all[0] : nlohmann::json{{"sweeps", all}});
  return 0;
}

int RunChirp(const po::variables_map& vm) {
  if (vm.count("fit")) return RunFit(vm);
  for (const char* need : {"f0", "f1", "duration", "amplitude"}) {
    if (!vm.count(need)) throw UsageError(fmt::format("give --{} (or --fit LOG to fit a flown sweep)", need));
  }
  if (!vm.count("output")) throw UsageError("give the output profile with -o OUT");
  ChirpOptions o;
  o.f0_hz = vm["f0"].as<double>();
  o.f1_hz = vm["f1"].as<double>();
  o.duration_s = vm["duration"].as<double>();
  o.amplitude = vm["amplitude"].as<double>();
  o.rate_hz = vm["rate"].as<double>();
  o.dwell_cycles = vm["dwell"].as<int>();
  o.logarithmic = vm.count("log") > 0;
  o.fade_s = vm["fade"].as<double>();
  o.wander = vm["wander"].as<double>();
  o.seed = vm["seed"].as<std::uint64_t>();
  o.repeat = vm["repeat"].as<int>();
  o.gap_s = vm["gap"].as<double>();
  // ArduPilot samples the sweep at its loop rate: the profile's rate does not apply.
  if (vm.count("ardupilot-axis")) o.rate_hz = std::max(o.rate_hz, 4 * o.f1_hz);
  std::string why, field;
  if (!o.IsValid(&why, &field)) {
    ThrowInvalidOption(why, field,
                       {{"f0_hz", "--f0"},
                        {"f1_hz", "--f1"},
                        {"duration_s", "--duration"},
                        {"amplitude", "--amplitude"},
                        {"rate_hz", "--rate"},
                        {"dwell_cycles", "--dwell"},
                        {"fade_s", "--fade"},
                        {"wander", "--wander"},
                        {"repeat", "--repeat"},
                        {"gap_s", "--gap"}});
  }
  const std::string out = vm["output"].as<std::string>();
  if (vm.count("ardupilot-axis")) {
    // A parameter file for the ground station (Mission Planner's NAME,VALUE lines), not a profile.
    std::string reason;
    const double loop = vm.count("loop-rate") ? vm["loop-rate"].as<double>() : 400;
    const auto params = SystemIdParameters(o, vm["ardupilot-axis"].as<int>(), &reason, loop);
    if (params.empty()) throw UsageError(reason);
    std::string text = fmt::format(
        "# crossid chirp: ArduPilot SystemID (mode 25) sweep {:g}-{:g} Hz over {:g} s, magnitude {:g}\n"
        "# (ArduPilot holds {:g} Hz for two cycles, then sweeps exponentially; load in the ground station)\n",
        o.f0_hz, o.f1_hz, o.duration_s, o.amplitude, o.f0_hz);
    for (const auto& [name, value] : params) text += fmt::format("{},{}\n", name, FormatDouble(value));
    WriteFileAtomically(out, text);
    if (vm.count("json")) {
      nlohmann::json j = {{"output", out}};
      for (const auto& [name, value] : params) j["parameters"][name] = value;
      PrintJson(j);
    } else {
      std::cout << fmt::format("{}: ArduPilot SystemID parameters ({} of them) for SID_AXIS {}\n", out,
                               params.size(), vm["ardupilot-axis"].as<int>());
    }
    return 0;
  }
  Dataset d = MakeChirp(o);
  d.set_source(out);
  WriteLogFile(d, out);
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    // The profile and its instantaneous frequency (eq. 3.21: f0 + k t).
    Dataset withf = d;
    std::vector<double> f(d.size(), 0.0);
    const double period = o.duration_s + o.gap_s;
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double rel = d.t()[i] - o.gap_s;
      const double tau = rel - std::floor(rel / period) * period;
      double ph = 0;
      if (rel >= 0 && rel < o.repeat * period && tau <= o.duration_s) ChirpPhase(o, tau, &ph, &f[i]);
    }
    withf.AddChannel("f_hz", f);
    std::string msg;
    if (!PlotLog(dir, "chirp", "crossid chirp profile", withf, {{"u"}, {"f_hz"}}, &msg)) Warn("chirp", msg);
  }
  if (vm.count("json")) {
    PrintJson(
        {{"output", out}, {"samples", d.size()}, {"duration", d.Duration()}, {"k_hz_per_s", o.SweepRate()}});
  } else {
    std::cout << fmt::format(
        "{}: {} sweep {}-{} Hz, {} s ({} dwell cycles), amplitude {}, {} x, {} samples at {} Hz\n", out,
        o.logarithmic ? "logarithmic" : "linear", o.f0_hz, o.f1_hz, o.duration_s, o.dwell_cycles, o.amplitude,
        o.repeat, d.size(), o.rate_hz);
  }
  return 0;
}

}  // namespace

Command ChirpCommand() {
  Command c;
  c.name = "chirp";
  c.summary = "write a chirp excitation profile (eq. 3.21), or fit a flown sweep";
  c.usage =
      "crossid chirp --f0 HZ --f1 HZ --duration S --amplitude A [--rate HZ] [--dwell N] [--log] [--fade S]\n"
      "              [--wander W] [--seed N] [--repeat N --gap S] -o OUT\n"
      "       crossid chirp --f0 HZ --f1 HZ --duration S --amplitude A [--fade S] --ardupilot-axis N -o "
      "OUT.param\n"
      "       crossid chirp --fit LOG --channel NAME [--range T0:T1] [--profile FILE] [--degree N] [--json]";
  c.examples = {"crossid chirp --f0 0.1 --f1 8 --duration 60 --amplitude 0.15 --rate 50 -o chirp.log",
                "crossid chirp --f0 0.5 --f1 20 --duration 30 --amplitude 0.1 --log --fade 2 -o sweep.log "
                "--plot chirp-fig"};
  c.description =
      "The linear sweep is eq. 3.21: u = A sin(2 pi (f0 + k/2 t) t), k = (f1 - f0) / (duration - dwell);\n"
      "--dwell N flies N whole cycles at f0 first, --log sweeps exponentially, --wander W lets the\n"
      "amplitude drift smoothly by up to +-W (the +-10-20 % a pilot allows), --repeat N --gap S makes a\n"
      "training flight with hovers around every sweep. The profile is a crossid log with columns t u.\n"
      "--fit fits eq. 3.21 and a polynomial-phase sweep to a recorded input (every segment, or --range):\n"
      "amplitude, f0, frequency rise, instantaneous frequency, band, and the departure from --profile.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("f0", po::value<double>(), "start frequency, Hz")("f1", po::value<double>(),
                                                                      "end frequency, Hz")(
        "duration", po::value<double>(), "one sweep, dwell included, s")("amplitude", po::value<double>(),
                                                                         "amplitude (input units)")(
        "rate", po::value<double>()->default_value(50), "sample rate, Hz")(
        "dwell", po::value<int>()->default_value(0), "whole cycles at f0 before the sweep")(
        "log", "logarithmic (exponential) sweep")("fade", po::value<double>()->default_value(0),
                                                  "raised-cosine fade in and out, s")(
        "wander", po::value<double>()->default_value(0), "relative amplitude wander, e.g. 0.15")(
        "seed", po::value<std::uint64_t>()->default_value(1), "seed of the wander")(
        "repeat", po::value<int>()->default_value(1), "number of sweeps")(
        "gap", po::value<double>()->default_value(0), "hover before, between and after sweeps, s")(
        "output,o", po::value<std::string>(), "output profile log")("fit", po::value<std::string>(),
                                                                    "fit the sweep(s) flown in LOG")(
        "channel", po::value<std::string>(), "input channel of --fit")("range", po::value<std::string>(),
                                                                       "--fit only this window T0:T1")(
        "profile", po::value<std::string>(), "the profile the pilot meant to fly (a crossid chirp output)")(
        "degree", po::value<int>()->default_value(4), "degree of the polynomial phase (--fit)")(
        "plot", po::value<std::string>(),
        "also draw the profile into DIR (gnuplot: chirp.svg, .png, .gp, .dat)")(
        "loop-rate", po::value<double>(),
        "with --ardupilot-axis: the vehicle's loop rate, SCHED_LOOP_RATE (Hz, default 400): the stop "
        "frequency must lie below half of it")(
        "ardupilot-axis", po::value<int>(),
        "write the ArduPilot SystemID parameters (SID_*, a .param file) for this SID_AXIS instead of a "
        "profile")("json", "print the result as one JSON object");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunChirp;
  return c;
}

}  // namespace crossid::cli
