// crossid ulog FILE --csv DIR: a ULog file's topics as CSV files laid out as PX4's ulog2csv writes them.
#include <fmt/format.h>
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <iostream>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/text.h"
#include "ulog/ulog.h"

namespace crossid::cli {
namespace {

int RunUlog(const po::variables_map& vm) {
  if (!vm.count("file")) throw UsageError("give the ULog FILE");
  const std::string path = vm["file"].as<std::vector<std::string>>()[0];
  const UlogFile u = ReadUlog(path, vm.count("csv") > 0);
  for (const auto& w : u.warnings) Warn("ulog", path + ": " + w);
  const std::string only = vm.count("topic") ? vm["topic"].as<std::string>() : "";
  if (!only.empty() &&
      std::none_of(u.topics.begin(), u.topics.end(), [&](const UlogTopic& t) { return t.name == only; })) {
    throw Error(path, fmt::format("no topic {} in the file", QuoteForMessage(only)));
  }
  if (!vm.count("csv")) {
    // No --csv: say what the file holds (as pyulog's ulog_info). Text from the file is
    // escaped: a corrupt file never sends raw bytes to the terminal.
    auto text = [](const std::string& s) { return EscapeForTerminal(s); };
    std::cout << fmt::format(
        "{}: ULog version {}, {} topics, {} parameters, {} log messages, {} dropouts ({:g} ms)\n", path,
        u.version, u.topics.size(), u.parameters.size(), u.messages.size(), u.dropouts, u.dropout_ms);
    if (only.empty()) {
      for (const auto& [k, v] : u.info) std::cout << fmt::format("  {}: {}\n", text(k), text(v));
      for (const auto& [k, seqs] : u.info_multiple) {
        for (std::size_t i = 0; i < seqs.size(); ++i) {
          std::string joined;  // the parts of one sequence joined, as pyulog's ulog_info -m
          for (const auto& part : seqs[i]) joined += part;
          std::cout << fmt::format("  {} [{} of {}, {} parts]: {}\n", text(k), i + 1, seqs.size(),
                                   seqs[i].size(), text(joined));
        }
      }
    }
    for (const auto& t : u.topics) {
      if (!only.empty() && t.name != only) continue;
      std::cout << fmt::format(
          "  {} ({}, {} bytes): {} messages{}\n", text(t.name), t.multi_id, t.message_size, t.Rows(),
          t.corrupt_messages ? fmt::format(" ({} corrupt skipped)", t.corrupt_messages) : "");
    }
    return 0;
  }
  const std::string dir = vm["csv"].as<std::string>();
  EnsureFolder(dir);
  std::string stem =
      path.substr(path.find_last_of('/') == std::string::npos ? 0 : path.find_last_of('/') + 1);
  // As ulog2csv: ".ulg" in any case is dropped; a '/' in a topic name becomes '_'.
  if (stem.size() > 4) {
    std::string ext = stem.substr(stem.size() - 4);
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".ulg") stem.resize(stem.size() - 4);
  }
  int written = 0;
  AtomicFileBatch batch;  // one sync for every topic's file (a ULog may hold thousands)
  for (const auto& t : u.topics) {
    if (!only.empty() && t.name != only) continue;
    if (t.Rows() == 0) continue;  // ulog2csv writes only topics with data
    std::string topic = t.name;
    std::replace(topic.begin(), topic.end(), '/', '_');
    const std::string out = fmt::format("{}/{}_{}_{}.csv", dir, stem, topic, t.multi_id);
    batch.Write(out, UlogTopicCsv(t));
    ++written;
  }
  batch.Commit();
  if (!only.empty() && written == 0)
    throw Error(path, fmt::format("no topic {} with data in the file", only));
  if (!vm.count("quiet")) std::cout << fmt::format("{}: {} topics written to {}\n", path, written, dir);
  return 0;
}

}  // namespace

Command UlogCommand() {
  Command c;
  c.name = "ulog";
  c.summary = "a PX4 ULog file's topics (info without --csv; CSV files as pyulog's ulog2csv writes them)";
  c.usage = "crossid ulog FILE [--topic NAME] [--csv DIR]";
  c.examples = {"crossid ulog log1.ulg", "crossid ulog log1.ulg --topic vehicle_angular_velocity --csv csv/"};
  c.description =
      "With --csv, every topic (or --topic NAME) with data becomes DIR/<log>_<topic>_<multi_id>.csv: a "
      "timestamp\n"
      "column (microseconds), then the fields in the order the format message defines them, arrays as "
      "name[i],\n"
      "nested types as name.field, padding left out; numbers as numpy prints them.";
  c.options = [] {
    po::options_description d("options");
    d.add_options()("csv", po::value<std::string>(), "write the CSV files into DIR")(
        "topic", po::value<std::string>(), "only this topic")("quiet", "no summary line");
    return d;
  };
  c.run = RunUlog;
  c.positional = "file";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
