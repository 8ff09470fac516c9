// Runs the built program for the CLI tests: exit status, stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "../unit/test_util.h"

namespace crossid::test {

struct CmdResult {
  int status;  ///< the exit status, or -1 when the program did not exit (a signal)
  std::string out, err;
};

inline CmdResult Crossid(const std::string& args) {
  TempDir dir;
  const std::string cmd = std::string("'") + CROSSID_EXE + "' " + args + " >" + dir.File("out") + " 2>" +
                          dir.File("err") + " </dev/null";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, ReadText(dir.File("out")), ReadText(dir.File("err"))};
}

inline const std::string kData = std::string(CROSSID_SOURCE_DIR) + "/data";

}  // namespace crossid::test
