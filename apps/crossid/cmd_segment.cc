// crossid segment LOG --channel NAME: the perturbation windows of one input channel.
#include <fmt/format.h>
#include <sys/stat.h>

#include <iostream>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "common/run_info.h"
#include "importers/importers.h"
#include "log/log_writer.h"
#include "preprocess/segment.h"

namespace crossid::cli {
namespace {

// crossid segment LOG.bin --systemid: the SystemID sweeps of an ArduPilot log.
int RunSystemIdSweeps(const std::string& path, bool json) {
  const std::vector<SystemIdSweep> sweeps = SystemIdSweeps(path);
  if (json) {
    nlohmann::json j;
    j["file"] = path;
    auto arr = nlohmann::json::array();
    for (const SystemIdSweep& w : sweeps) {
      arr.push_back({{"index", w.index},
                     {"axis", w.axis},
                     {"axis_name", w.axis_name},
                     {"magnitude", w.magnitude},
                     {"f_start_hz", w.f_start_hz},
                     {"f_stop_hz", w.f_stop_hz},
                     {"fade_in_s", w.fade_in_s},
                     {"const_freq_s", w.const_freq_s},
                     {"record_s", w.record_s},
                     {"fade_out_s", w.fade_out_s},
                     {"declared_s", w.declared_s},
                     {"t0", w.t0},
                     {"t1", w.t1},
                     {"left_s", w.left_s},
                     {"rows", w.rows},
                     {"rate_hz", w.rate_hz},
                     {"input", w.input},
                     {"output", w.output}});
    }
    j["sweeps"] = arr;
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format("{}: {} SystemID sweep{}\n", path, sweeps.size(), sweeps.size() == 1 ? "" : "s");
  for (const SystemIdSweep& w : sweeps) {
    std::cout << fmt::format(
        "  {:>2}  SID_AXIS {} ({}), {:g} to {:g} Hz, magnitude {:g}; chirp {:.3f}-{:.3f} s ({:.2f} s of a "
        "declared {:g} s, {} rows at {:.0f} Hz); SIDS at {:.3f} s, SIDD until {:.3f} s\n",
        w.index, w.axis, w.axis_name, w.f_start_hz, w.f_stop_hz, w.magnitude, w.t0, w.t1, w.t1 - w.t0,
        w.record_s, w.rows, w.rate_hz, w.declared_s, w.left_s);
    // Commands that work when pasted (issue 31): the import records the held mixer and the loop's
    // sampling instant, which identify then uses; the structure is the axis's natural one.
    const std::string log = fmt::format("sweep{}.log", w.index);
    std::cout << fmt::format("      crossid import {} --systemid {} -o {}\n", ShellWord(path), w.index, log);
    if (!w.output.empty()) {
      const char* structure = w.axis >= 7 && w.axis <= 9 ? "P1D" : w.axis == 13 ? "P1D" : "P2D";
      std::cout << fmt::format(
          "      crossid identify process {} --input {} --output {} --structure {} -p vehicle.yaml\n", log,
          w.input, w.output, structure);
    }
  }
  return 0;
}

int RunSegment(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give one LOG");
  if (vm.count("systemid"))
    return RunSystemIdSweeps(vm["log"].as<std::vector<std::string>>()[0], vm.count("json") > 0);
  if (!vm.count("channel"))
    throw UsageError("give the input channel with --channel NAME (ua, ue, uth, ur, ...)");
  const std::string path = vm["log"].as<std::vector<std::string>>()[0];
  const std::string channel = vm["channel"].as<std::string>();
  SegmentOptions opt;
  opt.threshold = OptionOr(vm, "threshold", 0);
  opt.min_duration_s = OptionOr(vm, "min-duration", opt.min_duration_s);
  opt.merge_gap_s = OptionOr(vm, "merge-gap", opt.merge_gap_s);
  opt.window_s = OptionOr(vm, "window", opt.window_s);
  std::string why;
  if (!opt.IsValid(&why)) throw UsageError(why);
  const LogReadResult in = LoadLog("segment", path, vm.count("skip-bad-lines") > 0);
  const SegmentResult res = FindSegments(in.data, channel, opt);
  std::vector<std::string> written;
  if (vm.count("split")) {
    const std::string dir = vm["split"].as<std::string>();
    EnsureFolder(dir);
    for (std::size_t k = 0; k < res.segments.size(); ++k) {
      const Segment& s = res.segments[k];
      Dataset part = in.data.SliceIndex(s.first, s.last + 1);
      part.metadata().Set(
          "segment", fmt::format("{} of {} on {}: {}-{} s (from {})", k + 1, res.segments.size(), channel,
                                 FormatDouble(s.t0), FormatDouble(s.t1), path));
      const std::string out = fmt::format("{}/{}_{}_seg{}.log", dir, PathStem(path), channel, k + 1);
      RefuseLinkInFolder(out);  // a link planted in the folder is not followed
      WriteLogFile(part, out);
      written.push_back(out);
    }
  }
  if (vm.count("json")) {
    nlohmann::json j;
    j["file"] = path;
    j["channel"] = channel;
    j["hover_level"] = res.hover_level;
    j["noise_rms"] = res.noise_rms;
    j["threshold"] = res.threshold;
    auto segs = nlohmann::json::array();
    for (std::size_t k = 0; k < res.segments.size(); ++k) {
      const Segment& s = res.segments[k];
      nlohmann::json e = {{"t0", s.t0},
                          {"t1", s.t1},
                          {"duration", s.t1 - s.t0},
                          {"rms", s.rms},
                          {"band_lo_hz", s.band_lo_hz},
                          {"band_hi_hz", s.band_hi_hz},
                          {"peak_hz", s.peak_hz}};
      if (k < written.size()) e["file"] = written[k];
      segs.push_back(e);
    }
    j["segments"] = segs;
    PrintJson(j);
    return 0;
  }
  std::cout << fmt::format("{}: {} perturbation segments on {} (hover level {:.4f}, threshold {:.4f} RMS)\n",
                           path, res.segments.size(), channel, res.hover_level, res.threshold);
  if (!res.segments.empty()) {
    std::cout << fmt::format("  {:>3} {:>9} {:>9} {:>8} {:>8} {:>15}\n", "#", "start s", "end s", "dur s",
                             "rms", "band (95 %) Hz");
  }
  for (std::size_t k = 0; k < res.segments.size(); ++k) {
    const Segment& s = res.segments[k];
    std::cout << fmt::format("  {:>3} {:>9.2f} {:>9.2f} {:>8.2f} {:>8.4f} {:>7.2f}-{:<7.2f}{}\n", k + 1, s.t0,
                             s.t1, s.t1 - s.t0, s.rms, s.band_lo_hz, s.band_hi_hz,
                             k < written.size() ? "  -> " + written[k] : "");
  }
  return 0;
}

}  // namespace

Command SegmentCommand() {
  Command c;
  c.name = "segment";
  c.summary = "find the perturbation segments (sweeps between hovers) of one input channel";
  c.usage =
      "crossid segment LOG --channel NAME [--json] [--split DIR] [--threshold X] [--min-duration S]\n"
      "       crossid segment LOG.bin --systemid [--json]";
  c.examples = {"crossid segment flight.log --channel ua", "crossid segment sweep.bin --systemid"};
  c.description =
      "A segment is a stretch where the moving RMS of the input about its hover level stays above\n"
      "a threshold (automatic: 4 x the hover noise, or a quarter of the strongest excitation),\n"
      "bridged over short quiet spells and at least --min-duration long. For each: start, end,\n"
      "RMS amplitude and the band that holds 95 % of its power. --split writes one log each.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("channel", po::value<std::string>(), "the perturbed input channel")(
        "json", "print the result as one JSON object")("split", po::value<std::string>(),
                                                       "write each segment as DIR/<log>_<channel>_segN.log")(
        "threshold", po::value<double>(), "moving-RMS threshold (input units); default automatic")(
        "min-duration", po::value<double>(), "shortest segment, s (default 5)")(
        "merge-gap", po::value<double>(), "quiet spells shorter than this are bridged, s (default 1.5)")(
        "window", po::value<double>(), "moving-RMS window, s (default 1)")(
        "systemid", "LOG is an ArduPilot .bin: list its SystemID sweeps (axis, band, magnitude, times)");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunSegment;
  c.positional = "log";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
