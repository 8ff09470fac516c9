// crossid: one program, subcommands like git (contract: docs/cli.md).
// Exit status: 0 success, 1 the work failed, 2 bad usage.
#include <fmt/format.h>

#include <csignal>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "cli.h"
#include "cli_docs.h"
#include "common/error.h"
#include "common/run_info.h"
#include "common/suggest.h"

namespace {

using crossid::cli::Commands;
using crossid::cli::FindCommand;

void PrintMainHelp(std::ostream& out) {
  out << "usage: crossid COMMAND [ARGS...]\n"
         "       crossid help COMMAND | crossid COMMAND --help\n"
         "       crossid --version | --man | --completion bash|zsh\n\n"
         "System identification of a cross-style quadrotor, from flight logs to a vehicle file.\n\n"
         "commands:\n";
  for (const auto& c : Commands()) out << fmt::format("  {:<12} {}\n", c.name, c.summary);
  out << "\nExit status: 0 success, 1 the work failed, 2 bad usage.\n";
}

int Usage(const std::string& message) {
  std::cerr << "crossid: " << message << " (see crossid --help)\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  // Past a file-size limit (ulimit -f) a write fails with EFBIG, reported as any failed write (the
  // temporary file removed, the target untouched), instead of SIGXFSZ killing the process mid-write.
  std::signal(SIGXFSZ, SIG_IGN);
  std::vector<std::string> args(argv + 1, argv + argc);
  crossid::SetCommandLine("crossid", args);  // what a report says made it
  if (args.empty()) {
    PrintMainHelp(std::cerr);
    return 2;
  }
  const std::string& first = args[0];
  if (first == "--help" || first == "-h") {
    PrintMainHelp(std::cout);
    return 0;
  }
  if (first == "--version" || first == "version") {
    std::cout << "crossid " << CROSSID_VERSION << "\n";
    return 0;
  }
  // Generated from the command table (cmake --install installs them: share/man/man1/crossid.1 and
  // the bash and zsh completions).
  if (first == "--man") {
    std::cout << crossid::cli::ManPage(CROSSID_VERSION);
    return 0;
  }
  if (first == "--completion") {
    const std::string shell = args.size() > 1 ? args[1] : "";
    if (shell == "bash") {
      std::cout << crossid::cli::BashCompletion();
    } else if (shell == "zsh") {
      std::cout << crossid::cli::ZshCompletion();
    } else {
      return Usage("--completion takes bash or zsh");
    }
    return 0;
  }
  if (first == "help") {
    if (args.size() == 1) {
      PrintMainHelp(std::cout);
      return 0;
    }
    const auto* cmd = FindCommand(args[1]);
    if (!cmd) return Usage(fmt::format("no command \"{}\"", args[1]));
    if (args.size() > 2 && !cmd->subcommands.empty()) {
      for (const auto& s : cmd->subcommands) {
        if (s.name == args[2]) {
          crossid::cli::PrintCommandHelp(s, std::cout);
          return 0;
        }
      }
      return Usage(fmt::format("crossid {} has no model \"{}\"", args[1], args[2]));
    }
    crossid::cli::PrintCommandHelp(*cmd, std::cout);
    return 0;
  }
  if (!first.empty() && first[0] == '-') return Usage(fmt::format("unknown option {}", first));
  const auto* cmd = FindCommand(first);
  if (!cmd) {
    std::vector<std::string> names;
    for (const auto& c : crossid::cli::Commands()) names.emplace_back(c.name);
    return Usage(fmt::format("no command \"{}\"{}", first, crossid::DidYouMean(first, names)));
  }
  args.erase(args.begin());
  std::string name(cmd->name);
  if (!cmd->subcommands.empty()) {
    if (args.empty() || args[0] == "--help" || args[0] == "-h") {
      crossid::cli::PrintCommandHelp(*cmd, args.empty() ? std::cerr : std::cout);
      return args.empty() ? 2 : 0;
    }
    const crossid::cli::Command* sub = nullptr;
    for (const auto& s : cmd->subcommands) {
      if (s.name == args[0]) sub = &s;
    }
    if (!sub) {
      std::vector<std::string> names;
      for (const auto& s : cmd->subcommands) names.emplace_back(s.name);
      std::cerr << fmt::format("crossid {}: no model \"{}\"{} (see crossid help {})\n", cmd->name, args[0],
                               crossid::DidYouMean(args[0], names), cmd->name);
      return 2;
    }
    name += ' ';
    name += sub->name;
    cmd = sub;
    args.erase(args.begin());
  }
  return crossid::cli::RunCommand(*cmd, name, args);
}
