// crossid import FILE... -o LOG: PX4 ULog, PX4 ulog2csv CSVs or a Betaflight blackbox_decode CSV to a crossid
// log.
#include <fmt/format.h>

#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "importers/importers.h"
#include "log/log_writer.h"

namespace crossid::cli {
namespace {

int RunImport(const po::variables_map& vm) {
  if (!vm.count("file")) throw UsageError("give the file(s) to import");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  ImportOptions o;
  const std::string prof = vm["profile"].as<std::string>();
  if (prof == "px4")
    o.profile = ImportProfile::kPx4;
  else if (prof == "betaflight")
    o.profile = ImportProfile::kBetaflight;
  else if (prof != "auto")
    throw UsageError("--profile must be auto, px4 or betaflight");
  o.rate_hz = RangeOption(vm, "rate", 1e-3, 1e5, 0);
  if (vm.count("rate") && !(o.rate_hz > 0)) throw UsageError("--rate must be a positive number of Hz");
  if (vm.count("instance")) {
    for (const auto& spec : vm["instance"].as<std::vector<std::string>>()) {
      const auto colon = spec.rfind(':');
      const std::string topic = colon == std::string::npos ? "" : spec.substr(0, colon);
      const std::string n = colon == std::string::npos ? "" : spec.substr(colon + 1);
      if (topic.empty() || n.empty() || n.size() > 3 ||
          n.find_first_not_of("0123456789") != std::string::npos || std::stoi(n) > 255) {
        throw UsageError(
            fmt::format("--instance must be TOPIC:N with N a multi-instance 0..255, found {}", spec));
      }
      o.instances[topic] = std::stoi(n);
    }
  }
  if (vm.count("systemid")) {
    const int n = vm["systemid"].as<int>();
    if (n < 1)
      throw UsageError("--systemid must be a sweep number from 1 (crossid segment LOG.bin --systemid)");
    o.systemid = n;
  }
  if (vm.count("log")) {
    const int n = vm["log"].as<int>();
    if (n < 1 || n > 1000)
      throw UsageError("--log must be a log number from 1 (crossid info FILE.bbl lists them)");
    o.log = n;
  }
  const auto files = vm["file"].as<std::vector<std::string>>();
  Dataset d = ImportFlight(files, o);
  if (const std::string* w = d.metadata().Find("import_nonfinite"))
    Warn("import", fmt::format("{}: {}", files[0], *w));
  const std::string out = vm["output"].as<std::string>();
  WriteLogFile(d, out);
  std::string chans;
  for (const auto& c : d.channels()) {
    chans += ' ';
    chans += c.name;
  }
  std::cout << fmt::format("{}: {} samples over {:.2f} s at {} Hz from {} file{} ({}):{}\n", out, d.size(),
                           d.Duration(), *d.metadata().Find("rate_hz"), files.size(),
                           files.size() > 1 ? "s" : "", *d.metadata().Find("source_format"), chans);
  return 0;
}

}  // namespace

Command ImportCommand() {
  Command c;
  c.name = "import";
  c.summary =
      "PX4 ULog, PX4 ulog2csv CSV, ArduPilot DataFlash, Betaflight blackbox (.bbl, .BFL) or its "
      "blackbox_decode CSV to a "
      "crossid log";
  c.usage =
      "crossid import FILE... -o LOG [--profile auto|px4|betaflight] [--rate HZ] [--instance TOPIC:N]... "
      "[--systemid N] [--log N]";
  c.examples = {"crossid import log1.ulg -o flight.log", "crossid import btfl_001.bbl --log 3 -o flight3.log",
                "crossid import sweep.bin --systemid 1 -o sweep.log"};
  c.description =
      "Topics and fields map onto crossid channels in SI units, resampled onto one uniform time base by\n"
      "explicit linear interpolation (NaN outside a topic's span): body rates p q r, rate setpoints sp_p\n"
      "sp_q sp_r sp_thrust, sticks ua ue uth ur, motors m1..m4 in our rotor order, attitude, specific force\n"
      "fx fy fz; ArduPilot's controller outputs ctl_roll ctl_pitch ctl_yaw ctl_thrust, mode ap_mode and "
      "SystemID\n"
      "gyro sid_p sid_q sid_r. docs/import.md gives every mapping.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("output,o", po::value<std::string>(), "output crossid log")(
        "profile", po::value<std::string>()->default_value("auto"), "auto, px4 or betaflight")(
        "rate", po::value<double>(), "time base rate, Hz (default: the rate-setpoint topic's)")(
        "instance", po::value<std::vector<std::string>>()->composing(),
        "TOPIC:N reads PX4 multi-instance N of TOPIC (default 0; repeatable)")(
        "log", po::value<int>(), "Betaflight blackbox: the log N (1-based) of a file of several")(
        "systemid", po::value<int>(),
        "ArduPilot: cut to SystemID sweep N (1-based) on the SIDD rate's time base");
    return d;
  };
  c.run = RunImport;
  c.positional = "file";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
