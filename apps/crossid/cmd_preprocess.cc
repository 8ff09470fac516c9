// crossid preprocess LOG -o OUT: cut, resample (when asked), zero-phase low-pass, detrend.
#include <fmt/format.h>

#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "log/log_writer.h"
#include "preprocess/preprocess.h"
#include "preprocess/segment.h"
#include "vehicle_trims.h"

namespace crossid::cli {
namespace {

int RunPreprocess(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give one LOG");
  const auto logs = vm["log"].as<std::vector<std::string>>();
  if (!vm.count("output")) throw UsageError("give the output log with -o OUT");
  const std::string out = vm["output"].as<std::string>();
  PreprocessOptions opt;
  // 0 means "off" inside the options; a user who writes --lowpass 0 has made a mistake.
  for (const char* k : {"lowpass", "resample"}) {
    if (vm.count(k) && !(vm[k].as<double>() > 0)) {
      throw UsageError(fmt::format("--{} must be a positive number of Hz, found {}", k, vm[k].as<double>()));
    }
  }
  opt.lowpass_hz = OptionOr(vm, "lowpass", 0);
  opt.order = vm["order"].as<int>();
  opt.resample_hz = OptionOr(vm, "resample", 0);
  opt.detrend =
      ParseOptionValue("--detrend", [&] { return ParseDetrendKind(vm["detrend"].as<std::string>()); });
  if (vm.count("channels")) opt.channels = SplitList(vm["channels"].as<std::string>());
  if (vm.count("range") && vm.count("segment")) throw UsageError("give --range or --segment, not both");
  if (vm.count("range")) opt.range = RangeArgument(vm);
  if (opt.detrend == DetrendKind::kTrim) {
    if (!vm.count("params")) throw UsageError("--detrend trim needs the vehicle file: --params VEHICLE");
    opt.trims = TrimMap(VehicleFile::Load(vm["params"].as<std::string>()).params);
    if (opt.trims.empty()) {
      throw Error(vm["params"].as<std::string>(), "has no trim section: run crossid identify trim first");
    }
  }
  std::string why, field;
  if (!opt.IsValid(&why, &field)) {
    ThrowInvalidOption(why, field,
                       {{"resample_hz", "--resample"},
                        {"lowpass_hz", "--lowpass"},
                        {"order", "--order"},
                        {"range", "--range"}});
  }
  const LogReadResult in = LoadLog("preprocess", logs[0], vm.count("skip-bad-lines") > 0);
  CheckLowpassForLog(vm, in.data);
  WarnRangeBeyondLog("preprocess", vm, in.data);
  if (vm.count("segment")) {
    if (!vm.count("channel")) throw UsageError("--segment N needs --channel NAME (the perturbed input)");
    const SegmentResult seg = FindSegments(in.data, vm["channel"].as<std::string>());
    const int k = vm["segment"].as<int>();
    if (k < 1 || static_cast<std::size_t>(k) > seg.segments.size()) {
      throw Error(logs[0], fmt::format("--segment {}: {} has {} perturbation segments", k,
                                       vm["channel"].as<std::string>(), seg.segments.size()));
    }
    const Segment& s = seg.segments[static_cast<std::size_t>(k - 1)];
    opt.range = std::make_pair(s.t0, s.t1);
  }
  const PreprocessResult res = Preprocess(in.data, opt);
  WriteLogFile(res.data, out);
  if (vm.count("json")) {
    nlohmann::json j;
    j["input"] = logs[0];
    j["output"] = out;
    j["samples"] = res.data.size();
    j["t_start"] = res.data.t().front();
    j["t_end"] = res.data.t().back();
    j["steps"] = res.steps;
    if (res.filter) j["filter"] = {{"b", res.filter->b}, {"a", res.filter->a}};
    PrintJson(j);
  } else {
    std::cout << fmt::format("{} -> {}: {} samples, {:.3f}-{:.3f} s\n", logs[0], out, res.data.size(),
                             res.data.t().front(), res.data.t().back());
    for (const auto& s : res.steps) std::cout << "  " << s << "\n";
  }
  return 0;
}

}  // namespace

Command PreprocessCommand() {
  Command c;
  c.name = "preprocess";
  c.summary = "cut, low-pass filter (zero phase) and detrend a log";
  c.usage =
      "crossid preprocess LOG -o OUT [--range T0:T1 | --segment N --channel NAME] [--resample HZ]\n"
      "                          [--lowpass HZ] [--order N] [--detrend none|mean|linear|trim] [--params P]";
  c.examples = {"crossid preprocess flight.log -o cut.log --range 10:70",
                "crossid preprocess flight.log -o slow.log --resample 100"};
  c.description =
      "Stages run in this order: range cut, resampling (only when asked), Butterworth low-pass\n"
      "applied forward and backward (scipy.signal.filtfilt; no phase lag, the same filter on\n"
      "every channel so inputs and outputs keep their timing), detrend. Channels t and mode are\n"
      "never filtered. A filter over a time base with gaps is refused: cut or resample first.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("output,o", po::value<std::string>(), "output log (written atomically)")(
        "range", po::value<std::string>(), "keep T0 <= t <= T1 (seconds; either side may be empty)")(
        "segment", po::value<int>(), "keep the Nth perturbation segment (1-based) of --channel")(
        "channel", po::value<std::string>(), "input channel whose segments --segment counts")(
        "resample", po::value<double>(), "resample onto a uniform grid at HZ (linear interpolation)")(
        "lowpass", po::value<double>(), "Butterworth low-pass cut-off (Hz)")(
        "order", po::value<int>()->default_value(4), "order of the designed Butterworth filter")(
        "detrend", po::value<std::string>()->default_value("none"), "none, mean, linear or trim")(
        "params,p", po::value<std::string>(), "vehicle file (its trims, for --detrend trim)")(
        "channels", po::value<std::string>(), "comma-separated channels to filter / detrend (default: all)")(
        "json", "print the result as one JSON object");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunPreprocess;
  c.positional = "log";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
