// What a run was: the program's version and the command line it was started with, for the
// files and reports it writes to say (a report records the command that made it).
#pragma once

#include <string>
#include <vector>

namespace crossid {

/// Recorded once by the program's main (arguments after the program's name).
void SetCommandLine(const std::string& program, const std::vector<std::string>& args);

/// The command line as a shell would take it back (arguments quoted where needed); "" when
/// SetCommandLine was not called (a library user).
std::string CommandLine();

/// `word` as one shell word: as it is when it holds only letters, digits and -_./=:,+%@, else in single
/// quotes (a quote inside written '\'').
std::string ShellWord(const std::string& word);

/// The library's version (the project's, from CMake).
std::string Version();

/// Now, in UTC, as 2026-12-24T18:43:53Z.
std::string UtcNow();

}  // namespace crossid
