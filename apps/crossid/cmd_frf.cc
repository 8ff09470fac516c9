// crossid frf LOG... --input CH --output CH: the frequency response, coherence and random error
// of a channel pair (lib/frequency/response.h).
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <numbers>
#include <optional>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "dataset/channels.h"
#include "dataset/timing.h"
#include "frequency/margins.h"
#include "frequency/response.h"
#include "preprocess/signal.h"
#include "report/report.h"
#include "response_logs.h"

namespace crossid::cli {
namespace {

// --input twice: the conditioned responses of two correlated inputs (the composite, or one plain
// Welch estimate with --window).
int TwoInputs(const po::variables_map& vm, const std::vector<Dataset>& logs,
              const std::vector<std::string>& paths, const std::vector<std::string>& inputs,
              const std::string& out, double rate, const ResponseEstimator& estimator) {
  std::vector<TwoInputRecord> records;
  for (const Dataset& d : logs) records.push_back({d.Get(inputs[0]), d.Get(inputs[1]), d.Get(out)});
  const TwoInputResponse m = estimator.plain ? WelchTwoInputResponse(records, rate, estimator.welch)
                                             : CompositeTwoInputResponse(records, rate, estimator.composite);
  std::array<FrequencyResponseEstimate, 2> r = {m.Response(0), m.Response(1)};
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    for (int i = 0; i < 2; ++i) {
      std::string msg;
      const std::string other = inputs[static_cast<std::size_t>(1 - i)];
      if (!PlotFrequencyResponse(dir, fmt::format("frf_{}_{}", inputs[static_cast<std::size_t>(i)], out),
                                 fmt::format("{} -> {} (conditioned on {}; partial coherence)",
                                             inputs[static_cast<std::size_t>(i)], out, other),
                                 r[static_cast<std::size_t>(i)], {}, 0.6, &msg))
        Warn("frf", msg);
    }
  }
  const auto arr = [](const std::vector<double>& v) {
    auto a = nlohmann::json::array();
    for (double x : v) a.push_back(JsonNumber(x));
    return a;
  };
  if (vm.count("csv")) {
    std::string text = "frequency_hz";
    for (const auto& in : inputs)
      text += fmt::format(",{0}_magnitude_db,{0}_phase_deg,{0}_partial_coherence,{0}_random_error_db", in);
    text += ",multiple_coherence,input_coherence\n";
    const auto m0 = r[0].MagnitudeDb(), p0 = r[0].PhaseDegUnwrapped(), e0 = r[0].RandomErrorDb();
    const auto m1 = r[1].MagnitudeDb(), p1 = r[1].PhaseDegUnwrapped(), e1 = r[1].RandomErrorDb();
    for (std::size_t k = 0; k < m.freq_hz.size(); ++k)
      text += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", m.freq_hz[k], m0[k], p0[k], r[0].coherence[k],
                          e0[k], m1[k], p1[k], r[1].coherence[k], e1[k], m.multiple_coherence[k],
                          m.input_coherence[k]);
    WriteFileAtomically(vm["csv"].as<std::string>(), text);
  }
  if (vm.count("json")) {
    nlohmann::json j;
    j["inputs"] = inputs;
    j["output"] = out;
    j["logs"] = paths;
    j["sample_rate_hz"] = rate;
    j["method"] = estimator.plain ? "welch-two-input" : "composite-two-input";
    if (estimator.plain) {
      j["window"] = m.window;
      j["segments"] = m.segments;
    }
    j["frequency_hz"] = arr(m.freq_hz);
    for (int i = 0; i < 2; ++i) {
      const auto& ri = r[static_cast<std::size_t>(i)];
      j["responses"].push_back({{"input", inputs[static_cast<std::size_t>(i)]},
                                {"magnitude_db", arr(ri.MagnitudeDb())},
                                {"phase_deg", arr(ri.PhaseDegUnwrapped())},
                                {"partial_coherence", arr(ri.coherence)},
                                {"random_error_db", arr(ri.RandomErrorDb())},
                                {"random_error_deg", arr(ri.RandomErrorDeg())}});
    }
    j["multiple_coherence"] = arr(m.multiple_coherence);
    j["input_coherence"] = arr(m.input_coherence);
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format(
      "{}, {} -> {}: conditioned two-input responses, {} ({} log{}, {} Hz)\n", inputs[0], inputs[1], out,
      estimator.plain ? fmt::format("Welch {}-sample window, {} segments", m.window, m.segments)
                      : fmt::format("composite of {} windows", estimator.composite.windows),
      paths.size(), paths.size() == 1 ? "" : "s", rate);
  std::cout << fmt::format("  {:>10} {:>9} {:>8} {:>6}  {:>9} {:>8} {:>6}  {:>6} {:>6}\n", "f Hz", "|H1| dB",
                           "phase", "pcoh", "|H2| dB", "phase", "pcoh", "mcoh", "x12");
  const auto m0 = r[0].MagnitudeDb(), p0 = r[0].PhaseDegUnwrapped();
  const auto m1 = r[1].MagnitudeDb(), p1 = r[1].PhaseDegUnwrapped();
  for (std::size_t k = estimator.plain ? 1 : 0; k < m.freq_hz.size(); ++k) {
    std::cout << fmt::format(
        "  {:>10.4g} {:>9.2f} {:>8.1f} {:>6.3f}  {:>9.2f} {:>8.1f} {:>6.3f}  {:>6.3f} {:>6.3f}\n",
        m.freq_hz[k], m0[k], p0[k], r[0].coherence[k], m1[k], p1[k], r[1].coherence[k],
        m.multiple_coherence[k], m.input_coherence[k]);
  }
  return 0;
}

}  // namespace

