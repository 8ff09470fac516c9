#include "common/run_info.h"

#include <ctime>

namespace crossid {
namespace {

std::string& Stored() {
  static std::string line;
  return line;
}

}  // namespace

std::string ShellWord(const std::string& a) {
  if (!a.empty() &&
      a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+%@") ==
          std::string::npos)
    return a;
  std::string q(1, '\'');
  for (char c : a) {
    if (c == '\'')
      q.append("'\\''");
    else
      q.push_back(c);
  }
  q.push_back('\'');
  return q;
}

void SetCommandLine(const std::string& program, const std::vector<std::string>& args) {
  std::string line = ShellWord(program);
  for (const auto& a : args) {
    line.push_back(' ');
    line.append(ShellWord(a));
  }
  Stored() = line;
}

std::string CommandLine() { return Stored(); }

std::string Version() { return CROSSID_LIBRARY_VERSION; }

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace crossid
