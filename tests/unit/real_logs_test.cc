// Real flight logs recorded by others (../shared/data/real, README there). Every test skips
// cleanly when ../shared is absent.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"
#include "common/csv.h"
#include "common/error.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "importers/importers.h"
#include "ulog/ulog.h"
#include "validate/validate.h"

namespace crossid {
namespace {

const std::string kReal = std::string(CROSSID_SOURCE_DIR) + "/../shared/data/real/";
const std::string kLog1Dir = kReal + "kd0aij-impulse-response/sample_ulogs/1KHz/S250/flight3/";

bool Have(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

#define NEED(path) \
  if (!Have(path)) GTEST_SKIP() << path << " is absent (../shared not beside the repository)"

TEST(Ulog, ReproducesTheOwnersReferenceCsvsForLog1) {
  NEED(kLog1Dir + "log1.ulg");
  const UlogFile u = ReadUlog(kLog1Dir + "log1.ulg");
  EXPECT_TRUE(u.warnings.empty());
  int compared_topics = 0;
  for (const char* topic : {"cpuload", "sensor_accel", "sensor_gyro", "vehicle_attitude_setpoint", "vehicle_rates_setpoint",
                            "vehicle_status"}) {
    const CsvTable ref = ReadCsv(kLog1Dir + "log1_" + topic + "_0.csv");
    const UlogTopic* t = u.Find(topic);
    ASSERT_NE(t, nullptr) << topic;
    // Same columns, in the same order.
    ASSERT_EQ(t->fields.size(), ref.names.size()) << topic;
    for (std::size_t c = 0; c < ref.names.size(); ++c) EXPECT_EQ(t->fields[c].name, ref.names[c]) << topic;
    // Every row, within the reference's 6 printed digits.
    ASSERT_EQ(t->Rows(), ref.columns[0].size()) << topic;
    for (std::size_t c = 0; c < ref.names.size(); ++c) {
      for (std::size_t r = 0; r < t->Rows(); ++r) {
        const double a = t->columns[c][r], b = ref.columns[c][r];
        ASSERT_LE(std::abs(a - b), 6e-6 * std::max(std::abs(b), 1.0) + 1e-300)
            << topic << "." << ref.names[c] << " row " << r << ": " << a << " vs " << b;
      }
    }
    ++compared_topics;
  }
  EXPECT_EQ(compared_topics, 6);
  EXPECT_EQ(u.info.at("ver_hw"), "PX4FMU_V4");
  EXPECT_EQ(u.dropouts, 3u);  // as pyulog's ulog_info says
  EXPECT_NEAR(u.parameters.at("MC_ROLLRATE_P"), 0.0, 10.0);
}

TEST(Ulog, ReadsTheNewerSampleLog) {
  const std::string p = kReal + "PX4-pyulog/test/sample_log_small.ulg";
  NEED(p);
  const UlogFile u = ReadUlog(p);
  EXPECT_EQ(u.version, 1);
  // Counts from pyulog's ulog_info (derived/sample_log_small_info.txt).
  EXPECT_EQ(u.Find("vehicle_angular_velocity")->Rows(), 1812u);
  EXPECT_EQ(u.Find("sensor_combined")->Rows(), 1298u);
  EXPECT_EQ(u.Find("actuator_controls_0")->Rows(), 1812u);
  EXPECT_EQ(u.info.at("ver_hw"), "CUBEPILOT_CUBEORANGE");
  EXPECT_EQ(u.messages.size(), 3u);
  EXPECT_NE(u.messages[0].text.find("Takeoff detected"), std::string::npos);
  EXPECT_GT(u.parameters.size(), 900u);
}

TEST(Ulog, MalformedFilesAreClearErrors) {
  NEED(kLog1Dir + "log1.ulg");
  const std::string bytes = ReadWholeFile(kLog1Dir + "log1.ulg");
  // Truncated: what came before the cut is kept, the cut message dropped with a warning.
  const UlogFile cut = ParseUlog(bytes.substr(0, bytes.size() / 2 + 7), "cut.ulg");
  ASSERT_FALSE(cut.warnings.empty());
  EXPECT_NE(cut.warnings[0].find("cut off by the end of the file"), std::string::npos);
  EXPECT_GT(cut.Find("sensor_gyro")->Rows(), 1000u);
  // Bad magic.
  std::string bad = bytes;
  bad[1] = 'X';
  try {
    ParseUlog(bad, "bad.ulg");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "bad.ulg: not a ULog file (bad magic at byte 0)");
  }
  EXPECT_THROW(ParseUlog(bytes.substr(0, 10), "short.ulg"), Error);
  // A definition that lies about its size: cpuload's format grows by a field.
  std::string lie = bytes;
  const auto at = lie.find("cpuload:uint64_t timestamp;float load;");
  ASSERT_NE(at, std::string::npos);
  lie.replace(at, 38, "cpuload:uint64_t timestamp;double lod;");  // same length, 4 more bytes of payload
  // pyulog skips such messages as corrupt; so does crossid, with a warning that counts them.
  const UlogFile lied = ParseUlog(lie, "lie.ulg");
  EXPECT_EQ(lied.Find("cpuload")->Rows(), 0u);
  EXPECT_GT(lied.Find("cpuload")->corrupt_messages, 0u);
  ASSERT_FALSE(lied.warnings.empty());
  EXPECT_NE(lied.warnings.back().find("skipped as corrupt"), std::string::npos) << lied.warnings.back();
}

TEST(Ulog, CsvLayoutIsUlog2csvs) {
  NEED(kLog1Dir + "log1.ulg");
  const UlogFile u = ReadUlog(kLog1Dir + "log1.ulg");
  const std::string csv = UlogTopicCsv(*u.Find("vehicle_rates_setpoint"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "timestamp,roll,pitch,yaw,thrust");
  EXPECT_NE(csv.find("\n20393133,"), std::string::npos);
  EXPECT_NE(csv.find(",0.0\n"), std::string::npos);  // whole floats as numpy prints them
}

Experiment SetpointExperiment(const Dataset& d, const char* axis, std::optional<std::pair<double, double>> range = {}) {
  ExperimentOptions eo;
  eo.range = range;
  eo.input_override = std::string("sp_") + axis;
  const IdentifiedModel m = GyroModel("cruise", axis[0] == 'p' ? "roll" : axis[0] == 'q' ? "pitch" : "yaw");
  return MakeExperiment(d, SpecOf(m), eo);
}

TEST(RealLogs, BetaflightRateModelsReachNinetyPercentAndHoldOnAHeldOutStretch) {
  const std::string p = kReal + "gimbal-ghost/derived/btfl_001.bbl.03.subset.csv";
  NEED(p);
  const Dataset d = ImportFlight({p}, {});
  EXPECT_EQ(*d.metadata().Find("rate_hz"), "250");
  ModelStructure s;
  s.estimate_delay = true;
  for (const char* axis : {"p", "r"}) {
    const FitResult r = FitProcessModel({SetpointExperiment(d, axis)}, s, {});
    EXPECT_GT(r.fit_percent, 90) << axis;
    EXPECT_NEAR(r.Value("K"), 1.0, 0.05) << axis;             // Betaflight tracks its setpoint
    EXPECT_LT(r.Value("delay"), 0.012) << axis;              // 4-8 ms in the data's README
  }
  // Held out: fitted on the first 70 %, validated on the rest.
  ValidateOptions vo;
  vo.models = {IdentifiedModel::kGyroCruiseRoll};
  vo.input = "setpoint";
  vo.holdout = 0.3;
  vo.full_model = false;
  const VehicleFile v = VehicleFile::Parse("gyro: {cruise: {roll_rate: {K: 1, tau: 0.01, delay: 0.005}}}", "bf.yaml");
  const ValidationReport rep = Validate(v, {d}, vo);
  ASSERT_EQ(rep.models.size(), 1u);
  EXPECT_GT(rep.models[0].fit, 90);
  EXPECT_TRUE(rep.models[0].holdout);
  // (The thesis's +-1 rad/s limit is for its gentle vehicle: these flips reach 12 rad/s, and
  // the verdict says so; the fit on the held-out stretch is what this test asks.)
}

TEST(RealLogs, Px4RateModelOfTheZmr250FlipsFlight) {
  const std::string dir = kReal + "kd0aij-impulse-response/sample_ulogs/ZMR250/flips_250/";
  NEED(dir + "log001_vehicle_rates_setpoint_0.csv");
  std::vector<std::string> files;
  for (const char* t : {"vehicle_rates_setpoint_0", "vehicle_attitude_0", "actuator_outputs_0", "sensor_combined_0"}) {
    files.push_back(dir + "log001_" + t + ".csv");
  }
  const Dataset d = ImportFlight(files, {});
  ModelStructure s;
  s.estimate_delay = true;
  // Dropouts leave NaN gaps; the estimator names the longest clean stretch, which we then fit.
  try {
    FitProcessModel({SetpointExperiment(d, "p")}, s, {});
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the longest complete stretch is"), std::string::npos);
  }
  const FitResult r = FitProcessModel({SetpointExperiment(d, "p", std::make_pair(11.6, 100.0))}, s, {});
  EXPECT_GT(r.fit_percent, 90);
  EXPECT_NEAR(r.Value("K"), 1.09, 0.05);       // the README's quick fit: K about 1.09,
  EXPECT_NEAR(r.Value("delay"), 0.045, 0.015);  // delay about 50 ms, tau 16-24 ms
  EXPECT_NEAR(r.Value("tau"), 0.02, 0.008);
}

TEST(RealLogs, Log1UlogImportsWithItsRateSetpoints) {
  NEED(kLog1Dir + "log1.ulg");
  const Dataset d = ImportFlight({kLog1Dir + "log1.ulg"}, {});
  EXPECT_TRUE(d.Has("p") && d.Has("sp_p") && d.Has("fz"));
  EXPECT_NEAR(d.Duration(), 46, 1.0);
  EXPECT_NEAR(d.NominalRate(), 208, 5);
}

}  // namespace
}  // namespace crossid