ResponseEstimator ResponseEstimatorFromOptions(const po::variables_map& vm) {
  ResponseEstimator e;
  e.plain = vm.count("window") > 0;
  WelchOptions& wo = e.welch;
  CompositeOptions& co = e.composite;
  if (vm.count("taper")) {
    const Taper t = ParseOptionValue("--taper", [&] { return ParseTaper(vm["taper"].as<std::string>()); });
    wo.taper = co.taper = t;
  }
  if (e.plain) {
    const double w = vm["window"].as<double>();
    // Bounded before the conversion to a size (1e300 would not fit); IsValid says the rest.
    RequireWithin("window", w, 8, static_cast<double>(WelchOptions::kMaxWindow), " samples");
    if (w != std::floor(w))
      throw UsageError(fmt::format("--window must be a whole number of samples, found {}", w));
    wo.window = static_cast<std::size_t>(w);
    wo.overlap = OptionOr(vm, "overlap", wo.overlap);
    std::string why, field;
    if (!wo.IsValid(&why, &field))
      ThrowInvalidOption(why, field, {{"window", "--window"}, {"overlap", "--overlap"}});
  } else {
    co.overlap = OptionOr(vm, "overlap", co.overlap);
    co.points = static_cast<int>(RangeOption(vm, "points", 2, 100000, co.points));
    co.f_max_hz = OptionOr(vm, "fmax", co.f_max_hz);
    std::string why, field;
    if (!co.IsValid(&why, &field))
      ThrowInvalidOption(why, field,
                         {{"overlap", "--overlap"}, {"points", "--points"}, {"f_max_hz", "--fmax"}});
  }
  return e;
}

FrequencyResponseEstimate ResponseEstimator::operator()(const std::vector<Record>& records,
                                                        double rate) const {
  return plain ? WelchFrequencyResponse(records, rate, welch)
               : CompositeFrequencyResponse(records, rate, composite);
}

void AddResponseEstimateOptions(po::options_description& d) {
  d.add_options()("range", po::value<std::string>(), "limit each log to T0:T1 (s)")(
      "window", po::value<double>(), "one plain Welch estimate with segments of N samples")(
      "overlap", po::value<double>(), "segment overlap, fraction (plain 0.5, composite 0.8)")(
      "taper", po::value<std::string>(), "hann (default) or rect")(
      "points", po::value<double>(), "composite: log-spaced frequencies (default 200)")(
      "fmax", po::value<double>(), "composite: top frequency, Hz (default half the Nyquist frequency)");
}

