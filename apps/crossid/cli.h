// The command table and the helpers every subcommand shares: option parsing with
// Boost.ProgramOptions, usage errors (exit 2), JSON output, terminal progress.
#pragma once

#include <boost/program_options.hpp>
#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "common/error.h"
#include "fit/residuals.h"
#include "log/log_reader.h"

namespace crossid::cli {

namespace po = boost::program_options;

/// Bad usage: the CLI prints it with a hint to --help and exits with status 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The work ran and its verdict is negative (exit status 3, ../shared/spec/cli.md): a model
/// identify judges not usable and does not write, a step response the data do not support. Its
/// message is the one-line reason, naming the file, as any Error's.
class VerdictError : public Error {
 public:
  using Error::Error;
};

/// The exit status of a run whose verdict is negative (validate's falling short included).
inline constexpr int kNegativeVerdict = 3;

using Args = std::vector<std::string>;

struct Command {
  std::string_view name;
  std::string_view summary;
  std::string_view usage;        ///< e.g. "crossid info LOG... [--json]"
  std::string_view description;  ///< a paragraph for `crossid help CMD`
  /// Command lines a user can adapt, printed by `crossid help CMD` and in the man page; every option
  /// they name is one of the command's (tests/cli/help_test.cc).
  std::vector<std::string_view> examples;
  std::function<po::options_description()> options;
  /// Runs the command with the parsed options; returns the exit status.
  std::function<int(const po::variables_map&)> run;
  /// Name of the positional argument(s) ("" for none) and how many (-1 = any).
  std::string_view positional = "";
  int max_positional = 0;
  /// For a command group (`crossid identify trim ...`): its subcommands; the group itself
  /// then has no options or run of its own.
  std::vector<Command> subcommands;
};

/// Every subcommand, in the order `crossid --help` lists them.
const std::vector<Command>& Commands();
const Command* FindCommand(std::string_view name);

/// Prints the usage, description and options of `cmd`.
void PrintCommandHelp(const Command& cmd, std::ostream& out);

/// Parses `args` for `cmd`; returns false when --help was asked (help already printed).
/// Throws UsageError for unknown options, missing values, too many arguments.
bool ParseCommandLine(const Command& cmd, const Args& args, po::variables_map* vm);

/// Parses `args` for `cmd` and runs it, turning its errors into one line on stderr and an exit status
/// (2 usage, 3 a negative verdict, 1 any other failure), as the program does; `name` is what the
/// messages call it ("identify thrust") and names the JSON schema. main, batch's workers and the
/// Python module run commands through it.
int RunCommand(const Command& cmd, const std::string& name, const Args& args);

/// The command `identify MODEL` (nullptr when there is none).
const Command* FindModel(std::string_view command, std::string_view model);

/// Prints `j` as one line on stdout.
void PrintJson(const nlohmann::json& j);

/// The schema every JSON object the command prints names first, "crossid.COMMAND/1"
/// ("crossid.identify.gyro/1" for a model), its version raised when a field changes meaning or goes
/// (docs/cli.md).
void SetJsonSchema(const std::string& command);
constexpr int kJsonSchemaVersion = 1;

/// A number for JSON: NaN and infinities become null.
nlohmann::json JsonNumber(double v);

/// The residual tests as JSON (identify and validate; docs/validation.md).
nlohmann::json ResidualJson(const ResidualAnalysis& r);

/// The residual-test options identify and validate share: --confidence, --max-model-error,
/// --max-std (checked, UsageError otherwise).
void AddVerdictOptions(po::options_description& d);
struct VerdictOptions {
  double confidence = 0.99, max_model_error = 5, max_relative_std = 0.2;
};
VerdictOptions VerdictOptionsFrom(const po::variables_map& vm);

/// True when stderr is a terminal (progress is printed only then).
bool StderrIsTerminal();

/// Warnings go to stderr as "crossid CMD: warning: ...".
void Warn(std::string_view command, std::string_view message);

/// Reads a log, printing its warnings (cut-off last line, skipped lines) on stderr; with `columns`,
/// only those and t (LogReadOptions::columns).
/// A channel in `needed` that the log read into `in` lacks, while the file holds one near its name
/// (a misspelt --input): an error naming the file, "no channel sp_pp (did you mean sp_p?)". Without
/// a near name it returns, for the stage's own message to say what it needs.
void SuggestChannels(const std::string& path, const LogReadResult& in,
                     const std::vector<std::string>& needed);

LogReadResult LoadLog(std::string_view command, const std::string& path, bool skip_bad_lines,
                      const std::vector<std::string>& columns = {});
/// LoadLog's warnings of a read.
void WarnAboutRead(std::string_view command, const std::string& path, const LogReadReport& report);
/// Those warnings' texts ("PATH:LINE: ...", "PATH: skipped N bad lines ..."), for a caller that
/// reports them otherwise (the Python module issues them as Python warnings).
std::vector<std::string> ReadWarnings(const std::string& path, const LogReadReport& report);

/// Options every log-reading command shares.
void AddLogReadOptions(po::options_description& d);

/// The value of an optional numeric option, or `fallback`.
double OptionOr(const po::variables_map& vm, const char* name, double fallback);

/// The value of an optional numeric option, checked to lie in lo..hi (UsageError otherwise).
double RangeOption(const po::variables_map& vm, const char* name, double lo, double hi, double fallback);

/// Throws UsageError "--NAME must lie in lo .. hi UNIT, found v" unless lo <= v <= hi.
void RequireWithin(const char* name, double v, double lo, double hi, const char* unit = "");

/// Runs `parse` on an option's text; a crossid::Error it throws (a malformed value) becomes a
/// UsageError (exit 2): the option, not an input file, is wrong.
template <typename F>
auto ParseOptionValue(F&& parse) -> decltype(parse()) {
  try {
    return parse();
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
}

/// The same, naming the option: "--NAME: what is wrong".
template <typename F>
auto ParseOptionValue(const char* name, F&& parse) -> decltype(parse()) {
  try {
    return parse();
  } catch (const Error& e) {
    throw UsageError(std::string(name) + ": " + e.what());
  }
}

/// An options struct's IsValid reason as a UsageError naming the option that sets the wrong
/// member: "--f1: the end frequency f1 (3 Hz) must be above f0 (5 Hz)". `flags` maps members
/// ("f1_hz") to options ("--f1"); a member it lacks gives the reason alone.
[[noreturn]] void ThrowInvalidOption(const std::string& why, const std::string& field,
                                     std::initializer_list<std::pair<const char*, const char*>> flags);

/// --range T0:T1 parsed (ParseTimeRange), a malformed one a UsageError.
std::pair<double, double> RangeArgument(const po::variables_map& vm);

/// --lowpass (a frequency, > 0) and --order (1..20) of the commands that prefilter: usage errors.
void CheckFilterOptions(const po::variables_map& vm);
/// --lowpass against a log's Nyquist frequency (its median interval): a usage error naming the log.
void CheckLowpassForLog(const po::variables_map& vm, const Dataset& log);
/// A --range reaching beyond `log`'s span (partly: one wholly outside is refused where it is cut) is
/// cut to the log, with a warning naming it and the span used.
void WarnRangeBeyondLog(std::string_view command, const po::variables_map& vm, const Dataset& log);

/// Splits "a,b,c" into names.
std::vector<std::string> SplitList(const std::string& text);

/// Creates the folder `dir` (and its parents) when missing; throws crossid::Error naming it.
void EnsureFolder(const std::string& dir);

/// Stem of a path: "dir/flight.log" -> "flight".
std::string PathStem(const std::string& path);

// Subcommands (one file each: cmd_<name>.cc).
Command InfoCommand();
Command PreprocessCommand();
Command SegmentCommand();
Command ChirpCommand();
Command IdentifyCommand();
Command SimulateCommand();
Command ValidateCommand();
Command InertiaCommand();
Command CgCommand();
Command StaticCommand();
Command UlogCommand();
Command DataflashCommand();
Command ImportCommand();
Command RecordCommand();
Command ReplayCommand();
Command FrfCommand();
Command StepCommand();
Command MarginsCommand();
Command TuneCommand();
Command ControllerCommand();
Command ViewCommand();
Command BatchCommand();
Command TrendCommand();

}  // namespace crossid::cli
