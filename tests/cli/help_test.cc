// crossid's help (issue 31): every command and model has examples whose options are its own, and the
// man page and the bash and zsh completions generated from the same table name every command.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

#include "cli_util.h"

namespace crossid::test {
namespace {

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The names listed under `heading:` (the first word of each line up to a blank line).
std::vector<std::string> Listed(const std::string& help, const std::string& heading) {
  std::vector<std::string> out;
  const auto at = help.find("\n" + heading + ":\n");
  if (at == std::string::npos) return out;
  for (const std::string& l : Lines(help.substr(at + heading.size() + 3))) {
    if (l.empty()) break;
    std::istringstream w(l);
    std::string name;
    w >> name;
    out.push_back(name);
  }
  return out;
}

std::vector<std::string> Examples(const std::string& help) {
  std::vector<std::string> out;
  const auto at = help.find("\nexamples:\n");
  if (at == std::string::npos) return out;
  for (const std::string& l : Lines(help.substr(at + 11))) {
    if (l.empty()) break;
    out.push_back(l.substr(l.find_first_not_of(' ')));
  }
  return out;
}

// Every "--name" in `text` (a letter, then letters, digits and '-'). (Scanned by hand: GCC 12 warns
// falsely inside std::regex under the sanitizer build's -O1.)
std::set<std::string> LongOptions(const std::string& text) {
  std::set<std::string> out;
  const auto word = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-'; };
  for (std::size_t k = text.find("--"); k != std::string::npos; k = text.find("--", k + 2)) {
    std::size_t e = k + 2;
    if (e >= text.size() || !(text[e] >= 'a' && text[e] <= 'z')) continue;
    while (e < text.size() && word(text[e])) ++e;
    out.insert(text.substr(k + 2, e - k - 2));
    k = e - 2;
  }
  return out;
}

std::vector<std::string> CommandNames() { return Listed(Crossid("--help").out, "commands"); }

TEST(CliHelp, EveryCommandAndModelHasExamplesOfItsOwnOptions) {
  const std::vector<std::string> commands = CommandNames();
  ASSERT_GE(commands.size(), 20u);
  int checked = 0;
  for (const std::string& c : commands) {
    const std::string help = Crossid("help " + c).out;
    const std::vector<std::string> models = Listed(help, "models");
    std::vector<std::pair<std::string, std::string>> helps{{c, help}};
    for (const std::string& m : models) helps.emplace_back(c + " " + m, Crossid("help " + c + " " + m).out);
    for (const auto& [name, text] : helps) {
      const std::vector<std::string> examples = Examples(text);
      EXPECT_FALSE(examples.empty()) << "crossid help " << name << " has no examples";
      for (const std::string& e : examples) {
        EXPECT_EQ(e.rfind("crossid " + name.substr(0, name.find(' ')), 0), 0u) << e;
        // A group's example runs one of its models: its options are that model's.
        std::string own = text;
        if (!models.empty()) {
          std::istringstream w(e);
          std::string crossid, group, model;
          w >> crossid >> group >> model;
          own = Crossid("help " + group + " " + model).out;
        }
        const std::set<std::string> known = LongOptions(own.substr(0, own.find("\nexamples:\n")));
        for (const std::string& o : LongOptions(e))
          EXPECT_TRUE(known.count(o)) << name << ": --" << o << " in " << e;
        ++checked;
      }
    }
  }
  EXPECT_GE(checked, 40);
}

TEST(CliHelp, TheManPageAndTheCompletionsNameEveryCommand) {
  const CmdResult man = Crossid("--man");
  ASSERT_EQ(man.status, 0);
  EXPECT_EQ(man.out.rfind(".TH CROSSID 1", 0), 0u);
  const CmdResult bash = Crossid("--completion bash");
  ASSERT_EQ(bash.status, 0);
  const CmdResult zsh = Crossid("--completion zsh");
  ASSERT_EQ(zsh.status, 0);
  EXPECT_EQ(zsh.out.rfind("#compdef crossid", 0), 0u);
  for (const std::string& c : CommandNames()) {
    EXPECT_NE(man.out.find(".SS crossid " + c), std::string::npos) << c;
    EXPECT_NE(bash.out.find("    " + c + ")"), std::string::npos) << c;
    EXPECT_NE(zsh.out.find("    " + c + ")"), std::string::npos) << c;
  }
  EXPECT_NE(man.out.find(".SS crossid identify gyro"), std::string::npos);
  EXPECT_NE(man.out.find("Examples:"), std::string::npos);
  TempDir dir;
  std::ofstream(dir.File("c.bash")) << bash.out;
  // bash takes it, and completes a command, an option and a model's option.
  const std::string probe =
      "bash -c 'source " + dir.File("c.bash") +
      "; COMP_WORDS=(crossid vi); COMP_CWORD=1; _crossid; echo \"${COMPREPLY[@]}\"; "
      "COMP_WORDS=(crossid view x --max); COMP_CWORD=3; _crossid; echo \"${COMPREPLY[@]}\"; "
      "COMP_WORDS=(crossid identify gyro --mo); COMP_CWORD=3; _crossid; echo "
      "\"${COMPREPLY[@]}\"' > " +
      dir.File("out") + " 2>&1";
  ASSERT_EQ(std::system(probe.c_str()), 0);
  EXPECT_EQ(ReadText(dir.File("out")), "view\n--max-channels\n--mode\n");
  if (std::system("command -v zsh >/dev/null 2>&1") == 0) {
    std::ofstream(dir.File("_crossid")) << zsh.out;
    EXPECT_EQ(std::system(("zsh -n " + dir.File("_crossid")).c_str()), 0);
  }
  EXPECT_EQ(Crossid("--completion fish").status, 2);
}

TEST(CliHelp, EveryJsonObjectNamesItsSchemaFirst) {
  TempDir dir;
  std::ofstream(dir.File("v.yaml")) << ReadText(kData + "/vehicles/thesis.yaml");
  const std::vector<std::pair<std::string, std::string>> runs{
      {"info " + kData + "/flights/sample.log --json", "crossid.info/1"},
      {"identify gyro --mode rate --axis roll " + kData + "/flights/cruise_roll_est.log -p " +
           dir.File("v.yaml") + " --dry-run --json",
       "crossid.identify.gyro/1"},
      {"margins -p " + dir.File("v.yaml") + " --json", "crossid.margins/1"},
      {"frf " + kData + "/flights/cruise_roll_val.log --input ua --output p --json", "crossid.frf/1"}};
  for (const auto& [args, schema] : runs) {
    const CmdResult r = Crossid(args);
    ASSERT_EQ(r.status, 0) << args << ": " << r.err;
    EXPECT_EQ(r.out.rfind("{\"schema\":\"" + schema + "\",", 0), 0u) << r.out.substr(0, 80);
  }
}

}  // namespace
}  // namespace crossid::test
