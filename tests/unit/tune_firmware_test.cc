// A firmware's rate loop tuned and written for the firmware (issue 30): for ArduPilot, PX4 and
// Betaflight 4.2, a seeded identified plant (with an identification's uncertainty) tuned from the
// log's gains meets its targets on every corner; the parameters written in the firmware's file and
// read back through the firmware's own controller model give the designed loop (to float32, or to
// Betaflight's integers); every kind of malformed line of each file is refused with its line.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "common/error.h"
#include "dataset/dataset.h"
#include "tune/firmware_loops.h"

namespace crossid {
namespace {

Dataset LogWith(const std::vector<std::pair<std::string, std::string>>& md) {
  Dataset d;
  d.set_source("flight.log");
  for (const auto& [k, v] : md) d.metadata().Set(k, v);
  return d;
}

Dataset ArduPilotLog() {
  return LogWith({{"ap_ATC_RAT_RLL_P", "0.135"},
                  {"ap_ATC_RAT_RLL_I", "0.135"},
                  {"ap_ATC_RAT_RLL_D", "0.0036"},
                  {"ap_ATC_RAT_RLL_FF", "0"},
                  {"ap_ATC_RAT_RLL_D_FF", "0"},
                  {"ap_ATC_RAT_RLL_IMAX", "0.5"},
                  {"ap_ATC_RAT_RLL_FLTT", "20"},
                  {"ap_ATC_RAT_RLL_FLTE", "0"},
                  {"ap_ATC_RAT_RLL_FLTD", "20"},
                  {"ap_ATC_ANG_RLL_P", "4.5"},
                  {"ap_SCHED_LOOP_RATE", "400"}});
}

Dataset Px4Log() {
  return LogWith({{"px4_MC_ROLLRATE_P", "0.15"},
                  {"px4_MC_ROLLRATE_I", "0.2"},
                  {"px4_MC_ROLLRATE_D", "0.003"},
                  {"px4_MC_ROLLRATE_FF", "0"},
                  {"px4_MC_ROLLRATE_K", "1"},
                  {"px4_MC_RR_INT_LIM", "0.3"},
                  {"px4_IMU_DGYRO_CUTOFF", "30"},
                  {"px4_MC_ROLL_P", "6.5"}});
}

Dataset BetaflightLog() {
  return LogWith({{"firmware", "Betaflight 4.2.9 (e097f4ab7) STM32F7X2"},
                  {"bf_looptime", "125"},
                  {"bf_pid_process_denom", "2"},
                  {"bf_rollPID", "47,85,38"},
                  {"bf_pitchPID", "49,90,40"},
                  {"bf_yawPID", "32,90,0"},
                  {"bf_feedforward_weight", "90,95,90"},
                  {"bf_d_min", "23,25,0"},
                  {"bf_d_min_gain", "37"},
                  {"bf_d_min_advance", "20"},
                  {"bf_tpa_rate", "65"},
                  {"bf_tpa_breakpoint", "1350"},
                  {"bf_dterm_filter_type", "0"},
                  {"bf_dterm_lowpass_hz", "150"},
                  {"bf_dterm_lowpass_dyn_hz", "70,170"},
                  {"bf_dterm_filter2_type", "0"},
                  {"bf_dterm_lowpass2_hz", "150"},
                  {"bf_iterm_relax", "1"},
                  {"bf_iterm_relax_type", "1"},
                  {"bf_iterm_relax_cutoff", "15"},
                  {"bf_anti_gravity_mode", "0"},
                  {"bf_anti_gravity_gain", "3500"},
                  {"bf_features", "809829576"},
                  {"bf_airmode_activate_throttle", "25"},
                  {"bf_rc_smoothing_filter_type", "1, 1"},
                  {"bf_rc_smoothing_active_cutoffs", "23, 90"},
                  {"bf_ff_interpolate_sp", "2"}});
}

double Difference(const LinearLoopController& a, const LinearLoopController& b) {
  double worst = 0;
  for (double f = 0.1; f < 0.45 / a.h; f *= 1.2) {
    const double w = 2 * std::numbers::pi * f;
    worst = std::max(worst, std::abs(a.FromOutput(w) - b.FromOutput(w)) / std::abs(b.FromOutput(w)));
  }
  return worst;
}

ProcessModel P2D(double K, double tp1, double tp2, double td) {
  ProcessP2<> m;
  m.K = K;
  m.Tp1 = tp1;
  m.Tp2 = tp2;
  m.Td = td;
  return m;
}

struct Case {
  const char* name;
  Dataset log;
  double h;
  ProcessModel plant;  // command -> rate (rad/s)
  std::vector<double> std;
  std::vector<std::string> exported;
};

TEST(FirmwareTune, EachFirmwaresTuneMeetsItsTargetsAndReadsBackAsDesigned) {
  // A P2D like the SystemID sweep's (K 28 rad/s per unit, 0.62 s and 24 ms, Td 7.7 ms); Betaflight's
  // command is the PID sum / 1000, a fifth-inch quad's larger gain per unit.
  std::vector<Case> cases;
  cases.push_back(
      {"ardupilot",
       ArduPilotLog(),
       1 / 400.0,
       P2D(28.0, 0.62, 0.024, 0.0077),
       {0.3, 0.008, 0.0007, 0.0005},
       {"ATC_RAT_RLL_P", "ATC_RAT_RLL_I", "ATC_RAT_RLL_D", "ATC_RAT_RLL_FF", "ATC_RAT_RLL_D_FF",
        "ATC_RAT_RLL_IMAX", "ATC_RAT_RLL_FLTT", "ATC_RAT_RLL_FLTE", "ATC_RAT_RLL_FLTD", "ATC_ANG_RLL_P"}});
  cases.push_back(
      {"px4",
       Px4Log(),
       1 / 250.0,
       P2D(28.0, 0.62, 0.024, 0.0077),
       {0.3, 0.008, 0.0007, 0.0005},
       {"MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_ROLLRATE_FF", "MC_ROLLRATE_K", "MC_ROLL_P"}});
  cases.push_back({"betaflight",
                   BetaflightLog(),
                   1 / 4000.0,
                   P2D(900.0, 0.3, 0.02, 0.0095),
                   {15.0, 0.004, 0.0005, 0.0003},
                   {"p_roll", "i_roll", "d_roll", "d_min_roll", "f_roll", "dterm_lowpass_hz",
                    "dterm_lowpass_dyn_min_hz", "dterm_lowpass_dyn_max_hz", "dterm_lowpass2_hz"}});
  TuneTargets t;
  t.monte_carlo = 50;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const FirmwareRateLoop loop = FirmwareRateLoopOf(c.log, 0, c.h);
    EXPECT_STREQ(FirmwareName(loop.firmware), c.name);
    const TuneProblem pr = FirmwareTuneProblem(loop, c.plant, c.std, 0.01, "roll");
    const TuneOutcome o = Tune(pr, t, 5);
    ASSERT_TRUE(o.met) << o.binding;
    EXPECT_EQ(o.after_worst.met, o.after_worst.samples);
    EXPECT_EQ(o.after_worst.samples, 17);  // the estimate and the 16 corners of four parameters
    EXPECT_EQ(o.monte_carlo.met, o.monte_carlo.samples);
    const std::vector<double> pid(o.gains.begin(), o.gains.begin() + 3);
    const FirmwareParameters exported = loop.Export(pid);
    std::vector<std::string> names;
    for (const auto& p : exported) names.push_back(p.first);
    EXPECT_EQ(names, c.exported);
    const std::string file = FirmwareFile(loop.firmware, exported, "a test\nof two lines");
    const FirmwareParameters back = ParseFirmwareFile(loop.firmware, file, "roll.param");
    ASSERT_EQ(back.size(), exported.size());
    const LinearLoopController flown = loop.ReadBack(back);
    if (loop.firmware == Firmware::kBetaflight) {
      // Integers: the design's gains within half a unit, the loop read back the rounded one exactly.
      for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(std::lround(pid[i]) - pid[i]), 0.5);
      EXPECT_LT(Difference(flown, loop.Controller(pid)), 1e-12);
      // d_min on in the log: the base is the tuned D, the boost to D in the log's ratio 38 / 23.
      EXPECT_EQ(back[3].second, std::lround(pid[2]));
      EXPECT_NEAR(back[2].second, std::lround(pid[2] * 38.0 / 23.0), 1.0);
    } else {
      EXPECT_LT(Difference(flown, loop.Controller(pid)), 1e-6);  // float32's rounding
      EXPECT_NEAR(back[0].second, pid[0], 1e-6 * pid[0]);
    }
    // The tune moves the loop: the log's own gains read back give another.
    EXPECT_GT(Difference(loop.Controller(loop.start), loop.Controller(pid)), 0.05);
  }
}

