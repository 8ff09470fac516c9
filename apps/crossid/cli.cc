#include "cli.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <typeinfo>

#include "common/error.h"
#include "common/numbers.h"
#include "common/suggest.h"

namespace crossid::cli {

const std::vector<Command>& Commands() {
  static const std::vector<Command> kCommands = {
      InfoCommand(),      PreprocessCommand(), SegmentCommand(), ChirpCommand(),      IdentifyCommand(),
      SimulateCommand(),  ValidateCommand(),   InertiaCommand(), CgCommand(),         UlogCommand(),
      DataflashCommand(), ImportCommand(),     RecordCommand(),  ReplayCommand(),     FrfCommand(),
      StepCommand(),      MarginsCommand(),    TuneCommand(),    ControllerCommand(), ViewCommand(),
      BatchCommand(),     TrendCommand()};
  return kCommands;
}

const Command* FindModel(std::string_view command, std::string_view model) {
  const Command* c = FindCommand(command);
  if (!c) return nullptr;
  for (const auto& s : c->subcommands)
    if (s.name == model) return &s;
  return nullptr;
}

namespace {
// A message as one line: a line break in it (an option's value holding one, echoed) written as \n.
std::string OneLine(std::string_view m) {
  std::string out;
  for (const char c : m) {
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else
      out += c;
  }
  return out;
}
}  // namespace

int RunCommand(const Command& cmd, const std::string& name, const Args& args) {
  SetJsonSchema(name);
  try {
    po::variables_map vm;
    if (!ParseCommandLine(cmd, args, &vm)) return 0;
    return cmd.run(vm);
  } catch (const UsageError& e) {
    std::cerr << fmt::format("crossid {}: {} (see crossid help {})\n", name, OneLine(e.what()), name);
    return 2;
  } catch (const VerdictError& e) {
    std::cerr << fmt::format("crossid {}: {}\n", name, OneLine(e.what()));
    return kNegativeVerdict;
  } catch (const Error& e) {
    std::cerr << fmt::format("crossid {}: {}\n", name, OneLine(e.what()));
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << fmt::format("crossid {}: out of memory\n", name);
    return 1;
  } catch (const std::exception& e) {
    std::cerr << fmt::format("crossid {}: internal error: {}\n", name, OneLine(e.what()));
    return 1;
  }
}

const Command* FindCommand(std::string_view name) {
  for (const auto& c : Commands()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

void PrintCommandHelp(const Command& cmd, std::ostream& out) {
  if (!cmd.subcommands.empty()) {
    out << "usage: " << cmd.usage << "\n\n" << cmd.summary << ".\n\n";
    if (!cmd.description.empty()) out << cmd.description << "\n\n";
    out << "models:\n";
    for (const auto& s : cmd.subcommands) out << fmt::format("  {:<8} {}\n", s.name, s.summary);
    if (!cmd.examples.empty()) out << "\nexamples:\n";
    for (const auto& e : cmd.examples) out << "  " << e << "\n";
    out << fmt::format("\nSee crossid help {} MODEL.\n", cmd.name);
    return;
  }
  out << "usage: " << cmd.usage << "\n\n" << cmd.summary << ".\n";
  if (!cmd.description.empty()) out << "\n" << cmd.description << "\n";
  po::options_description desc = cmd.options();
  desc.add_options()("help,h", "show this help");
  out << "\n" << desc;
  if (!cmd.examples.empty()) out << "\nexamples:\n";
  for (const auto& e : cmd.examples) out << "  " << e << "\n";
}

namespace {

// Every number on a command line is checked before any command sees it: a floating-point
// option must be finite (nan and inf would switch checks off or size buffers), and an unsigned
// one cannot be given a sign (Boost reads "-1" as 2^64 - 1).
void CheckNumbers(const po::parsed_options& parsed, const po::variables_map& vm) {
  for (const auto& o : parsed.options) {
    if (o.string_key.empty() || !vm.count(o.string_key) || o.string_key == "log") continue;
    const po::variable_value& v = vm[o.string_key];
    const std::string token = o.value.empty() ? "" : o.value.front();
    if (v.value().type() == typeid(double) && !std::isfinite(v.as<double>())) {
      throw UsageError(fmt::format("--{} must be a finite number, found {}", o.string_key, token));
    }
    const bool is_unsigned = v.value().type() == typeid(std::size_t) ||
                             v.value().type() == typeid(std::uint64_t) ||
                             v.value().type() == typeid(unsigned);
    if (is_unsigned && token.find('-') != std::string::npos) {
      throw UsageError(fmt::format("--{} must be a whole number >= 0, found {}", o.string_key, token));
    }
  }
}

}  // namespace

void RequireWithin(const char* name, double v, double lo, double hi, const char* unit) {
  if (!(v >= lo && v <= hi)) {
    throw UsageError(fmt::format("--{} must lie in {:g} .. {:g}{}, found {:g}", name, lo, hi, unit, v));
  }
}

double RangeOption(const po::variables_map& vm, const char* name, double lo, double hi, double fallback) {
  if (!vm.count(name)) return fallback;
  const double v = vm[name].as<double>();
  RequireWithin(name, v, lo, hi);
  return v;
}

bool ParseCommandLine(const Command& cmd, const Args& args, po::variables_map* vm) {
  po::options_description desc = cmd.options();
  desc.add_options()("help,h", "show this help");
  po::options_description all;
  all.add(desc);
  po::positional_options_description pos;
  if (cmd.max_positional != 0) {
    all.add_options()(std::string(cmd.positional).c_str(), po::value<std::vector<std::string>>()->composing(),
                      "positional");
    pos.add(std::string(cmd.positional).c_str(), cmd.max_positional);
  }
  try {
    const po::parsed_options parsed = po::command_line_parser(args).options(all).positional(pos).run();
    po::store(parsed, *vm);
    if (vm->count("help")) {
      PrintCommandHelp(cmd, std::cout);
      return false;
    }
    po::notify(*vm);
    CheckNumbers(parsed, *vm);
  } catch (const po::too_many_positional_options_error&) {
    throw UsageError(cmd.max_positional == 0
                         ? "this command takes no positional argument"
                         : fmt::format("too many arguments: at most {}", cmd.max_positional));
  } catch (const po::unknown_option& e) {
    // "unrecognised option '--rnage' (did you mean --range?)"
    std::vector<std::string> names;
    for (const auto& o : desc.options()) names.push_back("--" + o->long_name());
    throw UsageError(std::string(e.what()) + DidYouMean(e.get_option_name(), names));
  } catch (const po::error& e) {
    throw UsageError(e.what());
  }
  return true;
}

LogReadResult LoadLog(std::string_view command, const std::string& path, bool skip_bad_lines,
                      const std::vector<std::string>& columns) {
  LogReadOptions opt;
  opt.skip_bad_lines = skip_bad_lines;
  opt.columns = columns;
  LogReadResult res = ReadLog(path, opt);
  WarnAboutRead(command, path, res.report);
  return res;
}

void SuggestChannels(const std::string& path, const LogReadResult& in,
                     const std::vector<std::string>& needed) {
  for (const std::string& c : needed) {
    if (c == "t" || in.data.Has(c)) continue;
    if (const std::string near = NearestName(c, in.report.columns); !near.empty())
      throw Error(path, fmt::format("no channel {} (did you mean {}?)", c, near));
  }
}

std::vector<std::string> ReadWarnings(const std::string& path, const LogReadReport& report) {
  std::vector<std::string> out;
  for (const auto& w : report.warnings) out.push_back(fmt::format("{}:{}: {}", path, w.line, w.message));
  if (report.skipped_count) {
    out.push_back(fmt::format("{}: skipped {} bad lines (first at line {}: {})", path, report.skipped_count,
                              report.skipped.front().line, report.skipped.front().message));
  }
  return out;
}

void WarnAboutRead(std::string_view command, const std::string& path, const LogReadReport& report) {
  for (const std::string& w : ReadWarnings(path, report)) Warn(command, w);
}

void AddLogReadOptions(po::options_description& d) {
  d.add_options()("skip-bad-lines",
                  "skip malformed data lines (each counted and reported) instead of failing");
}

std::pair<double, double> RangeArgument(const po::variables_map& vm) {
  return ParseOptionValue([&] { return ParseTimeRange(vm["range"].as<std::string>()); });
}

double OptionOr(const po::variables_map& vm, const char* name, double fallback) {
  return vm.count(name) ? vm[name].as<double>() : fallback;
}

void CheckFilterOptions(const po::variables_map& vm) {
  if (vm.count("lowpass")) {
    const double hz = vm["lowpass"].as<double>();
    if (!std::isfinite(hz) || hz < 0)
      throw UsageError(fmt::format("--lowpass must be a frequency in Hz (> 0), found {:g}", hz));
  }
  if (vm.count("order")) {
    const int order = vm["order"].as<int>();
    if (order < 1 || order > 20) throw UsageError(fmt::format("--order must be 1..20, found {}", order));
  }
}

void WarnRangeBeyondLog(std::string_view command, const po::variables_map& vm, const Dataset& log) {
  if (!vm.count("range") || log.size() < 2) return;
  const auto [t0, t1] = RangeArgument(vm);
  const double a = log.t().front(), b = log.t().back();
  // Entirely outside, the cut itself refuses it (naming the log's span); partly outside, it is cut to
  // the log, and said (it passed silently: issue 31).
  // (Within a sample of the ends is the log: the ranges crossid suggests reach half a sample out.)
  const double h = (b - a) / static_cast<double>(log.size() - 1);
  if (t1 <= a || t0 >= b || (t0 >= a - h && t1 <= b + h)) return;
  Warn(command, fmt::format("{}: --range {} reaches beyond the log ({}:{}): {}:{} used", log.source(),
                            vm["range"].as<std::string>(), FormatDouble(a), FormatDouble(b),
                            FormatDouble(std::max(t0, a)), FormatDouble(std::min(t1, b))));
}

void CheckLowpassForLog(const po::variables_map& vm, const Dataset& log) {
  if (!vm.count("lowpass")) return;
  const double hz = vm["lowpass"].as<double>();
  const Samples& t = log.t();
  if (t.size() < 2 || !(hz > 0)) return;
  std::vector<double> dt;
  for (std::size_t k = 1; k < t.size(); ++k) dt.push_back(t[k] - t[k - 1]);
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const double nyquist = 0.5 / dt[dt.size() / 2];
  if (hz >= nyquist)
    throw UsageError(
        fmt::format("--lowpass {:g} Hz: {} is sampled at {:g} Hz, the cut-off must lie below its "
                    "Nyquist frequency {:g} Hz",
                    hz, log.source(), 2 * nyquist, nyquist));
}

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : text) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else if (c != ' ') {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

void EnsureFolder(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw Error(dir, "cannot create the folder: " + ec.message());
}

std::string PathStem(const std::string& path) {
  const auto slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const auto dot = base.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? base : base.substr(0, dot);
}

namespace {
std::string& JsonSchema() {
  static std::string schema;
  return schema;
}
}  // namespace

void SetJsonSchema(const std::string& command) {
  std::string dotted = command;
  std::replace(dotted.begin(), dotted.end(), ' ', '.');
  JsonSchema() = fmt::format("crossid.{}/{}", dotted, kJsonSchemaVersion);
}

void PrintJson(const nlohmann::json& j) {
  // Text from a user's file may not be UTF-8: such bytes become U+FFFD rather than an exception.
  const auto dump = [](const nlohmann::json& x) {
    return x.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  };
  if (!j.is_object() || JsonSchema().empty() || j.contains("schema")) {
    std::cout << dump(j) << std::endl;
    return;
  }
  // The schema first (nlohmann's objects keep their keys sorted: written by hand in front).
  const std::string body = dump(j);
  std::cout << "{\"schema\":" << dump(JsonSchema()) << (body == "{}" ? "" : ",") << body.substr(1)
            << std::endl;
}

nlohmann::json JsonNumber(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json ResidualJson(const ResidualAnalysis& r) {
  return {{"confidence", r.confidence},
          {"lags", r.lags},
          {"band", r.band},
          {"white", r.white},
          {"whiteness_q", r.whiteness_q},
          {"whiteness_p", r.whiteness_p},
          {"independent", r.independent},
          {"dependence_f", r.dependence_f},
          {"dependence_p", r.dependence_p},
          {"dependence_significant", r.dependence_significant},
          {"basis", r.basis},
          {"basis_pole", r.basis_pole},
          {"model_error_std", r.model_error_std},
          {"model_error_percent", r.model_error_percent},
          {"max_model_error", r.max_model_error},
          {"noise_std", r.noise_std},
          {"output_std", r.output_std},
          {"fit", JsonNumber(r.fit)},
          {"attainable_fit", JsonNumber(r.attainable_fit)},
          {"noise_model",
           {{"order", r.noise.order()},
            {"a", r.noise.a},
            {"variance", r.noise.variance},
            {"innovation_variance", r.noise.innovation_variance}}},
          {"autocorr_outside", r.auto_outside},
          {"crosscorr_outside", r.cross_past_outside},
          {"feedback_lags_outside", r.cross_future_outside},
          {"feedback", r.feedback},
          {"feedback_percent", r.feedback_percent},
          {"reading", r.reading},
          {"autocorr", r.autocorr},
          {"crosscorr", r.crosscorr}};
}

void AddVerdictOptions(po::options_description& d) {
  d.add_options()("confidence", po::value<double>(),
                  "confidence of the residual tests, in (0.5, 1) (default 0.99)")(
      "max-model-error", po::value<double>(),
      "largest share of the output's spread (percent) the model may miss of the input's effect (default 5)")(
      "max-std", po::value<double>(),
      "largest relative standard deviation of a model parameter, percent (default 20)");
}

VerdictOptions VerdictOptionsFrom(const po::variables_map& vm) {
  VerdictOptions v;
  if (vm.count("confidence")) {
    v.confidence = vm["confidence"].as<double>();
    if (!(v.confidence > 0.5 && v.confidence < 1))
      throw UsageError("--confidence must lie in (0.5, 1), e.g. 0.99");
  }
  if (vm.count("max-model-error")) {
    v.max_model_error = vm["max-model-error"].as<double>();
    if (!(v.max_model_error >= 0 && v.max_model_error <= 100))
      throw UsageError("--max-model-error must be 0..100 (percent)");
  }
  if (vm.count("max-std")) {
    const double p = vm["max-std"].as<double>();
    if (!(p > 0 && p <= 1e6)) throw UsageError("--max-std must be a positive percentage");
    v.max_relative_std = p / 100;
  }
  return v;
}

bool StderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

void Warn(std::string_view command, std::string_view message) {
  std::cerr << fmt::format("crossid {}: warning: {}\n", command, message);
}

void ThrowInvalidOption(const std::string& why, const std::string& field,
                        std::initializer_list<std::pair<const char*, const char*>> flags) {
  for (const auto& [member, flag] : flags) {
    if (field == member) throw UsageError(std::string(flag) + ": " + why);
  }
  throw UsageError(why);
}

}  // namespace crossid::cli
