// crossid dataflash LOG.bin: an ArduPilot DataFlash log's message types, parameters, messages and
// mode changes; --csv DIR writes one CSV per type with pymavlink DFReader's values.
#include <fmt/format.h>

#include <algorithm>
#include <iostream>
#include <set>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/text.h"
#include "dataflash/dataflash.h"

namespace crossid::cli {
namespace {

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

// The first and last TimeUS of a type, as text ("-" when it has none).
std::pair<std::string, std::string> TimeRange(const DataflashLog& log, const DataflashType& t) {
  const int c = t.Column("TimeUS");
  if (c < 0 || !t.decodable || t.count == 0) return {"-", "-"};
  return {log.Text(t, 0, c), log.Text(t, t.count - 1, c)};
}

int RunDataflash(const po::variables_map& vm) {
  if (!vm.count("file")) throw UsageError("give the DataFlash LOG (.bin)");
  const std::string path = vm["file"].as<std::vector<std::string>>()[0];
  const DataflashLog log = ReadDataflash(path);
  for (const auto& w : log.warnings) Warn("dataflash", path + ": " + w);
  std::vector<std::string> only;
  if (vm.count("type")) {
    // A type the log lacks is a warning; the others are shown or written. None at all: an error.
    std::vector<std::string> missing;
    for (const auto& name : SplitList(vm["type"].as<std::string>())) {
      if (log.Find(name)) {
        only.push_back(name);
      } else {
        missing.push_back(QuoteForMessage(name));
      }
    }
    if (only.empty()) {
      std::string names;
      for (const auto& m : missing) names += (names.empty() ? "" : ", ") + m;
      throw Error(path, fmt::format("no message type {} in the log", names));
    }
    for (const auto& m : missing)
      Warn("dataflash", fmt::format("{}: no message type {} in the log", path, m));
  }
  const auto wanted = [&](const DataflashType& t) {
    return only.empty() || std::find(only.begin(), only.end(), t.name) != only.end();
  };
  auto text = [](const std::string& s) { return EscapeForTerminal(s); };
  if (vm.count("csv")) {
    const std::string dir = vm["csv"].as<std::string>();
    EnsureFolder(dir);
    int written = 0;
    // A type's name is the log's (four bytes of it): used as a file name only when it is one (letters,
    // digits, '_'), and once; otherwise TYPE<id>.csv, or NAME.<id>.csv for a name two ids share, said.
    std::set<std::string> used;
    AtomicFileBatch batch;  // one sync for every type's file
    for (const auto& t : log.types) {
      if (!wanted(t) || t.count == 0) continue;
      const bool plain = !t.name.empty() && std::all_of(t.name.begin(), t.name.end(), [](char c) {
        return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
      });
      std::string file = plain ? t.name : fmt::format("TYPE{}", t.id);
      if (!plain)
        Warn("dataflash", fmt::format("{}: type id {} is named {}, not a file name: written as {}.csv", path,
                                      t.id, QuoteForMessage(t.name), file));
      if (used.count(file)) {
        const std::string again = fmt::format("{}.{}", file, t.id);
        Warn("dataflash", fmt::format("{}: type id {} is named {} as another type: written as {}.csv", path,
                                      t.id, QuoteForMessage(t.name), again));
        file = again;
      }
      used.insert(file);
      batch.Write(fmt::format("{}/{}.csv", dir, file), DataflashCsv(log, t, vm.count("apply-units") > 0));
      ++written;
    }
    batch.Commit();
    std::cout << fmt::format("{}: {} message types written to {}\n", path, written, dir);
    return 0;
  }
  if (vm.count("json")) {
    // Everything the text gives, as one object: types, parameters (or those of --params PREFIX),
    // mode changes and messages with their times, the damage counts.
    nlohmann::json j = {{"file", path},
                        {"bytes", log.file_bytes},
                        {"messages", log.messages},
                        {"skipped_bytes", log.skipped_bytes},
                        {"unknown_messages", log.unknown_messages},
                        {"truncated", log.truncated},
                        {"warnings", log.warnings}};
    nlohmann::json types = nlohmann::json::array();
    for (const auto& t : log.types) {
      if (!wanted(t)) continue;
      const auto [t0, t1] = TimeRange(log, t);
      types.push_back({{"name", t.name},
                       {"id", t.id},
                       {"length", t.length},
                       {"format", t.format},
                       {"columns", t.columns},
                       {"units", t.units},
                       {"count", t.count},
                       {"first_time_us", t0 == "-" ? nlohmann::json() : nlohmann::json(std::stod(t0))},
                       {"last_time_us", t1 == "-" ? nlohmann::json() : nlohmann::json(std::stod(t1))}});
    }
    j["types"] = types;
    const std::string prefix = vm.count("params") ? vm["params"].as<std::string>() : "";
    j["parameters"] = nlohmann::json::object();
    for (const auto& [name, value] : log.parameters)
      if (name.rfind(prefix, 0) == 0) j["parameters"][name] = JsonNumber(value);
    for (const char* kind : {"MODE", "MSG"}) {
      const DataflashType* t = log.Find(kind);
      nlohmann::json rows = nlohmann::json::array();
      if (t && t->decodable) {
        const int time = t->Column("TimeUS");
        for (std::size_t r = 0; r < t->count; ++r) {
          nlohmann::json row;
          for (std::size_t c = 0; c < t->columns.size(); ++c) {
            const int ci = static_cast<int>(c);
            const char f = t->format[c];
            row[t->columns[c]] = f == 'n' || f == 'N' || f == 'Z' ? nlohmann::json(log.Text(*t, r, ci))
                                                                  : nlohmann::json(log.Value(*t, r, ci));
          }
          if (time >= 0) row["t"] = log.Value(*t, r, time) * 1e-6;
          rows.push_back(row);
        }
      }
      j[std::string(kind) == "MODE" ? "modes" : "texts"] = rows;
    }
    PrintJson(j);
    return 0;
  }
  if (vm.count("params")) {
    const std::string prefix = vm["params"].as<std::string>();
    for (const auto& [name, value] : log.parameters) {
      if (name.rfind(prefix, 0) != 0) continue;
      std::cout << fmt::format("{:<16} {}\n", text(name), value);
    }
    return 0;
  }
  std::size_t with = 0;
  for (const auto& t : log.types) with += t.count > 0;
  std::cout << fmt::format("{}: {} bytes, {} messages, {} types with messages ({} declared), {} parameters\n",
                           path, log.file_bytes, log.messages, with, log.types.size(), log.parameters.size());
  for (const auto& t : log.types) {
    if (!wanted(t) || t.count == 0) continue;
    const auto [t0, t1] = TimeRange(log, t);
    std::vector<std::string> units = t.units;
    for (auto& u : units) u = u.empty() ? "-" : u;
    std::cout << fmt::format("  {:<6} {:>7} id={:<3} len={:<3} fmt={:<16} t0={} t1={} cols={}{}\n",
                             text(t.name), t.count, t.id, t.length, text(t.format), t0, t1,
                             text(Joined(t.columns)), units.empty() ? "" : " units=" + text(Joined(units)));
  }
  // Mode changes and text messages, with their times.
  for (const char* kind : {"MODE", "MSG"}) {
    const DataflashType* t = log.Find(kind);
    if (!t || !t->decodable || !(only.empty() || wanted(*t))) continue;
    const int time = t->Column("TimeUS");
    for (std::size_t r = 0; r < t->count; ++r) {
      std::string fields;
      for (std::size_t c = 0; c < t->columns.size(); ++c) {
        if (static_cast<int>(c) == time) continue;
        fields += fmt::format("{}{}={}", fields.empty() ? "" : " ", t->columns[c],
                              log.Text(*t, r, static_cast<int>(c)));
      }
      const double us = time >= 0 ? log.Value(*t, r, time) : 0;
      std::cout << fmt::format("  {:>10.3f} s {} {}\n", us * 1e-6, kind, text(fields));
    }
  }
  return 0;
}

}  // namespace

Command DataflashCommand() {
  Command c;
  c.name = "dataflash";
  c.summary =
      "an ArduPilot DataFlash log (.bin): its types, parameters, messages; --csv as DFReader gives them";
  c.usage =
      "crossid dataflash LOG.bin [--type T1,T2] [--params [PREFIX]] [--csv DIR [--apply-units]] [--json]";
  c.examples = {"crossid dataflash flight.bin", "crossid dataflash flight.bin --params ATC_RAT",
                "crossid dataflash flight.bin --type ATT,RATE --csv csv/ --apply-units"};
  c.description =
      "Without options: every message type with its count, FMT id, length, format, first and last TimeUS,\n"
      "columns and units (FMTU / UNIT), then the mode changes and text messages with their times.\n"
      "--params [PREFIX]: the PARM values. --csv DIR: DIR/TYPE.csv per type (or --type), TimeUS and every\n"
      "field in file order, with pymavlink DFReader's values (c C e E divided by 100, L by 1e7, floats\n"
      "widened to double); --apply-units applies the FMTU multipliers too. A type is known only through\n"
      "its FMT; garbage between messages and a cut-off last message are skipped with a warning.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("type", po::value<std::string>(), "only these message types (comma-separated)")(
        "params", po::value<std::string>()->implicit_value(""),
        "list the parameters (those starting with PREFIX)")(
        "csv", po::value<std::string>(), "write DIR/TYPE.csv")("apply-units",
                                                               "apply the FMTU multipliers in --csv")(
        "json", "print the types, parameters, modes and messages as one JSON object");
    return d;
  };
  c.run = RunDataflash;
  c.positional = "file";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
