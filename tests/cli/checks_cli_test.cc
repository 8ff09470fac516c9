// Options checked against the data (issue 31): a --range reaching beyond the log is said and cut to
// it, and an ArduPilot sweep its loop cannot fly (a stop frequency at or above its Nyquist, a mixer
// magnitude over the mixer's range) is refused, nothing written.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace crossid::test {
namespace {

TEST(CliChecks, ARangeBeyondTheLogIsSaidAndCutToIt) {
  const std::string log = kData + "/flights/cruise_roll_val.log";  // 0:130 s
  for (const std::string& cmd :
       {"frf " + log + " --input ua --output p", "step " + log + " --input ua --output p",
        "view " + log + " p -o " + TempDir().File("v")}) {
    const CmdResult r = Crossid(cmd + " --range 100:600");
    EXPECT_NE(r.status, 2) << cmd;
    EXPECT_NE(r.err.find("--range 100:600 reaches beyond the log (0:130): 100:130 used"), std::string::npos)
        << cmd << ": " << r.err;
    EXPECT_EQ(Crossid(cmd + " --range 10:100").err.find("reaches beyond"), std::string::npos) << cmd;
  }
  // Wholly outside: refused, naming the log's span.
  const CmdResult r = Crossid("frf " + log + " --input ua --output p --range 500:600");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("the log covers 0:130"), std::string::npos) << r.err;
}

TEST(CliChecks, AnArduPilotSweepTheLoopCannotFlyIsRefused) {
  TempDir dir;
  const std::string out = dir.File("sid.param");
  const std::string base = "chirp --f0 0.5 --duration 30 --ardupilot-axis 10 -o " + out;
  CmdResult r = Crossid(base + " --f1 250 --amplitude 0.1");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("at or above the 400 Hz loop's Nyquist frequency 200 Hz"), std::string::npos) << r.err;
  r = Crossid(base + " --f1 150 --amplitude 0.1 --loop-rate 250");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("250 Hz loop's Nyquist frequency 125 Hz"), std::string::npos) << r.err;
  r = Crossid(base + " --f1 20 --amplitude 5");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("a magnitude of 5 (500 % of it) saturates it"), std::string::npos) << r.err;
  EXPECT_FALSE(std::ifstream(out).good());
  // A rate axis' magnitude is in deg/s: 5 is a gentle sweep.
  r = Crossid("chirp --f0 0.5 --duration 30 --ardupilot-axis 7 -o " + out + " --f1 20 --amplitude 5");
  EXPECT_EQ(r.status, 0) << r.err;
  r = Crossid(base + " --f1 20 --amplitude 0.1");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(ReadText(out).find("SID_F_STOP_HZ,20\n"), std::string::npos);
}

// frf --deg (issue 31): rates in deg/s as ArduPilot and Betaflight users read them; |H| of a stick to a
// rate 20 log10(180 / pi) = 35.16 dB higher, its phase and coherence the same, and the unit named.
TEST(CliChecks, FrfInDegreesPerSecond) {
  const std::string args = "frf " + kData + "/flights/cruise_roll_val.log --input ua --output p --json";
  const CmdResult rad = Crossid(args), deg = Crossid(args + " --deg");
  ASSERT_EQ(rad.status, 0) << rad.err;
  ASSERT_EQ(deg.status, 0) << deg.err;
  const auto a = nlohmann::json::parse(rad.out), b = nlohmann::json::parse(deg.out);
  EXPECT_EQ(a["h_unit"], "rad/s per 1");
  EXPECT_EQ(b["h_unit"], "deg/s per 1");
  ASSERT_EQ(a["magnitude_db"].size(), b["magnitude_db"].size());
  for (std::size_t k = 0; k < a["magnitude_db"].size(); ++k) {
    if (a["magnitude_db"][k].is_null()) continue;
    EXPECT_NEAR(b["magnitude_db"][k].get<double>() - a["magnitude_db"][k].get<double>(), 35.1627, 1e-3) << k;
    EXPECT_NEAR(b["phase_deg"][k].get<double>(), a["phase_deg"][k].get<double>(), 1e-9) << k;
  }
}

// step --throttle-bands (issue 31): PIDtoolbox's split of a Betaflight flight's step response by throttle.
TEST(CliChecks, StepByThrottleBand) {
  const std::string bbl = SharedDir() + "/data/real/gimbal-ghost/test/btfl_001.bbl";
  if (!std::ifstream(bbl).good()) GTEST_SKIP() << bbl << " is absent (../shared not beside the repository)";
  TempDir dir;
  ASSERT_EQ(Crossid("import " + bbl + " --log 3 -o " + dir.File("f3.log")).status, 0);
  const CmdResult r =
      Crossid("step " + dir.File("f3.log") + " --input sp_p --output p --throttle-bands 4 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["throttle"], "uth");
  ASSERT_EQ(j["throttle_bands"].size(), 4u);
  std::size_t used = 0;
  for (const auto& b : j["throttle_bands"]) {
    EXPECT_LT(b["lo"].get<double>(), b["hi"].get<double>());
    used += b["windows_used"].get<std::size_t>();
  }
  EXPECT_LE(used, j["windows_used"].get<std::size_t>());
  EXPECT_GE(used,
            j["windows_used"].get<std::size_t>() * 9 / 10);  // the 1st and 99th percentiles bound the bands
  EXPECT_NEAR(j["throttle_bands"][1]["final_value"].get<double>(), 1.0, 0.1);  // the band most flown
  EXPECT_EQ(Crossid("step " + dir.File("f3.log") + " --input sp_p --output p --throttle-bands 1").status, 2);
}

// info on a ULog or DataFlash log shows the firmware's rate controller, its filters and loop rate, as
// it shows a Betaflight header's (issue 31).
TEST(CliChecks, InfoShowsTheFirmwaresControllerParameters) {
  const std::string ulg = kData + "/real/sample_log_small.ulg";
  CmdResult r = Crossid("info " + ulg);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("  controller (its parameters): "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("MC_ROLLRATE_P 0.15,"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("IMU_GYRO_CUTOFF 40"), std::string::npos) << r.out;
  r = Crossid("info " + ulg + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NEAR(nlohmann::json::parse(r.out)["controller"]["MC_ROLLRATE_P"].get<double>(), 0.15, 1e-6);
  const std::string bin = SharedDir() + "/data/ardupilot/synthetic_systemid_roll.bin";
  if (!std::ifstream(bin).good()) GTEST_SKIP() << bin << " is absent (../shared not beside the repository)";
  r = Crossid("info " + bin);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("ATC_RAT_RLL_P 0.135, INS_GYRO_FILTER 20, SCHED_LOOP_RATE 400"), std::string::npos)
      << r.out;
}

}  // namespace
}  // namespace crossid::test