ResponseLogs LoadResponseLogs(const po::variables_map& vm, const std::string& command,
                              const std::vector<std::string>& need) {
  ResponseLogs out;
  out.paths = vm["log"].as<std::vector<std::string>>();
  const std::vector<std::string>& paths = out.paths;
  std::vector<Dataset>& logs = out.logs;
  double& rate = out.rate;
  for (const std::string& p : paths) {
    LogReadResult in = LoadLog(command, p, vm.count("skip-bad-lines") > 0, need);  // only what it needs
    SuggestChannels(p, in, need);
    Dataset d = std::move(in.data);
    if (vm.count("range")) {
      const auto [t0, t1] = RangeArgument(vm);
      WarnRangeBeyondLog("frf", vm, d);
      d = d.Slice(t0, t1);
      if (d.size() < 8)
        throw Error(p, fmt::format("--range {}:{} holds {} samples: too few", t0, t1, d.size()));
    }
    for (const std::string& ch : need) {
      if (!d.Has(ch)) throw Error(p, fmt::format("no channel {} (see crossid info {})", ch, p));
      // Named here, with the file and time (a PX4 setpoint is missing until its first message).
      const auto& v = d.Get(ch);
      const auto bad = std::find_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); });
      if (bad != v.end()) {
        const auto k = static_cast<std::size_t>(bad - v.begin());
        throw Error(p, fmt::format("{} is missing (nan) at t = {:.3f} s (sample {}): cut it out with --range",
                                   ch, d.t()[k], k + 1));
      }
      // An angle (phi, theta, psi, their references) made continuous: a heading logged in
      // (-pi, pi] jumps by 2 pi where it crosses south, which no vehicle does.
      if (ChannelUnit(ch) == "rad") UnwrapInPlace(d.GetMutable(ch), 2 * std::numbers::pi);
    }
    const TimingReport t = AnalyseTiming(d);
    const double r = t.nominal_rate_hz;
    if (!(r > 0)) throw Error(p, "no sample rate: the log needs rate_hz or a regular time base");
    if (rate > 0 && std::abs(r - rate) > 1e-6 * rate)
      throw Error(p, fmt::format("sampled at {} Hz, the first log at {} Hz: resample one first", r, rate));
    rate = r;
    logs.push_back(std::move(d));
  }
  return out;
}

