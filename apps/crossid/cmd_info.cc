// crossid info LOG... : what a log holds (channels, rate, duration, gaps, ranges, metadata).
#include <fmt/format.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <optional>

#include "blackbox/blackbox.h"
#include "cli.h"
#include "common/error.h"
#include "common/limits.h"
#include "common/text.h"
#include "controller/px4_rate.h"
#include "dataflash/dataflash.h"
#include "dataset/channels.h"
#include "dataset/summary.h"
#include "dataset/timing.h"
#include "log/log_reader.h"
#include "preprocess/signal.h"
#include "ulog/ulog.h"

namespace crossid::cli {
namespace {

nlohmann::json InfoJson(const LogReadResult& res, const TimingReport& tr) {
  const Dataset& d = res.data;
  nlohmann::json j;
  j["file"] = d.source();
  j["samples"] = d.size();
  j["t_start"] = d.t().front();
  j["t_end"] = d.t().back();
  j["duration"] = d.Duration();
  j["default_layout"] = res.report.default_layout;
  j["rate_hz"] = JsonNumber(tr.nominal_rate_hz);
  j["measured_rate_hz"] = JsonNumber(tr.measured_rate_hz);
  j["timing"] = {{"median_dt", tr.median_dt},
                 {"mean_dt", tr.mean_dt},
                 {"jitter_rms", tr.jitter_rms},
                 {"jitter_max", tr.jitter_max},
                 {"gaps", tr.gap_count},
                 {"missing_samples", tr.missing_samples},
                 {"jitter_events", tr.jitter_count},
                 {"rate_mismatch", tr.rate_mismatch}};
  auto events = nlohmann::json::array();
  for (const auto& e : tr.events) {
    events.push_back({{"kind", e.kind == TimingEvent::Kind::kGap ? "gap" : "jitter"},
                      {"t", e.t},
                      {"dt", e.dt},
                      {"missing", e.missing}});
  }
  j["timing"]["events"] = events;
  nlohmann::json meta = nlohmann::json::object();
  for (const auto& [k, v] : d.metadata().entries()) meta[k] = v;
  j["metadata"] = meta;
  auto chans = nlohmann::json::array();
  const auto add = [&](const std::string& name, std::span<const double> v) {
    const ChannelSummary s = Summarise(v);
    chans.push_back({{"name", name},
                     {"unit", std::string(ChannelUnit(name))},
                     {"known", FindChannelSpec(name) != nullptr},
                     {"min", JsonNumber(s.min)},
                     {"max", JsonNumber(s.max)},
                     {"mean", JsonNumber(s.mean)},
                     {"nan", s.missing}});
  };
  add("t", d.t());
  for (const auto& c : d.channels()) add(c.name, c.values);
  j["channels"] = chans;
  auto skipped = nlohmann::json::array();
  for (const auto& s : res.report.skipped) skipped.push_back({{"line", s.line}, {"message", s.message}});
  j["skipped_lines"] = {{"count", res.report.skipped_count}, {"lines", skipped}};
  auto warnings = nlohmann::json::array();
  for (const auto& w : res.report.warnings) warnings.push_back({{"line", w.line}, {"message", w.message}});
  j["warnings"] = warnings;
  return j;
}

void PrintInfoText(const LogReadResult& res, const TimingReport& tr, std::ostream& out) {
  const Dataset& d = res.data;
  out << d.source() << "\n";
  out << fmt::format("  samples    {} over {:.3f} s (t {:.3f} .. {:.3f}){}\n", d.size(), d.Duration(),
                     d.t().front(), d.t().back(), res.report.default_layout ? ", default column layout" : "");
  const bool from_meta = d.metadata().Find("rate_hz") != nullptr;
  out << fmt::format("  rate       {:g} Hz nominal{}, {:.3f} Hz measured (median dt {:.5f} s){}\n",
                     tr.nominal_rate_hz, from_meta ? " (rate_hz)" : " (from the data)", tr.measured_rate_hz,
                     tr.median_dt, tr.rate_mismatch ? "  <- rate_hz disagrees with the data" : "");
  out << fmt::format(
      "  timing     {} gaps ({} samples missing), {} jitter events; jitter rms {:.2e} s, max {:.2e} s\n",
      tr.gap_count, tr.missing_samples, tr.jitter_count, tr.jitter_rms, tr.jitter_max);
  for (const auto& e : tr.events) {
    if (e.kind == TimingEvent::Kind::kGap) {
      out << fmt::format("    gap at t = {:.3f} s: dt {:.4f} s, about {} samples missing\n", e.t, e.dt,
                         e.missing);
    } else {
      out << fmt::format("    jitter at t = {:.3f} s: dt {:.4f} s\n", e.t, e.dt);
    }
  }
  if (tr.gap_count + tr.jitter_count > tr.events.size()) {
    out << fmt::format("    ... {} more\n", tr.gap_count + tr.jitter_count - tr.events.size());
  }
  if (!d.metadata().empty()) {
    out << "  metadata\n";
    for (const auto& [k, v] : d.metadata().entries()) out << fmt::format("    {}: {}\n", k, v);
  }
  if (res.report.skipped_count) {
    out << fmt::format("  skipped    {} bad lines\n", res.report.skipped_count);
    for (const auto& s : res.report.skipped) out << fmt::format("    line {}: {}\n", s.line, s.message);
  }
  out << fmt::format("  channels ({})\n", d.channels().size() + 1);
  out << fmt::format("    {:<10} {:<6} {:>12} {:>12} {:>12} {:>6}\n", "name", "unit", "min", "max", "mean",
                     "nan");
  const auto row = [&](std::string_view name, std::span<const double> v) {
    const ChannelSummary s = Summarise(v);
    const std::string_view known = ChannelUnit(name);
    const std::string_view unit = known.empty() ? std::string_view("?") : known;
    out << fmt::format("    {:<10} {:<6} {:>12.5g} {:>12.5g} {:>12.5g} {:>6}\n", name, unit, s.min, s.max,
                       s.mean, s.missing);
  };
  row("t", d.t());
  for (const auto& c : d.channels()) row(c.name, c.values);
}

// The rate controller's and the filters' settings a Betaflight header carries (as PIDtoolbox shows
// them; docs/closed-loop.md reads them into the controller model), by blackbox_decode's names, each
// with its label and whether it starts a group of the text line.
struct BlackboxSetting {
  const char* key;
  const char* label;
  bool group;
};
const std::vector<BlackboxSetting>& BlackboxSettings() {
  static const std::vector<BlackboxSetting> kSettings = {{"rollPID", "PID roll", true},
                                                         {"pitchPID", "pitch", false},
                                                         {"yawPID", "yaw", false},
                                                         {"feedforward_weight", "feedforward", true},
                                                         {"d_min", "d_min", true},
                                                         {"tpa_rate", "TPA %", true},
                                                         {"tpa_breakpoint", "above", false},
                                                         {"dterm_lowpass_hz", "D-term lowpass Hz", true},
                                                         {"dterm_lowpass_dyn_hz", "dynamic", false},
                                                         {"dterm_lowpass2_hz", "lowpass2", false},
                                                         {"gyro_lowpass_hz", "gyro lowpass Hz", true},
                                                         {"gyro_lowpass_dyn_hz", "dynamic", false},
                                                         {"gyro_lowpass2_hz", "lowpass2", false},
                                                         {"rc_rates", "rates: rc", true},
                                                         {"rates", "super", false},
                                                         {"rc_expo", "expo", false},
                                                         {"looptime", "looptime us", true},
                                                         {"pid_process_denom", "PID denom", false}};
  return kSettings;
}

nlohmann::json BlackboxSettingsJson(const BlackboxLog& l) {
  nlohmann::json j = nlohmann::json::object();
  for (const BlackboxSetting& b : BlackboxSettings())
    if (const std::string* v = l.Header(b.key)) j[b.key] = *v;
  return j;
}

// "PID roll 47,85,38 pitch 49,90,40 yaw 32,90,0; feedforward ...; ..." of the settings the header
// has; empty when it has none.
std::string BlackboxSettingsText(const BlackboxLog& l) {
  std::string out;
  for (const BlackboxSetting& b : BlackboxSettings()) {
    const std::string* v = l.Header(b.key);
    if (!v) continue;
    out += fmt::format("{}{} {}", out.empty() ? "" : b.group ? "; " : " ", b.label, EscapeForTerminal(*v));
  }
  return out;
}

int RunInfo(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give at least one LOG");
  const auto logs = vm["log"].as<std::vector<std::string>>();
  const bool json = vm.count("json") > 0;
  LogReadOptions opt;
  opt.skip_bad_lines = vm.count("skip-bad-lines") > 0;
  nlohmann::json all = nlohmann::json::array();
  bool first = true;
  for (const auto& path : logs) {
    // A DataFlash or ULog file: what it is and which command reads it (issue 31).
    if (const char* kind = LooksLikeDataflash(path) ? "ArduPilot DataFlash log"
                           : LooksLikeUlog(path)    ? "PX4 ULog"
                                                    : nullptr) {
      const bool df = LooksLikeDataflash(path);
      const std::string see =
          fmt::format("crossid {} {} lists its {}; crossid import {} -o LOG makes a crossid log of it",
                      df ? "dataflash" : "ulog", path,
                      df ? "messages, parameters and modes" : "topics and parameters", path);
      // The firmware's rate and attitude controllers, their filters and the loop's rate, as
      // PIDtoolbox shows a Betaflight header's (issue 31): the last value of each name.
      std::vector<std::pair<std::string, double>> ctl;
      if (df) {
        const DataflashLog log = ReadDataflash(path, {{"PARM"}});  // the parameters only
        std::map<std::string, double> last;
        for (const auto& [k, v] : log.parameters) {
          if (k.rfind("ATC_RAT_", 0) == 0 || k.rfind("ATC_ANG_", 0) == 0 || k.rfind("INS_HNTCH_", 0) == 0 ||
              k == "INS_GYRO_FILTER" || k == "SCHED_LOOP_RATE" || k == "ATC_INPUT_TC")
            last[k] = v;
        }
        ctl.assign(last.begin(), last.end());
      } else {
        const UlogFile u = ReadUlog(path);
        for (const auto& [k, v] : u.parameters)
          if (IsPx4ControllerParameter(k)) ctl.emplace_back(k, v);
      }
      nlohmann::json j = {{"file", path}, {"format", df ? "dataflash" : "ulog"}, {"see", see}};
      for (const auto& [k, v] : ctl) j["controller"][k] = v;
      all.push_back(j);
      if (!json) {
        std::cout << fmt::format("{}: {}: {}\n", path, kind, see);
        std::string line;
        for (const auto& [k, v] : ctl) line += fmt::format("{}{} {:.6g}", line.empty() ? "" : ", ", k, v);
        if (!line.empty()) std::cout << fmt::format("  controller (its parameters): {}\n", line);
      }
      continue;
    }
    if (LooksLikeBlackboxFile(path)) {  // a raw blackbox file: its logs
      const std::vector<BlackboxLog> bl = ReadBlackboxLogs(path, false);
      nlohmann::json j = {{"file", path}, {"format", "blackbox"}, {"logs", nlohmann::json::array()}};
      if (!json)
        std::cout << fmt::format("{}: Betaflight blackbox, {} log{}\n", path, bl.size(),
                                 bl.size() == 1 ? "" : "s");
      // The first warnings, then a count: a file of thousands of damaged logs is not thousands of lines.
      constexpr std::size_t kWarnings = 20;
      std::size_t warned = 0, unsaid = 0;
      for (const BlackboxLog& l : bl)
        for (const auto& w : l.warnings) {
          if (warned++ < kWarnings)
            Warn("info", path + ": " + w);
          else
            ++unsaid;
        }
      if (unsaid)
        Warn("info",
             fmt::format(
                 "{}: {} more warnings like these (the table says which logs are damaged or cut short)", path,
                 unsaid));
      for (const BlackboxLog& l : bl) {
        const double t0 = l.rows() ? static_cast<double>(l.Value(0, 1)) : 0;
        const double t1 = l.rows() ? static_cast<double>(l.Value(l.rows() - 1, 1)) : 0;
        const std::string* craft = l.Header("Craft name");
        j["logs"].push_back({{"index", l.index},
                             {"offset", l.offset},
                             {"bytes", l.size},
                             {"firmware", l.Firmware()},
                             {"craft", craft ? *craft : ""},
                             {"main_frames", l.rows()},
                             {"duration", (t1 - t0) * 1e-6},
                             {"i_frames", l.stats.i_frames},
                             {"p_frames", l.stats.p_frames},
                             {"slow_frames", l.stats.s_frames},
                             {"gps_frames", l.stats.g_frames},
                             {"events", l.stats.e_frames},
                             {"corrupt_frames", l.stats.corrupt_frames},
                             {"ended", l.stats.ended},
                             {"settings", BlackboxSettingsJson(l)}});
        if (!json) {
          std::cout << fmt::format(
              "  log {}: byte {}, {} bytes, {}{}; {} main frames over {:.2f} s (I {}, P {}), {} slow, {} "
              "GPS, {} "
              "events, {} damaged\n",
              l.index, l.offset, l.size, EscapeForTerminal(l.Firmware()),
              craft && !craft->empty() ? ", " + EscapeForTerminal(*craft) : "", l.rows(), (t1 - t0) * 1e-6,
              l.stats.i_frames, l.stats.p_frames, l.stats.s_frames, l.stats.g_frames, l.stats.e_frames,
              l.stats.corrupt_frames);
          if (const std::string t = BlackboxSettingsText(l); !t.empty()) std::cout << "    " << t << "\n";
        }
      }
      all.push_back(j);
      continue;
    }
    const LogReadResult res = ReadLog(path, opt);
    for (const auto& w : res.report.warnings) Warn("info", fmt::format("{}:{}: {}", path, w.line, w.message));
    if (res.report.skipped_count) {
      Warn("info",
           fmt::format("{}: skipped {} bad lines (first at line {}: {})", path, res.report.skipped_count,
                       res.report.skipped.front().line, res.report.skipped.front().message));
    }
    const TimingReport tr = AnalyseTiming(res.data);
    std::optional<Spectrum> sp;
    std::string spec_channel;
    if (vm.count("spectrum")) {
      spec_channel = vm["spectrum"].as<std::string>();
      const std::size_t nper = vm["nperseg"].as<std::size_t>();
      if (nper < 8 || nper > kMaxGridSamples) {  // the FFT buffers are sized by it
        throw UsageError(fmt::format("--nperseg must be 8 .. {} samples, found {}", kMaxGridSamples, nper));
      }
      if (tr.gap_count) {
        Warn("info", fmt::format("{}: {} gaps in the time base: the spectrum treats the samples as uniform",
                                 path, tr.gap_count));
      }
      try {
        sp = WelchSpectrum(res.data.Get(spec_channel), tr.nominal_rate_hz, vm["nperseg"].as<std::size_t>());
      } catch (const Error& e) {
        throw Error(path, fmt::format("--spectrum {}: {}", spec_channel, e.reason()));
      }
    }
    if (json) {
      // JSON carries UTF-8 only: a name it cannot carry is the log's fault, said with the name.
      for (const auto& c : res.data.channels()) {
        if (!IsUtf8(c.name)) {
          throw Error(path,
                      fmt::format("column {} is not UTF-8 text: --json cannot carry it (rename the column)",
                                  QuoteForMessage(c.name)));
        }
      }
      for (const auto& [k, v] : res.data.metadata().entries()) {
        if (!IsUtf8(k) || !IsUtf8(v)) {
          throw Error(
              path, fmt::format("metadata {} is not UTF-8 text: --json cannot carry it", QuoteForMessage(k)));
        }
      }
      nlohmann::json j = InfoJson(res, tr);
      if (sp) {
        j["spectrum"] = {
            {"channel", spec_channel}, {"band_lo_hz", sp->band_lo_hz}, {"band_hi_hz", sp->band_hi_hz},
            {"peak_hz", sp->peak_hz},  {"power", sp->total_power},     {"freq_hz", sp->freq_hz},
            {"psd", sp->psd}};
      }
      all.push_back(j);
    } else {
      if (!first) std::cout << "\n";
      PrintInfoText(res, tr, std::cout);
      if (sp) {
        std::cout << fmt::format("  spectrum of {} (Welch, Hann {} samples, 50 % overlap)\n", spec_channel,
                                 std::min(vm["nperseg"].as<std::size_t>(), res.data.size()));
        std::cout << fmt::format(
            "    95 % of the power in {:.3f}-{:.3f} Hz; peak at {:.3f} Hz; variance {:.4g}\n", sp->band_lo_hz,
            sp->band_hi_hz, sp->peak_hz, sp->total_power);
      }
    }
    first = false;
  }
  if (json) PrintJson(all.size() == 1 ? all[0] : nlohmann::json{{"logs", all}});
  return 0;
}

}  // namespace

Command InfoCommand() {
  Command c;
  c.name = "info";
  c.summary = "show what a log holds: channels, rate, duration, gaps, ranges, metadata";
  c.usage = "crossid info LOG... [--json] [--skip-bad-lines] [--spectrum CHANNEL [--nperseg N]]";
  c.examples = {"crossid info flight.log", "crossid info btfl_001.bbl",
                "crossid info flight.log --spectrum p --json"};
  c.description =
      "Reads each LOG (crossid text log) and prints its sample count, duration, nominal and\n"
      "measured rate, timing gaps and jitter (reported, never resampled), metadata, and per\n"
      "channel the unit, min, max, mean and count of missing (nan) values.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("json", "print one JSON object on stdout (with several logs: {\"logs\": [...]})")(
        "skip-bad-lines", "skip malformed data lines (each counted and reported) instead of failing")(
        "spectrum", po::value<std::string>(),
        "Welch power spectrum of CHANNEL and the band holding 95 % of its power")(
        "nperseg", po::value<std::size_t>()->default_value(256), "Welch segment length (samples)");
    return d;
  };
  c.run = RunInfo;
  c.positional = "log";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
