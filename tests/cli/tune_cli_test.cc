// crossid tune from the command line (issue 30): the design written only when its targets are met
// and the flight core agrees, the JSON the spec names, the report, and every bad input refused with
// the file left as it was.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace crossid::test {
namespace {

// The bundled thesis vehicle with the campaign's standard deviations beside its cruise models.
std::string CampaignVehicle(const TempDir& dir) {
  std::string text = ReadText(kData + "/vehicles/thesis.yaml");
  const auto put = [&](const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  };
  put("roll_rate:  {K: -2.3167, tau: 0.033855}",
      "roll_rate:  {K: -2.3167, tau: 0.033855, delay: 0.0009, std: {K: 0.0062, tau: 0.00086, delay: "
      "0.00073}}");
  put("pitch_rate: {K: -2.4967, tau: 0.046672}",
      "pitch_rate: {K: -2.4967, tau: 0.046672, std: {K: 0.0074, tau: 0.00085}}");
  const std::string path = dir.File("vehicle.yaml");
  std::ofstream(path) << text;
  return path;
}

TEST(CliTune, WritesTheTunedLoopsOnlyWhenTheyAreMetAndFlown) {
  TempDir dir;
  const std::string v = CampaignVehicle(dir);
  const std::string before = ReadText(v);
  // A dry run designs, flies and writes nothing.
  CmdResult r = Crossid("tune -p " + v + " --axis roll --dry-run --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(ReadText(v), before);
  auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["loops"].size(), 1u);
  const auto& l = j["loops"][0];
  EXPECT_EQ(l["loop"], "roll");
  EXPECT_TRUE(l["met"].get<bool>());
  for (const char* k : {"phase_margin_deg", "gain_margin_db", "crossover_hz"}) {
    EXPECT_TRUE(l["before"].contains(k)) << k;
    EXPECT_TRUE(l["after"].contains(k)) << k;
  }
  // Table 4.1's roll loop: 13.9 Hz with 2 dB of gain margin; the tune keeps 6 dB and 45 deg.
  EXPECT_NEAR(l["before"]["gain_margin_db"].get<double>(), 2.0, 0.3);
  EXPECT_GE(l["after"]["gain_margin_db"].get<double>(), 6.0 - 0.05);
  EXPECT_GE(l["worst_after"]["phase_margin_deg"].get<double>(), 45.0 - 0.1);
  EXPECT_EQ(l["worst_after"]["met"], l["worst_after"]["samples"]);
  EXPECT_TRUE(l["verification"]["agree"].get<bool>()) << l["verification"]["why"];
  EXPECT_FALSE(j["written"].get<bool>());
  const double kp = l["gains"]["kp"].get<double>();

  // Written: control.tuned.roll in Table 4.1's units (SI x 500 / (180 / pi)), Table 4.1 kept.
  r = Crossid("tune -p " + v + " --axis roll --report " + dir.File("report"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("wrote control.tuned"), std::string::npos) << r.out;
  const std::string after = ReadText(v);
  EXPECT_NE(after.find("roll: {kp: 50, kd: 10, ki: 0.02}"), std::string::npos);
  const auto at = after.find("tuned:");
  ASSERT_NE(at, std::string::npos);
  const auto roll = after.find("roll: {kp: ", at);
  ASSERT_NE(roll, std::string::npos) << after;
  EXPECT_NEAR(std::stod(after.substr(roll + 11)), kp * 500 / (180 / 3.141592653589793), 1e-6 * kp * 500);
  EXPECT_NE(ReadText(dir.File("report") + "/index.html").find("roll loop"), std::string::npos);
  std::ifstream fig(dir.File("report") + "/tune_roll_bode.dat");
  EXPECT_TRUE(fig.good());
  // The margins command reads the tuned loop back: the design's crossover.
  r = Crossid("margins -p " + v + " --loop roll --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NEAR(nlohmann::json::parse(r.out)["loops"][0]["margins"]["crossover_hz"].get<double>(),
              l["after"]["crossover_hz"].get<double>(), 0.02 * l["after"]["crossover_hz"].get<double>());
}

TEST(CliTune, TargetsThatCannotBeMetAndBadInputLeaveTheFileAsItWas) {
  TempDir dir;
  const std::string v = CampaignVehicle(dir);
  const std::string before = ReadText(v);
  CmdResult r = Crossid("tune -p " + v + " --axis roll --crossover 12");
  EXPECT_EQ(r.status, 3) << r.err;
  EXPECT_NE(r.out.find("binds: "), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("cannot be met"), std::string::npos) << r.err;
  EXPECT_EQ(ReadText(v), before);
  for (const std::string bad :
       {"--loop rate", "--loop elevator", "--axis elevator", "--phase-margin 95", "--gain-margin -1",
        "--sigma -1", "--gyro-mode hover --axis roll", "--verify-plant paper", "--extra-delay 2"}) {
    r = Crossid("tune -p " + v + " " + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.err;
  }
  EXPECT_EQ(Crossid("tune --axis roll").status, 2);
  EXPECT_EQ(ReadText(v), before);
  // A vehicle without the model the loop needs: exit 1 naming the file.
  const std::string bare = dir.File("bare.yaml");
  std::ofstream(bare) << "format: crossid-params/1\nvehicle: {mass: 1.37}\n";
  r = Crossid("tune -p " + bare + " --axis roll");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bare.yaml"), std::string::npos) << r.err;
  r = Crossid("tune -p " + dir.File("missing.yaml"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("missing.yaml"), std::string::npos) << r.err;
}

// A firmware's rate loop from the command line: an ArduPilot log's parameters and a process model,
// the tune written to control.firmware and exported as a .param file that reads back as written.
TEST(CliTune, AFirmwaresRateLoopIsTunedWrittenAndExported) {
  TempDir dir;
  const std::string log = dir.File("flight.log");
  {
    std::ofstream o(log);
    o << "# crossid-log 1\n# rate_hz: 400\n# ap_ATC_RAT_RLL_P: 0.135\n# ap_ATC_RAT_RLL_I: 0.135\n"
         "# ap_ATC_RAT_RLL_D: 0.0036\n# ap_ATC_RAT_RLL_FLTD: 20\n# ap_ATC_ANG_RLL_P: 4.5\n# columns: t "
         "ctl_roll p\n";
    for (int k = 0; k < 400; ++k)
      o << k / 400.0 << " " << 0.01 * std::sin(k * 0.1) << " " << 0.001 * (k % 7) << "\n";
  }
  const std::string v = dir.File("quad.yaml");
  std::ofstream(v) << "format: crossid-params/1\nprocess:\n  roll:\n    structure: P2D\n    input: ctl_roll\n"
                      "    output: p\n    K: 28\n    Tp1: 0.62\n    Tp2: 0.024\n    Td: 0.0077\n"
                      "    std: {K: 0.03, Tp1: 0.0008, Tp2: 0.00007, Td: 0.00005}\n";
  CmdResult r =
      Crossid("tune -p " + v + " --loop rate --process roll --like " + log + " --rate-noise 0.01 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["firmware"], "ardupilot");
  const auto& l = j["loops"][0];
  EXPECT_TRUE(l["met"].get<bool>());
  EXPECT_LT(l["round_trip_difference"].get<double>(), 1e-5);
  EXPECT_GE(l["worst_after"]["phase_margin_deg"].get<double>(), 45 - 0.1);
  EXPECT_TRUE(j["written"].get<bool>());
  const double p = l["export"]["ATC_RAT_RLL_P"].get<double>();
  EXPECT_NE(ReadText(v).find("firmware:"), std::string::npos);
  // Exported: the gains the design gave, as float32; the attitude P and the filter the log held.
  r = Crossid("tune -p " + v + " --export ardupilot -o " + dir.File("roll.param"));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string file = ReadText(dir.File("roll.param"));
  EXPECT_NE(file.find(fmt::format("ATC_RAT_RLL_P,{}", static_cast<float>(p))), std::string::npos) << file;
  EXPECT_NE(file.find("ATC_RAT_RLL_FLTD,20"), std::string::npos) << file;
  EXPECT_NE(file.find("ATC_ANG_RLL_P,4.5"), std::string::npos) << file;
  EXPECT_EQ(file.find("ATC_RAT_RLL_IMAX"), std::string::npos) << "not in the log, not written: " << file;
  // Another firmware's export of this tune, a vehicle without one, a missing -o: refused.
  EXPECT_EQ(Crossid("tune -p " + v + " --export px4 -o " + dir.File("x")).status, 1);
  EXPECT_EQ(Crossid("tune -p " + v + " --export ardupilot").status, 2);
  EXPECT_EQ(Crossid("tune -p " + v + " --export inav -o " + dir.File("x")).status, 2);
  EXPECT_EQ(Crossid("tune -p " + v + " --loop rate --process roll").status, 2);
  EXPECT_EQ(Crossid("tune -p " + v + " --loop rate --process pitch --like " + log).status, 1);
  const std::string bare = dir.File("bare.yaml");
  std::ofstream(bare) << "format: crossid-params/1\n";
  r = Crossid("tune -p " + bare + " --export ardupilot -o " + dir.File("x"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no control.firmware"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace crossid::test
