// crossid view LOG [CHANNELS...]: the log's channels over time and their spectra in one interactive
// page (lib/report/view.h), for a crossid log or any file crossid imports (ULog, DataFlash, a
// Betaflight blackbox, ulog2csv and blackbox_decode CSVs), read as `crossid import` reads it.
#include <fmt/format.h>

#include <iostream>

#include "blackbox/blackbox.h"
#include "cli.h"
#include "common/error.h"
#include "common/suggest.h"
#include "dataflash/dataflash.h"
#include "importers/importers.h"
#include "log/log_reader.h"
#include "report/view.h"
#include "ulog/ulog.h"

namespace crossid::cli {
namespace {

int RunView(const po::variables_map& vm) {
  if (!vm.count("args")) throw UsageError("give the LOG (and, if you like, the CHANNELS to draw)");
  std::vector<std::string> args = vm["args"].as<std::vector<std::string>>();
  const std::string path = args.front();
  LogViewOptions o;
  o.channels.assign(args.begin() + 1, args.end());
  if (vm.count("max-channels")) {
    const int n = vm["max-channels"].as<int>();
    if (n < 1 || n > 1000) throw UsageError("--max-channels must be 1..1000");
    o.max_channels = static_cast<std::size_t>(n);
  }
  const bool foreign =
      LooksLikeUlog(path) || LooksLikeDataflash(path) || LooksLikeBlackboxFile(path) || IsForeignLog(path);
  Dataset d;
  if (foreign) {
    ImportOptions io;
    if (vm.count("log")) {
      const int n = vm["log"].as<int>();
      if (n < 1 || n > 1000)
        throw UsageError("--log must be a log number from 1 (crossid info FILE.bbl lists them)");
      io.log = n;
    }
    d = ImportFlight({path}, io);
  } else {
    if (vm.count("log")) throw UsageError("--log is for a Betaflight blackbox file of several logs");
    LogReadResult in = LoadLog("view", path, vm.count("skip-bad-lines") > 0);
    SuggestChannels(path, in, o.channels);
    d = std::move(in.data);
  }
  std::vector<std::string> names;
  for (const auto& c : d.channels()) names.push_back(c.name);
  for (const std::string& c : o.channels) {
    if (!d.Has(c)) throw Error(path, fmt::format("no channel {}{}", c, DidYouMean(c, names)));
  }
  if (vm.count("range")) {
    const auto [t0, t1] = RangeArgument(vm);
    if (t1 <= d.t().front() || t0 >= d.t().back())
      throw UsageError(fmt::format("--range {} lies outside {} ({:.3f}-{:.3f} s)",
                                   vm["range"].as<std::string>(), path, d.t().front(), d.t().back()));
    WarnRangeBeyondLog("view", vm, d);
    d = d.Slice(t0, t1);
  }
  const std::string dir = vm.count("output") ? vm["output"].as<std::string>() : PathStem(path) + "-view";
  const LogViewResult r = WriteLogView(dir, path, d, o);
  if (!r.left.empty())
    Warn("view", fmt::format("{}: {} channels not drawn (over --max-channels {}); give them as CHANNELS",
                             path, r.left.size(), o.max_channels));
  std::cout << fmt::format("{}: {} channels over {:.2f} s\n", r.index, r.shown.size(), d.Duration());
  return 0;
}

}  // namespace

Command ViewCommand() {
  Command c;
  c.name = "view";
  c.summary = "a log's channels over time and their spectra, in an interactive page";
  c.usage = "crossid view LOG [CHANNEL...] [-o DIR] [--range T0:T1] [--max-channels N] [--log N]";
  c.examples = {"crossid view data/flights/cruise_roll_val.log p ua -o roll-view",
                "crossid view btfl_001.bbl --log 3 p q sp_p m1 --range 10:20"};
  c.description =
      "Writes DIR/index.html (default: LOGSTEM-view/): the log's channels over time, grouped by unit, "
      "their power spectra, each channel's unit, range and spread, and the log's metadata (what an "
      "import kept of the firmware's settings). Zoom by dragging or Ctrl+wheel, Shift+drag to pan, "
      "double-click to see all; the time panels move together. LOG is a crossid log or any file crossid "
      "imports (ULog, DataFlash .bin, Betaflight .bbl, ulog2csv and blackbox_decode CSVs). Without "
      "CHANNELS, the first --max-channels (16) of the log.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("output,o", po::value<std::string>(), "the page's folder (default LOGSTEM-view)")(
        "range", po::value<std::string>(), "only T0:T1 (s)")("max-channels", po::value<int>(),
                                                             "without CHANNELS, draw at most N (default 16)")(
        "log", po::value<int>(), "a blackbox file's log N (crossid info FILE.bbl lists them)");
    AddLogReadOptions(d);
    return d;
  };
  c.run = RunView;
  c.positional = "args";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