TEST(FirmwareTune, MalformedLinesOfEachFileAreRefusedWithTheirLine) {
  const auto error_of = [](Firmware f, const std::string& text) {
    try {
      ParseFirmwareFile(f, text, "tune.txt");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(
      ParseFirmwareFile(Firmware::kArduPilot, "# c\n\nATC_RAT_RLL_P,0.1\nATC_RAT_RLL_I 0.2\r\n", "x").size(),
      2u);
  EXPECT_NE(error_of(Firmware::kArduPilot, "ATC_RAT_RLL_P,0.1\nATC_RAT_RLL_I\n").find("tune.txt:2"),
            std::string::npos);
  EXPECT_NE(error_of(Firmware::kArduPilot, "ATC_RAT_RLL_P,abc\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kArduPilot, "ATC-RAT,1\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kArduPilot, "ATC_RAT_RLL_P,nan\n").find("not a number"), std::string::npos);
  EXPECT_EQ(ParseFirmwareFile(Firmware::kPx4, "# c\n1\t1\tMC_ROLLRATE_P\t0.15\t9\n", "x").size(), 1u);
  EXPECT_NE(error_of(Firmware::kPx4, "1\t1\tMC_ROLLRATE_P\t0.15\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kPx4, "# c\n1\t1\tMC_ROLLRATE_P\tx\t9\n").find("tune.txt:2"),
            std::string::npos);
  EXPECT_EQ(ParseFirmwareFile(Firmware::kBetaflight, "# c\nset p_roll = 45\nsave\n", "x").size(), 1u);
  EXPECT_NE(error_of(Firmware::kBetaflight, "p_roll = 45\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kBetaflight, "set p_roll 45\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kBetaflight, "set p roll = 45\n").find("tune.txt:1"), std::string::npos);
  EXPECT_NE(error_of(Firmware::kBetaflight, "set p_roll = forty\n").find("tune.txt:1"), std::string::npos);
  // A setting the Betaflight model does not read is refused when read back, not dropped.
  const FirmwareRateLoop loop = FirmwareRateLoopOf(BetaflightLog(), 0, 1 / 4000.0);
  EXPECT_THROW(loop.ReadBack({{"p_rol", 45}}), Error);
  // A log without a controller crossid models.
  EXPECT_THROW(FirmwareRateLoopOf(LogWith({{"rate_hz", "400"}}), 0, 1 / 400.0), Error);
}

}  // namespace
}  // namespace crossid
