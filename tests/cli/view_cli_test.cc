// crossid view from the command line (issue 31): a crossid log and a bundled ULog drawn, their
// channels' table and spectra, and every bad input refused with its one-line reason.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace crossid::test {
namespace {

// The figures' JSON of a page.
nlohmann::json FiguresOf(const std::string& html) {
  const std::string open = "id=\"crossid-figures\">";
  const std::size_t a = html.find(open);
  if (a == std::string::npos) return nlohmann::json::array();
  const std::size_t s = a + open.size();
  return nlohmann::json::parse(html.substr(s, html.find("</script>", s) - s));
}

TEST(CliView, DrawsTheChannelsGivenOverTimeAndTheirSpectra) {
  TempDir dir;
  const std::string log = kData + "/flights/cruise_roll_val.log";
  CmdResult r = Crossid("view " + log + " p ua -o " + dir.File("v"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find(dir.File("v") + "/index.html: 2 channels over 130.00 s"), std::string::npos) << r.out;
  const std::string html = ReadText(dir.File("v") + "/index.html");
  const nlohmann::json figs = FiguresOf(html);
  ASSERT_EQ(figs.size(), 2u);
  EXPECT_EQ(figs[0]["name"], "channels");
  EXPECT_FALSE(figs[0]["link"].get<std::string>().empty());
  // p (rad/s) and ua (1) in panels of their own units.
  ASSERT_EQ(figs[0]["panels"].size(), 2u);
  EXPECT_EQ(figs[0]["panels"][0]["ylabel"], "p (rad/s)");
  EXPECT_EQ(figs[0]["panels"][1]["ylabel"], "ua (1)");
  EXPECT_EQ(figs[1]["name"], "spectra");
  EXPECT_TRUE(figs[1]["logx"].get<bool>());
  EXPECT_TRUE(figs[1]["panels"][0]["logy"].get<bool>());
  // The table names every channel of the log with its unit, the command that made the page too.
  EXPECT_NE(html.find("<td class=\"l\">p</td><td class=\"l\">rad/s</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"l\">ur</td>"), std::string::npos);
  EXPECT_NE(html.find("command: <code>crossid view"), std::string::npos);
}

TEST(CliView, AnImportedFormatIsReadAsImportReadsItAndLongListsAreCut) {
  TempDir dir;
  const std::string ulg = kData + "/real/sample_log_small.ulg";
  CmdResult r = Crossid("view " + ulg + " --max-channels 3 -o " + dir.File("u"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("channels not drawn (over --max-channels 3)"), std::string::npos) << r.err;
  const nlohmann::json figs = FiguresOf(ReadText(dir.File("u") + "/index.html"));
  ASSERT_GE(figs.size(), 1u);
  std::size_t series = 0;
  for (const auto& p : figs[0]["panels"]) series += p["series"].size();
  EXPECT_LE(series, 3u);
  EXPECT_GE(series, 1u);
  // Its default folder: LOGSTEM-view in the working directory.
  r = Crossid("view " + kData + "/flights/cruise_roll_val.log p --range 10:20 -o " + dir.File("w"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("1 channels over 10.00 s"), std::string::npos) << r.out;
}

// Every --plot folder has its interactive page beside the gnuplot figures (issue 31): a frequency-domain
// fit's marks the band it was fitted on and greys the incoherent frequencies.
TEST(CliView, PlotFoldersHaveTheirInteractivePage) {
  TempDir dir;
  const std::string v = dir.File("v.yaml");
  std::ofstream(v) << ReadText(kData + "/vehicles/thesis.yaml");
  CmdResult r = Crossid("identify gyro --mode rate --axis roll --delay " + kData +
                        "/flights/cruise_roll_est.log --domain frequency --dry-run -p " + v + " --plot " +
                        dir.File("fit"));
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json figs = FiguresOf(ReadText(dir.File("fit") + "/index.html"));
  ASSERT_EQ(figs.size(), 1u);
  bool fitted = false;
  for (const auto& s : figs[0]["spans"]) fitted |= s[2].get<int>() == 1;
  EXPECT_TRUE(fitted);
  EXPECT_EQ(figs[0]["panels"].size(), 3u);  // |H|, phase, coherence
  r = Crossid("frf " + kData + "/flights/cruise_roll_val.log --input ua --output p --plot " +
              dir.File("frf"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(FiguresOf(ReadText(dir.File("frf") + "/index.html")).size(), 1u);
}

TEST(CliView, RefusesWhatItCannotDraw) {
  TempDir dir;
  const std::string log = kData + "/flights/cruise_roll_val.log";
  CmdResult r = Crossid("view " + log + " pp -o " + dir.File("x"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(log + ": no channel pp (did you mean p?)"), std::string::npos) << r.err;
  r = Crossid("view " + dir.File("none.log") + " -o " + dir.File("x"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(dir.File("none.log")), std::string::npos) << r.err;
  r = Crossid("view " + log + " --range 500:600 -o " + dir.File("x"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("lies outside"), std::string::npos) << r.err;
  r = Crossid("view " + log + " --max-channels 0 -o " + dir.File("x"));
  EXPECT_EQ(r.status, 2);
  r = Crossid("view " + log + " --log 2 -o " + dir.File("x"));
  EXPECT_EQ(r.status, 2);
  r = Crossid("view");
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(std::ifstream(dir.File("x") + "/index.html").good());
}

}  // namespace
}  // namespace crossid::test
