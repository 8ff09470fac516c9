// Real flight logs recorded by others (../shared/data/real, README there). Every test skips
// cleanly when ../shared is absent.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "common/atomic_file.h"
#include "common/csv.h"
#include "common/error.h"
#include "common/numbers.h"
#include "dataset/channels.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "frequency/step_response.h"
#include "importers/importers.h"
#include "test_util.h"
#include "ulog/ulog.h"
#include "validate/validate.h"

namespace crossid {
namespace {

const std::string kReal = crossid::test::SharedDir() + "/data/real/";
const std::string kLog1Dir = kReal + "kd0aij-impulse-response/sample_ulogs/1KHz/S250/flight3/";

bool Have(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

#define NEED(path) \
  if (!Have(path)) GTEST_SKIP() << path << " is absent (../shared not beside the repository)"

TEST(Ulog, ReproducesTheOwnersReferenceCsvsForLog1) {
  NEED(kLog1Dir + "log1.ulg");
  const UlogFile u = ReadUlog(kLog1Dir + "log1.ulg", true);
  EXPECT_TRUE(u.warnings.empty());
  int compared_topics = 0;
  for (const char* topic : {"cpuload", "sensor_accel", "sensor_gyro", "vehicle_attitude_setpoint",
                            "vehicle_rates_setpoint", "vehicle_status"}) {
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
  const UlogFile u = ReadUlog(kLog1Dir + "log1.ulg", true);
  const std::string csv = UlogTopicCsv(*u.Find("vehicle_rates_setpoint"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "timestamp,roll,pitch,yaw,thrust");
  EXPECT_NE(csv.find("\n20393133,"), std::string::npos);
  EXPECT_NE(csv.find(",0.0\n"), std::string::npos);  // whole floats as numpy prints them
}

Experiment SetpointExperiment(const Dataset& d, const char* axis,
                              std::optional<std::pair<double, double>> range = {}) {
  ExperimentOptions eo;
  eo.range = range;
  eo.input_override = std::string("sp_") + axis;
  const IdentifiedModel m = GyroModel(GyroMode::kCruise, axis[0] == 'p'   ? Axis::kRoll
                                                         : axis[0] == 'q' ? Axis::kPitch
                                                                          : Axis::kYaw);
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
    EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
    EXPECT_GT(r.fit_percent, 90) << axis;
    EXPECT_NEAR(r.Value("K"), 1.0, 0.05) << axis;  // Betaflight tracks its setpoint
    EXPECT_LT(r.Value("delay"), 0.012) << axis;    // 4-8 ms in the data's README
  }
  // Held out: fitted on the first 70 %, validated on the rest.
  ValidateOptions vo;
  vo.models = {IdentifiedModel::kGyroCruiseRoll};
  vo.input = "setpoint";
  vo.holdout = 0.3;
  vo.full_model = false;
  const VehicleFile v =
      VehicleFile::Parse("gyro: {cruise: {roll_rate: {K: 1, tau: 0.01, delay: 0.005}}}", "bf.yaml");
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
  for (const char* t :
       {"vehicle_rates_setpoint_0", "vehicle_attitude_0", "actuator_outputs_0", "sensor_combined_0"}) {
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
  EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
  EXPECT_GT(r.fit_percent, 90);
  EXPECT_NEAR(r.Value("K"), 1.09, 0.05);        // the README's quick fit: K about 1.09,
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

TEST(RealLogs, DefaultDecodeBlackboxCsvGzImportsAndGivesARateModel) {
  const std::string p = kReal + "ilya-epifanov-fc-blackbox/derived/LOG00037.BFL.01.default-decode.csv.gz";
  NEED(p);
  const Dataset d = ImportFlight({p}, {});
  EXPECT_NEAR(d.NominalRate(), 1000, 1e-9);
  EXPECT_NEAR(d.Duration(), 17.0, 0.1);
  EXPECT_EQ(*d.metadata().Find("t0_us"), "452208896");  // its first "time (us)"
  ASSERT_NE(d.metadata().Find("import_note"), nullptr);
  EXPECT_NE(d.metadata().Find("import_note")->find("flightModeFlags (flags) left out"), std::string::npos);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  s.estimate_delay = true;
  FitOptions o;
  o.max_delay_s = 0.05;
  const FitResult r = FitProcessModel({SetpointExperiment(d, "p")}, s, o);
  EXPECT_GT(r.fit_percent, 65);
  EXPECT_NEAR(r.Value("K"), 1.0, 0.15);  // a rate loop follows its setpoint
  // A first-order model of this real rate loop is an approximation, and the verdict says by how
  // much: it misses 14 % of what the setpoint explains (fit 74.4 % of an attainable 78.7 %).
  ASSERT_TRUE(r.analysed);
  EXPECT_FALSE(r.IsUsable());
  EXPECT_EQ(r.problems.front().kind, FitProblem::Kind::kInputDependent);
  EXPECT_NEAR(r.residuals.model_error_percent, 14, 2);
  EXPECT_GT(r.residuals.attainable_fit, r.fit_percent + 2);
  // A user who accepts that (an explicit bar) gets it.
  o.max_model_error = 20;
  EXPECT_TRUE(FitProcessModel({SetpointExperiment(d, "p")}, s, o).IsUsable());
}

// Every shared ULog through crossid's own ulog2csv CSVs imports, and gives what the ULog gives.
TEST(RealLogs, Ulog2csvOfEverySharedUlogImportsAsTheUlogDoes) {
  const std::vector<std::string> logs = {kLog1Dir + "log1.ulg",
                                         kReal + "PX4-pyulog/test/sample_log_small.ulg"};
  for (const auto& log : logs) {
    NEED(log);
    const UlogFile u = ReadUlog(log, true);
    const std::string dir = ::testing::TempDir() + "/ulog2csv_" + std::to_string(&log - logs.data());
    ::mkdir(dir.c_str(), 0755);
    std::vector<std::string> files;
    for (const auto& t : u.topics) {
      if (t.Rows() == 0) continue;
      files.push_back(dir + "/flight_" + t.name + "_" + std::to_string(t.multi_id) + ".csv");
      WriteFileAtomically(files.back(), UlogTopicCsv(t));
    }
    const Dataset a = ImportFlight({log}, {});
    const Dataset b = ImportFlight(files, {});
    ASSERT_EQ(a.size(), b.size()) << log;
    EXPECT_EQ(*a.metadata().Find("t0_us"), *b.metadata().Find("t0_us")) << log;
    for (const auto& c : a.channels()) {
      // The motors and sticks are scaled by parameters (PWM_MIN/MAX, RC_MAP_*) that a ULog
      // holds and its CSVs do not: the CSV route takes the defaults (docs/import.md).
      if (c.name.size() == 2 && (c.name[0] == 'm' || c.name[0] == 'u')) continue;
      ASSERT_TRUE(b.Has(c.name)) << log << " " << c.name;
      for (std::size_t k = 0; k < a.size(); ++k) {
        const double x = c.values[k], y = b.Get(c.name)[k];
        if (std::isnan(x)) {
          EXPECT_TRUE(std::isnan(y)) << c.name << " " << k;
        } else {
          ASSERT_NEAR(x, y, 1e-6 * (1 + std::abs(x))) << log << " " << c.name << " " << k;
        }
      }
    }
  }
}

TEST(RealLogs, TheOwnersUlog2csvDumpsImport) {
  for (const std::string& dir : std::vector<std::string>{
           kLog1Dir, kReal + "kd0aij-impulse-response/sample_ulogs/S250AQ/2016-12-05/log002/",
           kReal + "kd0aij-impulse-response/sample_ulogs/ZMR250/flips_250/"}) {
    NEED(dir);
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      if (e.path().extension() == ".csv") files.push_back(e.path().string());
    }
    std::sort(files.begin(), files.end());
    const Dataset d = ImportFlight(files, {});
    EXPECT_TRUE(d.Has("p") && d.Has("sp_p")) << dir;
    EXPECT_GT(d.Duration(), 10) << dir;
  }
}

// A ULog import's rates and attitude are the source topics' values at t0_us + t (linear
// between messages; the attitude compared on the circle).
TEST(RealLogs, UlogImportEqualsTheTopicsSampledAtTZeroPlusT) {
  const std::string log = kReal + "PX4-pyulog/test/sample_log_small.ulg";
  NEED(log);
  const UlogFile u = ReadUlog(log);
  const Dataset d = ImportFlight({log}, {});
  const double t0 = *ParseDouble(*d.metadata().Find("t0_us"));
  auto at = [](const UlogTopic& t, const std::string& field, double us) {
    const auto& ts = *t.Column("timestamp");
    const auto& x = *t.Column(field);
    const auto it = std::upper_bound(ts.begin(), ts.end(), us);
    const std::size_t j = static_cast<std::size_t>(it - ts.begin());
    if (j == 0 || j >= ts.size()) return std::nan("");
    const double w = (us - ts[j - 1]) / (ts[j] - ts[j - 1]);
    return x[j - 1] + w * (x[j] - x[j - 1]);
  };
  const UlogTopic* av = u.Find("vehicle_angular_velocity");
  const UlogTopic* att = u.Find("vehicle_attitude");
  ASSERT_NE(av, nullptr);
  ASSERT_NE(att, nullptr);
  std::size_t checked = 0;
  for (std::size_t k = 0; k < d.size(); ++k) {
    const double us = t0 + d.t()[k] * 1e6;
    const double p = at(*av, "xyz[0]", us);
    if (std::isnan(p)) continue;
    EXPECT_NEAR(d.Get("p")[k], p, 1e-9 + 1e-7 * std::abs(p)) << k;
    // Roll from the quaternion at the same instant.
    double q[4];
    for (int i = 0; i < 4; ++i) q[i] = at(*att, "q[" + std::to_string(i) + "]", us);
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    const double roll =
        std::atan2(2 * (q[0] * q[1] + q[2] * q[3]) / (n * n), 1 - 2 * (q[1] * q[1] + q[2] * q[2]) / (n * n));
    double diff = d.Get("phi")[k] - roll;
    diff -= 2 * std::numbers::pi * std::round(diff / (2 * std::numbers::pi));
    EXPECT_NEAR(diff, 0, 1e-4) << k;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

const std::string kArdu = crossid::test::SharedDir() + "/data/ardupilot/";

// A number of the synthetic flight's truth.json ("b": 45.0, ...): read from the file, not copied.
double TruthNumber(const std::string& text, const std::string& key) {
  const auto at = text.find("\"" + key + "\":");
  if (at == std::string::npos) return NAN;
  return std::strtod(text.c_str() + at + key.size() + 3, nullptr);
}

// The synthetic SystemID flight: its one sweep found where the chirp really is (SIDD runs on,
// target 0, until the pilot leaves mode 25), and its plant b e^(-Td s) / ((tau_m s + 1)(s + d))
// recovered as P2D from the mixer output to the SIDD gyro, within 2 %.
TEST(ArduPilot, SyntheticSystemIdSweepGivesItsPlant) {
  const std::string bin = kArdu + "synthetic_systemid_roll.bin";
  NEED(bin);
  std::ifstream tf(kArdu + "synthetic_systemid_roll.truth.json");
  const std::string truth((std::istreambuf_iterator<char>(tf)), std::istreambuf_iterator<char>());
  const double b = TruthNumber(truth, "b"), d = TruthNumber(truth, "d"), tau_m = TruthNumber(truth, "tau_m"),
               Td = TruthNumber(truth, "Td"), loop = TruthNumber(truth, "loop_hz");
  ASSERT_TRUE(std::isfinite(b) && std::isfinite(d) && std::isfinite(tau_m) && std::isfinite(Td) && loop > 0);

  const std::vector<SystemIdSweep> sweeps = SystemIdSweeps(bin);
  ASSERT_EQ(sweeps.size(), 1u);
  const SystemIdSweep& w = sweeps[0];
  EXPECT_EQ(w.axis, static_cast<int>(TruthNumber(truth, "SID_AXIS")));
  EXPECT_EQ(w.axis_name, "mixer roll");
  EXPECT_DOUBLE_EQ(w.f_start_hz, TruthNumber(truth, "SID_F_START_HZ"));
  EXPECT_DOUBLE_EQ(w.f_stop_hz, TruthNumber(truth, "SID_F_STOP_HZ"));
  EXPECT_NEAR(w.magnitude, TruthNumber(truth, "SID_MAGNITUDE"), 1e-7);
  EXPECT_DOUBLE_EQ(w.record_s, TruthNumber(truth, "SID_T_REC"));
  // The chirp starts SYSTEM_ID_DELAY after SIDS and lasts SID_T_REC; SIDD goes on after it.
  EXPECT_NEAR(w.t0 - w.declared_s, TruthNumber(truth, "SYSTEM_ID_DELAY"), 2 / loop);
  EXPECT_NEAR(w.t1 - w.t0, w.record_s, 2 / loop);
  EXPECT_GT(w.left_s, w.t1 + 2.5);
  EXPECT_NEAR(w.rate_hz, loop, 1);
  EXPECT_EQ(w.input, "ctl_roll");
  EXPECT_EQ(w.output, "sid_p");

  ImportOptions io;
  io.systemid = 1;
  const Dataset sweep = ImportFlight({bin}, io);
  EXPECT_NEAR(sweep.Duration(), w.record_s, 2 / loop);
  EXPECT_EQ(*sweep.metadata().Find("rate_hz"), "400");
  ModelSpec spec = SpecOf(IdentifiedModel::kProcess);
  spec.input = w.input;
  spec.output = w.output;
  ExperimentOptions eo;
  eo.output_shift_s = 1 / loop;  // truth.json: p sampled at the end of each loop
  const Experiment e = MakeExperiment(sweep, spec, eo);
  ModelStructure s;
  s.kind = ProcessKind(ProcessStructure::kP2);
  s.estimate_delay = true;
  s.zero_order_hold = true;  // u held over each loop
  const FitResult r = FitProcessModel({e}, s, {});
  EXPECT_TRUE(r.IsUsable()) << r.BriefReport();
  const auto& m = r.Model<ProcessP2<>>();
  EXPECT_NEAR(m.K / m.Tp1, b, 0.02 * b);
  EXPECT_NEAR(1 / m.Tp1, d, 0.02 * d);
  EXPECT_NEAR(m.Tp2, tau_m, 0.02 * tau_m);
  EXPECT_NEAR(m.Td, Td, 0.02 * Td);
  EXPECT_GT(r.fit_percent, 95);
  // Without the end-of-loop sampling and with the input linear between samples, the delay comes
  // out half a loop short (what the log's stamps say): the option is what the truth needs.
  const FitResult stamped = FitProcessModel({MakeExperiment(sweep, spec, {})},
                                            [&] {
                                              ModelStructure f = s;
                                              f.zero_order_hold = false;
                                              return f;
                                            }(),
                                            {});
  EXPECT_NEAR(stamped.Model<ProcessP2<>>().Td, Td - 0.5 / loop, 0.3 / loop);
}

// Both real logs import: ArduCopter 4.6.2 (RATE, ATT, IMU, RCOU, RCIN on RATE's time base, its motors
// in our order) and ArduPlane 3.8.2 (no RATE: the IMU's rates; no motor mapping for a plane), with
// the channels equal to the messages' values at the grid's instants.
// Every channel an ArduPilot import makes has its unit (crossid info showed "?" for sid_p).
TEST(ArduPilot, EveryImportedChannelHasItsUnit) {
  for (const std::string& f :
       {kArdu + "synthetic_systemid_roll.bin", kArdu + "arducopter-4.6.2_backend_log_80k.bin"}) {
    NEED(f);
    const Dataset d = ImportFlight({f}, {});
    const std::vector<std::string> names = d.ColumnNames();
    ASSERT_GT(names.size(), 1u);
    for (std::size_t i = 1; i < names.size(); ++i)  // "t" first
      EXPECT_FALSE(ChannelUnit(names[i]).empty()) << f << ": " << names[i];
  }
}

TEST(ArduPilot, RealLogsImportOnOneTimeBase) {
  const std::string copter = kArdu + "arducopter-4.6.2_backend_log_80k.bin";
  const std::string plane = kArdu + "arduplane-3.8.2_pymavlink_test.BIN";
  NEED(copter);
  const Dataset c = ImportFlight({copter}, {});
  EXPECT_EQ(*c.metadata().Find("source_format"), "ardupilot-dataflash");
  for (const char* ch :
       {"p", "q", "r", "sp_p", "ctl_roll", "phi", "psi", "fz", "m1", "m4", "ua", "uth", "ap_mode"})
    EXPECT_TRUE(c.Has(ch)) << ch;
  // RATE's first row (reference/...RATE.csv: TimeUS 140184892, R in deg/s) against the channel.
  const CsvTable rate = ReadCsv(kArdu + "reference/arducopter-4.6.2_backend_log_80k.RATE.csv");
  const double t0_us = ParseDouble(*c.metadata().Find("t0_us")).value();
  const auto& tus = *rate.Find("TimeUS");
  const auto& R = *rate.Find("R");
  int checked = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {  // linear between RATE's rows, as docs/import.md says
    const double t = t0_us + c.t()[i] * 1e6;
    for (std::size_t k = 0; k + 1 < tus.size(); ++k) {
      if (tus[k] <= t && t <= tus[k + 1]) {
        const double want = R[k] + (t - tus[k]) / (tus[k + 1] - tus[k]) * (R[k + 1] - R[k]);
        EXPECT_NEAR(c.Get("p")[i], want * std::numbers::pi / 180, 1e-6) << c.t()[i];
        ++checked;
      }
    }
  }
  EXPECT_GE(checked, 1);
  // Angles too (ATT.Roll in degrees, interpolated on the circle in radians).
  const CsvTable att = ReadCsv(kArdu + "reference/arducopter-4.6.2_backend_log_80k.ATT.csv");
  const auto& aus = *att.Find("TimeUS");
  const auto& roll = *att.Find("Roll");
  const auto& yaw = *att.Find("Yaw");
  int angles = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double t = t0_us + c.t()[i] * 1e6;
    for (std::size_t k = 0; k + 1 < aus.size(); ++k) {
      if (aus[k] <= t && t <= aus[k + 1]) {
        const double w = (t - aus[k]) / (aus[k + 1] - aus[k]);
        EXPECT_NEAR(c.Get("phi")[i], (roll[k] + w * (roll[k + 1] - roll[k])) * std::numbers::pi / 180, 1e-6);
        double psi = (yaw[k] + w * (yaw[k + 1] - yaw[k])) * std::numbers::pi / 180;  // no wrap inside a step
        psi = std::remainder(psi, 2 * std::numbers::pi);
        EXPECT_NEAR(std::remainder(c.Get("psi")[i] - psi, 2 * std::numbers::pi), 0, 1e-6);
        ++angles;
      }
    }
  }
  EXPECT_GE(angles, 1);
  for (double m : c.Get("m1")) EXPECT_TRUE(!std::isfinite(m) || (m >= -1.0001 && m <= 1.0001)) << m;
  NEED(plane);
  const Dataset p = ImportFlight({plane}, {});
  EXPECT_TRUE(p.Has("p") && p.Has("phi"));
  EXPECT_FALSE(p.Has("m1"));
  EXPECT_NE(p.metadata().Find("import_warning")->find("RCOU not mapped to motors"), std::string::npos);
  // No sweep: --systemid is a clear error naming the file.
  ImportOptions io;
  io.systemid = 1;
  try {
    ImportFlight({copter}, io);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(copter + ": no SystemID sweep"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// Issue 28: the first two logs of btfl_001 end in a crash (every gyro axis at the sensor's 2000 deg/s).
// Over the whole flight the roll model is refused as not one regime, the message naming the crash
// and the range before it; over that range the model is written (K about 1: Betaflight tracks its
// setpoint), the punch-outs named and left in.
TEST(RealLogs, ABetaflightCrashIsNamedAndTheFlightBeforeItFitted) {
  const std::string bbl = kReal + "gimbal-ghost/test/btfl_001.bbl";
  NEED(bbl);
  ImportOptions io;
  io.log = 1;
  const Dataset bf = ImportFlight({bbl}, io);
  ModelStructure s;
  s.kind = ModelKind::kFirstOrder;
  s.estimate_delay = true;
  const FitResult whole = FitProcessModel({SetpointExperiment(bf, "p")}, s, {});
  ASSERT_FALSE(whole.IsUsable());
  const FitProblem& p = whole.problems.front();
  EXPECT_EQ(p.kind, FitProblem::Kind::kNotOneRegime);
  EXPECT_NE(p.message.find("p reaches 35.3 rad/s at 64.82-65.90 s"), std::string::npos) << p.message;
  EXPECT_NE(p.message.find("the longest stretch free of them is 0.00-64.82 s (--range -0.001:64.817)"),
            std::string::npos)
      << p.message;
  EXPECT_LT(whole.fit_percent, 10);  // what a fit through the crash is worth
  const FitResult before = FitProcessModel({SetpointExperiment(bf, "p", std::pair{-0.001, 64.817})}, s, {});
  EXPECT_TRUE(before.IsUsable()) << before.BriefReport();
  EXPECT_GT(before.fit_percent, 90);
  EXPECT_NEAR(before.Value("K"), 1.0, 0.02);
  EXPECT_LT(before.Value("delay"), 0.012);
  std::size_t named = 0;
  for (const FitWarning& w : before.warnings) named += w.kind == FitWarning::Kind::kIrregular ? 1 : 0;
  EXPECT_EQ(named, 2u);  // a punch-out, and the stick centred at the start
}

// Step responses of real rate loops (crossid step): Betaflight's roll, pitch and yaw (btfl_001 log 3,
// 250 Hz, decoded natively) and PX4's roll (ZMR250 flips), against what their time-domain fits say
// (K about 1, delays of 5 and 45 ms) and what a tuned rate loop is (a rise of tens of ms).
TEST(RealLogs, StepResponsesOfBetaflightAndPx4RateLoops) {
  const std::string bbl = kReal + "gimbal-ghost/test/btfl_001.bbl";
  NEED(bbl);
  ImportOptions io;
  io.log = 3;
  const Dataset bf = ImportFlight({bbl}, io);
  StepOptions o;
  o.window_s = 3;
  o.length_s = 0.8;
  for (const char* ax : {"p", "q", "r"}) {
    SCOPED_TRACE(ax);
    const StepResponse s = EstimateStepResponse(bf.Get(std::string("sp_") + ax), bf.Get(ax), 250, o);
    EXPECT_NEAR(s.final_value, 1.0, 0.06);
    EXPECT_GT(s.rise_time_s, 0.008);
    EXPECT_LT(s.rise_time_s, 0.04);
    EXPECT_GT(s.delay_s, 0.004);  // the time-domain fit's 5 ms delay plus the rise to 50 %
    EXPECT_LT(s.delay_s, 0.015);
    EXPECT_LT(s.overshoot_percent, 40);
    EXPECT_GT(s.windows_used, 60u);
  }
  const std::string dir = kReal + "kd0aij-impulse-response/sample_ulogs/ZMR250/flips_250/";
  NEED(dir + "log001_vehicle_rates_setpoint_0.csv");
  std::vector<std::string> files;
  for (const char* t :
       {"vehicle_rates_setpoint_0", "vehicle_attitude_0", "actuator_outputs_0", "sensor_combined_0"})
    files.push_back(dir + "log001_" + t + ".csv");
  const Dataset px = ImportFlight(files, {}).Slice(11.6, 100.0);  // the complete stretch (see above)
  const double fs = std::round(1.0 / (px.t()[1] - px.t()[0]));
  o.window_s = 4;  // 3 s windows cut its flips: the mean of 3 s ones came out 1.30
  const StepResponse s = EstimateStepResponse(px.Get("sp_p"), px.Get("p"), fs, o);
  EXPECT_NEAR(s.final_value, 1.09, 0.1);  // the fit's K
  EXPECT_GT(s.delay_s, 0.04);             // its 45 ms delay and more
  EXPECT_LT(s.delay_s, 0.1);
}

}  // namespace
}  // namespace crossid