namespace {

int RunFrf(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give at least one LOG");
  if (!vm.count("input") || !vm.count("output"))
    throw UsageError("give the channel pair with --input CH --output CH (e.g. --input ua --output p)");
  const auto inputs = vm["input"].as<std::vector<std::string>>();
  if (inputs.size() > 2) throw UsageError("give one --input, or two for the conditioned two-input responses");
  const bool two = inputs.size() == 2;
  if (two && (inputs[0] == inputs[1] || inputs[1] == vm["output"].as<std::string>()))
    throw UsageError("the two --input channels and --output must be three different channels");
  if (two && (vm.count("reference") || vm.count("handling-qualities")))
    throw UsageError("--reference and --handling-qualities take one --input");
  const std::string in = inputs[0], out = vm["output"].as<std::string>();
  const std::string reference = vm.count("reference") ? vm["reference"].as<std::string>() : "";
  if (reference == in || reference == out)
    throw UsageError("--reference must be a third channel (the loop's setpoint or excitation)");
  const ResponseEstimator estimator = ResponseEstimatorFromOptions(vm);
  std::vector<std::string> need = {in, out};
  if (two) need.push_back(inputs[1]);
  if (!reference.empty()) need.push_back(reference);
  const ResponseLogs loaded = LoadResponseLogs(vm, "frf", need);
  const std::vector<Dataset>& logs = loaded.logs;
  const std::vector<std::string>& paths = loaded.paths;
  const double rate = loaded.rate;
  // A band beyond what the samples hold: the top bin would be NaN (issue 31).
  if (!estimator.plain && estimator.composite.f_max_hz >= rate / 2 * (1 - 1e-9))
    throw UsageError(
        fmt::format("--fmax {:g} Hz must be below the Nyquist frequency of the logs ({:g} Hz at {:g} Hz)",
                    estimator.composite.f_max_hz, rate / 2, rate));
  const bool plain = estimator.plain;
  const WelchOptions& wo = estimator.welch;
  const CompositeOptions& co = estimator.composite;
  if (two) return TwoInputs(vm, logs, paths, inputs, out, rate, estimator);
  const auto estimate = [&](const std::vector<Record>& rs) { return estimator(rs, rate); };
  FrequencyResponseEstimate f;
  if (!reference.empty()) {
    // Closed loop: the plant as (reference -> output) / (reference -> input).
    std::vector<Record> rx, ry;
    for (const Dataset& d : logs) {
      rx.push_back({d.Get(reference), d.Get(in)});
      ry.push_back({d.Get(reference), d.Get(out)});
    }
    f = ClosedLoopResponse(estimate(rx), estimate(ry));
  } else {
    std::vector<Record> records;
    for (const Dataset& d : logs) records.push_back({d.Get(in), d.Get(out)});
    f = estimate(records);
  }
  // |H|'s unit: the output's per the input's, rates and angles in degrees with --deg (as ArduPilot and
  // Betaflight users read them: deg/s per unit of the mixer).
  const bool deg = vm.count("deg") > 0;
  const auto unit_of = [&](const std::string& ch) {
    const std::string u(ChannelUnit(ch));
    if (deg && u == "rad") return std::pair<std::string, double>{"deg", 180 / std::numbers::pi};
    if (deg && u == "rad/s") return std::pair<std::string, double>{"deg/s", 180 / std::numbers::pi};
    return std::pair<std::string, double>{u.empty() ? "unit" : u, 1.0};
  };
  const auto [out_unit, out_scale] = unit_of(out);
  const auto [in_unit, in_scale] = unit_of(in);
  const std::string h_unit = fmt::format("{} per {}", out_unit, in_unit);
  for (auto& h : f.h) h *= out_scale / in_scale;
  std::optional<HandlingQualities> hq;
  if (vm.count("handling-qualities")) {
    const std::string kind = vm["handling-qualities"].as<std::string>();
    if (kind != "attitude" && kind != "rate")
      throw UsageError(fmt::format("--handling-qualities must be attitude or rate, found \"{}\"", kind));
    hq = AttitudeBandwidth(f, kind == "rate");
  }
  const auto mag = f.MagnitudeDb(), phase = f.PhaseDegUnwrapped(), edb = f.RandomErrorDb(),
             edeg = f.RandomErrorDeg();
  if (vm.count("plot")) {
    const std::string dir = vm["plot"].as<std::string>();
    EnsureFolder(dir);
    std::string msg;
    if (!PlotFrequencyResponse(dir, fmt::format("frf_{}_{}", in, out),
                               fmt::format("{} -> {} (|H| in {})", in, out, h_unit), f, {}, 0.6, &msg))
      Warn("frf", msg);
  }
  if (vm.count("csv")) {
    std::string text = "frequency_hz,magnitude_db,phase_deg,coherence,random_error_db,random_error_deg\n";
    for (std::size_t k = 0; k < f.freq_hz.size(); ++k)
      text +=
          fmt::format("{},{},{},{},{},{}\n", f.freq_hz[k], mag[k], phase[k], f.coherence[k], edb[k], edeg[k]);
    WriteFileAtomically(vm["csv"].as<std::string>(), text);
  }
  if (vm.count("json")) {
    nlohmann::json j;
    j["input"] = in;
    j["output"] = out;
    j["logs"] = paths;
    j["sample_rate_hz"] = rate;
    j["method"] = plain ? "welch" : "composite";
    j["h_unit"] = h_unit;
    if (!reference.empty()) j["reference"] = reference;  // closed loop: (r -> output) / (r -> input)
    if (plain) {
      j["window"] = f.window;
      j["segments"] = f.segments;
    }
    const auto arr = [](const std::vector<double>& v) {
      auto a = nlohmann::json::array();
      for (double x : v) a.push_back(JsonNumber(x));
      return a;
    };
    j["frequency_hz"] = arr(f.freq_hz);
    j["magnitude_db"] = arr(mag);
    j["phase_deg"] = arr(phase);
    j["coherence"] = arr(f.coherence);
    j["random_error_db"] = arr(edb);
    j["random_error_deg"] = arr(edeg);
    // The composite's excited band (response.h): false below a sweep's start and beyond its end,
    // where the estimate is reported, not fitted. Every point true for a plain estimate.
    auto excited = nlohmann::json::array();
    for (std::size_t k = 0; k < f.freq_hz.size(); ++k) excited.push_back(f.Excited(k));
    j["excited"] = excited;
    if (hq) {
      j["handling_qualities"] = {{"f180_hz", JsonNumber(hq->f180_hz)},
                                 {"bandwidth_phase_hz", JsonNumber(hq->bandwidth_phase_hz)},
                                 {"bandwidth_gain_hz", JsonNumber(hq->bandwidth_gain_hz)},
                                 {"bandwidth_hz", JsonNumber(hq->bandwidth_hz)},
                                 {"gain_limited", hq->gain_limited},
                                 {"phase_delay_s", JsonNumber(hq->phase_delay_s)},
                                 {"note", hq->note}};
    }
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format(
      "{} -> {}: {} ({} log{}, {} Hz; |H| in {})\n", in, out,
      (plain ? fmt::format("Welch H1, {}-sample {} window, {} segments", f.window,
                           wo.taper == Taper::kHann ? "Hann" : "rectangular", f.segments)
             : fmt::format("composite of {} windows", co.windows)) +
          (reference.empty() ? std::string()
                             : fmt::format(", closed loop: ({0} -> {1}) / ({0} -> {2})", reference, out, in)),
      paths.size(), paths.size() == 1 ? "" : "s", rate, h_unit);
  if (hq) {
    const auto rad = [](double hz) { return 2 * std::numbers::pi * hz; };
    std::cout << fmt::format(
        "  ADS-33 (attitude response{}): bandwidth {:.3g} Hz ({:.3g} rad/s, {}), phase -135 deg at {:.3g} "
        "Hz, 6 dB "
        "gain margin at {:.3g} Hz, -180 deg at {:.3g} Hz; phase delay {:.4g} s{}\n",
        vm["handling-qualities"].as<std::string>() == "rate" ? ", from the rate response / jw" : "",
        hq->bandwidth_hz, rad(hq->bandwidth_hz), hq->gain_limited ? "gain-limited" : "phase-limited",
        hq->bandwidth_phase_hz, hq->bandwidth_gain_hz, hq->f180_hz, hq->phase_delay_s,
        hq->note.empty() ? "" : " (" + hq->note + ")");
  }
  // The composite's excited band (lib/frequency/response.h), when some points lie outside it.
  std::size_t outside = 0;
  double lo = INFINITY, hi = -INFINITY;
  for (std::size_t k = 0; k < f.freq_hz.size(); ++k) {
    if (!f.Excited(k)) {
      ++outside;
      continue;
    }
    lo = std::min(lo, f.freq_hz[k]);
    hi = std::max(hi, f.freq_hz[k]);
  }
  if (outside > 0 && lo <= hi) {
    std::cout << fmt::format(
        "  excited {:.4g}-{:.4g} Hz (the input within 30 dB of its peak); the {} points outside are a "
        "sweep's "
        "start-up or its band's edge, reported, not fitted (--json: \"excited\")\n",
        lo, hi, outside);
  }
  std::cout << fmt::format("  {:>10} {:>9} {:>9} {:>7} {:>8} {:>8}\n", "f Hz", "|H| dB", "phase", "coh",
                           "err dB", "err deg");
  for (std::size_t k = 0; k < f.freq_hz.size(); ++k) {
    if (plain && k == 0) continue;  // DC: the means are removed
    std::cout << fmt::format("  {:>10.4g} {:>9.2f} {:>9.1f} {:>7.3f} {:>8.2f} {:>8.1f}\n", f.freq_hz[k],
                             mag[k], phase[k], f.coherence[k], edb[k], edeg[k]);
  }
  return 0;
}

}  // namespace

Command FrfCommand() {
  Command c;
  c.name = "frf";
  c.summary = "frequency response, coherence and random error of a channel pair";
  c.usage =
      "crossid frf LOG... --input CH --output CH [--range T0:T1] [--window N --overlap F --taper hann|rect] "
      "[--points N] [--fmax HZ] [--json] [--csv FILE] [--plot DIR] [--handling-qualities attitude|rate]";
  c.examples = {"crossid frf flight.log --input ua --output p",
                "crossid frf flight3.log --input sp_p --output p --fmax 40 --plot frf-fig --json"};
  c.description =
      "H1 = Gxy / Gxx from Welch-averaged spectra, the coherence gamma^2 = |Gxy|^2 / (Gxx Gyy) and the\n"
      "random error of |H| (eps = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)), n_d the independent\n"
      "averages) and of the phase (eps rad). Several LOGs are averaged segment by segment. By default a\n"
      "composite of 5 window lengths (a fifth of the longest record down to 1/16 of that, 80 % overlap,\n"
      "Hann), combined at each of --points log-spaced frequencies by their random errors (CIFER);\n"
      "--window N gives one plain Welch estimate (scipy.signal.csd / welch, --overlap 0.5, --taper hann).";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("input", po::value<std::vector<std::string>>(),
                    "input channel (ua, ue, ur, uth, ...); twice: the conditioned two-input responses")(
        "output", po::value<std::string>(), "output channel (p, q, r, phi, ...)")(
        "json", "print the response as one JSON object")("deg",
                                                         "rates and angles in degrees: |H| in deg/s per unit "
                                                         "of the mixer, as ArduPilot and Betaflight show it")(
        "csv", po::value<std::string>(), "write the response as CSV to FILE")(
        "plot", po::value<std::string>(),
        "draw the Bode plot with coherence into DIR (gnuplot: frf_IN_OUT.svg, .png, .gp, .dat)")(
        "reference", po::value<std::string>(),
        "closed-loop data: the loop's reference (setpoint or excitation); the plant as (reference -> output) "
        "/ "
        "(reference -> input)")(
        "handling-qualities", po::value<std::string>(),
        "attitude or rate: ADS-33 bandwidth and phase delay of the attitude response (a rate one divided by "
        "jw)");
    AddResponseEstimateOptions(d);
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunFrf;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
