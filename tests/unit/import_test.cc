// The importers on small files written here in the layouts the reference tools write
// (blackbox_decode with its option variants, pyulog's ulog2csv): numbers, units, text columns,
// gzip, topic names, instances, t0_us, and how each kind of channel crosses onto the time base.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <numbers>
#include <string>

#include "common/csv.h"
#include "common/error.h"
#include "common/numbers.h"
#include "importers/importers.h"
#include "log/log_reader.h"
#include "log/log_writer.h"
#include "test_util.h"

namespace crossid {
namespace {

// A blackbox_decode-like CSV at 500 Hz: gyro and setpoint sinusoids, flags as names.
std::string BetaflightCsv(const std::string& time_header, double time_scale, const std::string& gyro_unit,
                          double gyro_scale, int rows = 1000, double t0_us = 5000000) {
  std::string s = "loopIteration, " + time_header +
                  ", rcCommand[0], rcCommand[1], rcCommand[2], rcCommand[3], " +
                  "setpoint[0], setpoint[1], setpoint[2], setpoint[3], vbatLatest (V), gyroADC[0]" +
                  gyro_unit + ", gyroADC[1]" + gyro_unit + ", gyroADC[2]" + gyro_unit +
                  ", flightModeFlags (flags), stateFlags (flags), failsafePhase (flags)\n";
  for (int i = 0; i < rows; ++i) {
    const double t = t0_us + 2000.0 * i;
    const double deg = 100 * std::sin(2 * std::numbers::pi * 2 * i / 500.0);
    s += std::to_string(i) + ", " + FormatDouble(t * time_scale) + ", 10, 0, 0, 1500, " + FormatDouble(deg) +
         ", 0, 0, 500, 16.2, " + FormatDouble(deg * gyro_scale) + ", 0, 0, " +
         (i < 100 ? "0" : "ANGLE_MODE") + ", GPS_FIX_HOME|GPS_FIX, IDLE\n";
  }
  return s;
}

TEST(CsvNumbers, InfinitiesAndNanAreNumbersAsUlog2csvWritesThem) {
  double v = 0;
  ASSERT_TRUE(ParseCsvNumber("inf", &v));
  EXPECT_TRUE(std::isinf(v) && v > 0);
  ASSERT_TRUE(ParseCsvNumber("-inf", &v));
  EXPECT_TRUE(std::isinf(v) && v < 0);
  ASSERT_TRUE(ParseCsvNumber("+Infinity", &v));
  EXPECT_TRUE(std::isinf(v) && v > 0);
  ASSERT_TRUE(ParseCsvNumber("NaN", &v));
  EXPECT_TRUE(std::isnan(v));
  EXPECT_FALSE(ParseCsvNumber("infx", &v));
  EXPECT_FALSE(ParseCsvNumber("1,5", &v));
  const CsvTable t = ParseCsv("timestamp,vxy_max,hagl_min\n1,inf,-inf\n2,nan,3\n", "p.csv");
  EXPECT_TRUE(std::isinf((*t.Find("vxy_max"))[0]));
  EXPECT_TRUE(std::isnan((*t.Find("vxy_max"))[1]));
  // Text is still an error where numbers are required.
  try {
    ParseCsv("input,thrust\n1,IDLE\n", "stand.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "stand.csv:2: field 2 (thrust) is not a number: \"IDLE\"");
  }
}

TEST(BetaflightCsv, DefaultDecodeWithFlagNamesAndUnitsImports) {
  test::TempDir dir;
  test::WriteText(dir.File("a.csv"), BetaflightCsv("time (us)", 1, "", 1));
  const Dataset d = ImportFlight({dir.File("a.csv")}, {});
  ASSERT_TRUE(d.Has("p") && d.Has("sp_p"));
  EXPECT_NEAR(d.NominalRate(), 500, 1e-9);
  EXPECT_EQ(*d.metadata().Find("t0_us"), "5000000");
  const std::string* note = d.metadata().Find("import_note");
  ASSERT_NE(note, nullptr);
  EXPECT_NE(note->find("flightModeFlags (flags) left out: it holds names (e.g. \"ANGLE_MODE\")"),
            std::string::npos)
      << *note;
  EXPECT_NE(note->find("failsafePhase (flags) left out"), std::string::npos);
  // The setpoint and gyro (deg/s) in rad/s.
  EXPECT_NEAR(d.Get("p")[125],
              100 * std::sin(2 * std::numbers::pi * 2 * 125 / 500.0) * std::numbers::pi / 180, 1e-9);
}

TEST(BetaflightCsv, UnitOptionsOfTheDecoderGiveTheSameChannels) {
  test::TempDir dir;
  test::WriteText(dir.File("raw.csv"), BetaflightCsv("time (us)", 1, "", 1));
  test::WriteText(dir.File("rad.csv"), BetaflightCsv("time (s)", 1e-6, " (rad/s)", std::numbers::pi / 180));
  test::WriteText(dir.File("deg.csv"), BetaflightCsv("time (ms)", 1e-3, " (deg/s)", 1));
  const Dataset a = ImportFlight({dir.File("raw.csv")}, {});
  for (const char* f : {"rad.csv", "deg.csv"}) {
    const Dataset b = ImportFlight({dir.File(f)}, {});
    ASSERT_EQ(b.size(), a.size()) << f;
    for (std::size_t k = 0; k < a.size(); k += 37)
      EXPECT_NEAR(b.Get("p")[k], a.Get("p")[k], 1e-9) << f << " " << k;
    EXPECT_EQ(*b.metadata().Find("t0_us"), "5000000") << f;
  }
  // A unit the importer does not know leaves the field out with a note; the rest imports.
  test::WriteText(dir.File("odd.csv"), BetaflightCsv("time (us)", 1, " (furlongs)", 1));
  EXPECT_THROW(ImportFlight({dir.File("odd.csv")}, {}), Error);  // no gyro at all: said, not guessed
}

TEST(BetaflightCsv, GzipIsReadDirectly) {
  test::TempDir dir;
  const std::string text = BetaflightCsv("time (us)", 1, "", 1);
  gzFile gz = gzopen(dir.File("a.csv.gz").c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  ASSERT_EQ(gzwrite(gz, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(gz);
  test::WriteText(dir.File("a.csv"), text);
  const Dataset z = ImportFlight({dir.File("a.csv.gz")}, {});
  const Dataset p = ImportFlight({dir.File("a.csv")}, {});
  ASSERT_EQ(z.size(), p.size());
  EXPECT_EQ(z.Get("p"), p.Get("p"));
  test::WriteText(dir.File("bad.csv.gz"), std::string("\x1f\x8b\x08\x00garbage", 12));
  EXPECT_THROW(ImportFlight({dir.File("bad.csv.gz")}, {}), Error);
  // Issue 34: cut short (a truncated copy), refused naming the file, not imported as a shorter flight.
  const std::string whole = test::ReadText(dir.File("a.csv.gz"));
  test::WriteText(dir.File("cut.csv.gz"), whole.substr(0, whole.size() * 2 / 3));
  try {
    ImportFlight({dir.File("cut.csv.gz")}, {});
    FAIL() << "a truncated gzip imported";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.csv.gz: the gzip stream is cut short"), std::string::npos)
        << e.what();
  }
}

// A raw blackbox file is decoded natively (tests/unit/blackbox_test.cc); one whose header
// declares no fields is one line naming the file and the log's byte offset.
TEST(BetaflightCsv, ARawBlackboxLogWithoutFieldsIsAClearError) {
  test::TempDir dir;
  test::WriteText(dir.File("LOG1.BFL"),
                  "H Product:Blackbox flight data recorder by Nicholas Sherlock\nH Data version:2\n");
  try {
    ImportFlight({dir.File("LOG1.BFL")}, {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              dir.File("LOG1.BFL") + ": log 1 (byte 0): no \"Field I name\" header: not a blackbox log");
  }
}

// ulog2csv layout: <log>_<topic>_<multi>.csv, timestamps in us.
std::string RatesCsv(double t0_us, int rows, double dt_us, double value) {
  std::string s = "timestamp,roll,pitch,yaw,thrust\n";
  for (int i = 0; i < rows; ++i)
    s += FormatDouble(t0_us + dt_us * i) + "," + FormatDouble(value) + ",0,0,0.5\n";
  return s;
}

std::string AttitudeCsv(double t0_us, int rows, double dt_us, double roll0_deg, double roll_step_deg,
                        double rollspeed = 0.5) {
  std::string s = "timestamp,rollspeed,pitchspeed,yawspeed,q[0],q[1],q[2],q[3]\n";
  for (int i = 0; i < rows; ++i) {
    const double roll = (roll0_deg + roll_step_deg * i) * std::numbers::pi / 180;
    s += FormatDouble(t0_us + dt_us * i) + "," + FormatDouble(rollspeed) + ",0,0," +
         FormatDouble(std::cos(roll / 2)) + "," + FormatDouble(std::sin(roll / 2)) + ",0,0\n";
  }
  return s;
}

std::string StatusCsv(const std::vector<std::pair<double, int>>& rows) {
  std::string s = "timestamp,nav_state,arming_state\n";
  for (const auto& [t, n] : rows) s += FormatDouble(t) + "," + std::to_string(n) + ",2\n";
  return s;
}

TEST(Px4Csv, TopicNamesAreMatchedExactlyAndInstanceZeroIsUsedWhateverTheOrder) {
  test::TempDir dir;
  test::WriteText(dir.File("my_log_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 500, 4000, 0.1));
  test::WriteText(dir.File("my_log_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0));
  test::WriteText(dir.File("my_log_vehicle_attitude_1.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0, 9.5));
  test::WriteText(dir.File("my_log_vtol_vehicle_status_0.csv"), StatusCsv({{1e6, 17}, {3e6, 17}}));
  test::WriteText(dir.File("my_log_vehicle_status_0.csv"), StatusCsv({{1e6, 0}, {2e6, 10}}));
  const std::vector<std::string> files = {
      dir.File("my_log_vehicle_attitude_1.csv"), dir.File("my_log_vtol_vehicle_status_0.csv"),
      dir.File("my_log_vehicle_rates_setpoint_0.csv"), dir.File("my_log_vehicle_attitude_0.csv"),
      dir.File("my_log_vehicle_status_0.csv")};
  const Dataset d = ImportFlight(files, {});
  ASSERT_TRUE(d.Has("nav_state"));
  for (double v : d.Get("nav_state")) EXPECT_TRUE(v == 0 || v == 10) << v;  // never vtol's 17, never blended
  for (double v : d.Get("p")) EXPECT_DOUBLE_EQ(v, 0.5);                     // instance 0's rollspeed
  ImportOptions o;
  o.instances["vehicle_attitude"] = 1;
  const Dataset d1 = ImportFlight(files, o);
  EXPECT_DOUBLE_EQ(d1.Get("p")[10], 9.5);  // instance 1 when asked
  // A lone vtol file is not vehicle_status.
  const Dataset lone =
      ImportFlight({dir.File("my_log_vehicle_rates_setpoint_0.csv"),
                    dir.File("my_log_vehicle_attitude_0.csv"), dir.File("my_log_vtol_vehicle_status_0.csv")},
                   {});
  EXPECT_FALSE(lone.Has("nav_state"));
}

// Every topic ulog2csv wrote, one of them with a text field (transponder_report's callsign, empty or
// not): the text is left out and said in import_note; the flight imports as without that topic.
TEST(Px4Csv, ATopicWithATextFieldIsImportedWithoutIt) {
  test::TempDir dir;
  test::WriteText(dir.File("f_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0));
  test::WriteText(dir.File("f_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 500, 4000, 0.1));
  test::WriteText(dir.File("f_transponder_report_0.csv"),
                  "timestamp,icao_address,callsign,altitude\n1000000,11259375,N123AB,120.5\n"
                  "2000000,11259375,,121\n");
  const std::vector<std::string> without = {dir.File("f_vehicle_attitude_0.csv"),
                                            dir.File("f_vehicle_rates_setpoint_0.csv")};
  std::vector<std::string> all = without;
  all.push_back(dir.File("f_transponder_report_0.csv"));
  const Dataset d = ImportFlight(all, {}), base = ImportFlight(without, {});
  EXPECT_EQ(d.t(), base.t());
  EXPECT_EQ(d.Get("p"), base.Get("p"));
  ASSERT_NE(d.metadata().Find("import_note"), nullptr);
  EXPECT_EQ(*d.metadata().Find("import_note"),
            "transponder_report.callsign left out: it holds text (e.g. \"N123AB\")");
  EXPECT_EQ(base.metadata().Find("import_note"), nullptr);
}

// A topic whose last sample falls a sample short of the record's end ends the record there (no NaN
// tail left by the grid); one that stops well inside keeps its NaN stretch.
std::string ControlsCsv(double t0_us, int rows, double dt_us) {
  std::string s = "timestamp,control[0],control[1],control[2],control[3]\n";
  for (int i = 0; i < rows; ++i) s += FormatDouble(t0_us + dt_us * i) + ",0.1,0,0,0.5\n";
  return s;
}

TEST(Px4Csv, TheRecordEndsWhereAChannelEndingAtItsEndEnds) {
  test::TempDir dir;
  test::WriteText(dir.File("f_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 1000, 4000, 0, 0));
  test::WriteText(dir.File("f_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 1000, 4000, 0.1));
  const std::vector<std::string> base = {dir.File("f_vehicle_attitude_0.csv"),
                                         dir.File("f_vehicle_rates_setpoint_0.csv")};
  const Dataset whole = ImportFlight(base, {});
  for (const auto& [rows, tail_nan] : {std::pair{998, false}, std::pair{500, true}}) {
    SCOPED_TRACE(rows);
    test::WriteText(dir.File("f_actuator_controls_0_0.csv"), ControlsCsv(1e6, rows, 4000));
    std::vector<std::string> files = base;
    files.push_back(dir.File("f_actuator_controls_0_0.csv"));
    const Dataset d = ImportFlight(files, {});
    ASSERT_TRUE(d.Has("ctl_roll"));
    EXPECT_EQ(std::isnan(d.Get("ctl_roll").back()), tail_nan);
    if (tail_nan) {
      EXPECT_EQ(d.size(), whole.size());  // a sweep's channel inside a longer flight: the flight kept
    } else {
      EXPECT_LT(d.size(), whole.size());
      EXPECT_GE(d.size() + 3, whole.size());  // cut by the rows it lacked, no more
    }
    for (const Channel& c : d.channels()) EXPECT_TRUE(std::isfinite(c.values.front())) << c.name;
  }
}

TEST(Px4Csv, TZeroIsTheSourceTimeOfTheFirstSampleKeptAndAnInteger) {
  test::TempDir dir;
  // The gyro starts at 1 s, the rate setpoints at 1.25 s: t = 0 is 1.25 s of source time.
  test::WriteText(dir.File("f_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0));
  test::WriteText(dir.File("f_vehicle_rates_setpoint_0.csv"), RatesCsv(1.25e6, 400, 4000, 0.1));
  const Dataset d =
      ImportFlight({dir.File("f_vehicle_attitude_0.csv"), dir.File("f_vehicle_rates_setpoint_0.csv")}, {});
  EXPECT_EQ(*d.metadata().Find("t0_us"), "1250000");
  EXPECT_DOUBLE_EQ(d.t().front(), 0);
}

TEST(Px4Csv, AttitudeThroughPlusMinus180IsInterpolatedOnTheCircle) {
  test::TempDir dir;
  // Roll rises 170 -> 190 (= -170) degrees, 1 degree per 4 ms sample; the time base is 300 Hz,
  // so most of its instants fall between two attitude samples.
  test::WriteText(dir.File("f_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 21, 4000, 170, 1));
  test::WriteText(dir.File("f_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 21, 4000, 0.1));
  ImportOptions o;
  o.rate_hz = 300;
  const Dataset d =
      ImportFlight({dir.File("f_vehicle_attitude_0.csv"), dir.File("f_vehicle_rates_setpoint_0.csv")}, o);
  for (std::size_t k = 0; k < d.size(); ++k) {
    const double expected = 170 + (d.t()[k] * 1e6) / 4000;  // degrees, unwrapped
    double diff = d.Get("phi")[k] * 180 / std::numbers::pi - expected;
    diff -= 360 * std::round(diff / 360);
    EXPECT_NEAR(diff, 0, 0.01) << "t " << d.t()[k] << " phi " << d.Get("phi")[k];
  }
}

TEST(Px4Csv, OnChangeTopicsHoldAcrossTheirNormalGaps) {
  test::TempDir dir;
  test::WriteText(dir.File("f_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 2500, 4000, 0, 0));
  test::WriteText(dir.File("f_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 2500, 4000, 0.1));
  // vehicle_status is published on change: at 1 s, then 6 s later; nothing after.
  test::WriteText(dir.File("f_vehicle_status_0.csv"), StatusCsv({{1e6, 0}, {7e6, 10}}));
  const Dataset d =
      ImportFlight({dir.File("f_vehicle_attitude_0.csv"), dir.File("f_vehicle_rates_setpoint_0.csv"),
                    dir.File("f_vehicle_status_0.csv")},
                   {});
  const auto& nav = d.Get("nav_state");
  for (std::size_t k = 0; k < d.size(); ++k) {
    ASSERT_FALSE(std::isnan(nav[k])) << "t " << d.t()[k];
    EXPECT_EQ(nav[k], d.t()[k] < 6.0 ? 0 : 10) << "t " << d.t()[k];
  }
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// pyulog's `ulog_params -o octave` beside the topics' CSVs: the rate controllers' parameters kept as
// `px4_` header lines (what the closed-loop fit reads), the rest left out; every malformed line named.
TEST(Px4Csv, TheParameterFileBesideTheCsvsGivesTheControllersParameters) {
  test::TempDir dir;
  test::WriteText(dir.File("l_vehicle_rates_setpoint_0.csv"), RatesCsv(1e6, 500, 4000, 0.1));
  test::WriteText(dir.File("l_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0));
  test::WriteText(
      dir.File("parameters.octave"),
      "# name MC_ROLLRATE_P\n# type: scalar\n0.0500000007451\n\n# name MC_ROLL_P\n# type: scalar\n7.0\n\n"
      "# name SYS_AUTOSTART\n# type: scalar\n4009\n");
  const Dataset d = ImportFlight({dir.File("l_vehicle_rates_setpoint_0.csv"),
                                  dir.File("l_vehicle_attitude_0.csv"), dir.File("parameters.octave")},
                                 {});
  ASSERT_NE(d.metadata().Find("px4_MC_ROLLRATE_P"), nullptr);
  EXPECT_EQ(*d.metadata().Find("px4_MC_ROLLRATE_P"), "0.0500000007451");
  EXPECT_EQ(*d.metadata().Find("px4_MC_ROLL_P"), "7");
  EXPECT_EQ(d.metadata().Find("px4_SYS_AUTOSTART"), nullptr);
  const auto bad = [&](const std::string& text, const std::string& said) {
    test::WriteText(dir.File("bad.octave"), text);
    try {
      ImportFlight({dir.File("l_vehicle_rates_setpoint_0.csv"), dir.File("bad.octave")}, {});
      ADD_FAILURE() << said;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(said), std::string::npos) << e.what();
    }
  };
  bad("# name MC_ROLLRATE_P\n# type: scalar\n0.05x\n",
      "bad.octave:3: MC_ROLLRATE_P's value \"0.05x\" is not a number");
  bad("# name MC_ROLLRATE_P\n# type: matrix\n1 2\n", "bad.octave:3: MC_ROLLRATE_P (line 1) is not a scalar");
  bad("# name MC_ROLLRATE_P\n# type: scalar\n", "bad.octave: holds no parameter");
  try {
    ImportFlight({dir.File("parameters.octave")}, {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a parameter file alone"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// Issue 34: a +-inf sample is written as nan (the log format's missing value) and counted, so the log
// crossid writes is read back by crossid (its reader refuses an infinity).
TEST(Px4Csv, InfiniteSamplesAreWrittenAsMissingAndSaid) {
  test::TempDir dir;
  std::string rates = RatesCsv(1e6, 500, 4000, 0.1);
  const std::size_t at = rates.find('\n', rates.find('\n', rates.find('\n') + 1) + 1);  // the third row
  const std::size_t comma = rates.find(',', at + 1);
  rates.replace(comma + 1, rates.find(',', comma + 1) - comma - 1, "inf");
  test::WriteText(dir.File("l_vehicle_rates_setpoint_0.csv"), rates);
  test::WriteText(dir.File("l_vehicle_attitude_0.csv"), AttitudeCsv(1e6, 500, 4000, 0, 0));
  const Dataset d =
      ImportFlight({dir.File("l_vehicle_rates_setpoint_0.csv"), dir.File("l_vehicle_attitude_0.csv")}, {});
  const std::string* said = d.metadata().Find("import_nonfinite");
  ASSERT_NE(said, nullptr);
  EXPECT_NE(said->find("sp_p ("), std::string::npos) << *said;
  EXPECT_NE(said->find("written as nan (missing)"), std::string::npos) << *said;
  for (const Channel& c : d.channels())
    for (double v : c.values) EXPECT_FALSE(std::isinf(v)) << c.name;
  WriteLogFile(d, dir.File("out.log"));
  const LogReadResult back = ReadLog(dir.File("out.log"));
  EXPECT_EQ(back.data.size(), d.size());
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// A gzip bomb (100 MiB of zeros: 100 KB compressed) is refused once it inflates past 100 times its size
// and 64 MiB, naming the file, before it fills memory; it was inflated whole (1 GiB ran out of memory,
// issue 34). Text that deflates as logs do is read as before.
TEST(Gzip, ABombIsRefusedBeforeItFillsMemory) {
  test::TempDir dir;
  gzFile gz = gzopen(dir.File("bomb.csv.gz").c_str(), "wb9");
  ASSERT_NE(gz, nullptr);
  const std::string zeros(1 << 20, '\0');
  for (int k = 0; k < 100; ++k)
    ASSERT_EQ(gzwrite(gz, zeros.data(), static_cast<unsigned>(zeros.size())), static_cast<int>(zeros.size()));
  gzclose(gz);
  try {
    ReadTextMaybeGzip(dir.File("bomb.csv.gz"));
    FAIL() << "a gzip bomb was inflated";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bomb.csv.gz: decompresses to more than 64 MiB"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("gzip bomb"), std::string::npos) << e.what();
  }
  std::string text;
  for (int k = 0; k < 200000; ++k) text += std::to_string(k) + "," + std::to_string(k * 0.001) + "\n";
  gz = gzopen(dir.File("ok.csv.gz").c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  gzwrite(gz, text.data(), static_cast<unsigned>(text.size()));
  gzclose(gz);
  EXPECT_EQ(ReadTextMaybeGzip(dir.File("ok.csv.gz")), text);
}

// A CSV is parsed as it is read, a gzip one as it is inflated (it was inflated whole first): the
// table of a 3 MB gzip stream equals the plain file's, a cut stream is still refused, and a line
// longer than the 1 MiB window (a file of zeros, one endless line) is refused at line 1 at once.
TEST(Gzip, ACsvIsParsedAsItIsInflated) {
  test::TempDir dir;
  std::string text = "t,x\n";
  for (int k = 0; k < 300000; ++k) text += fmt::format("{},{}\n", k, k * 0.25);
  test::WriteText(dir.File("plain.csv"), text);
  gzFile gz = gzopen(dir.File("z.csv.gz").c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  gzwrite(gz, text.data(), static_cast<unsigned>(text.size()));
  gzclose(gz);
  const CsvTable a = ReadCsv(dir.File("plain.csv")), b = ReadCsv(dir.File("z.csv.gz"));
  ASSERT_EQ(a.columns.size(), 2u);
  ASSERT_EQ(a.columns[0].size(), 300000u);
  EXPECT_EQ(a.columns, b.columns);
  EXPECT_EQ(b.columns[1][299999], 299999 * 0.25);
  const std::string packed = test::ReadText(dir.File("z.csv.gz"));
  test::WriteText(dir.File("cut.csv.gz"), packed.substr(0, packed.size() / 2));
  try {
    ReadCsv(dir.File("cut.csv.gz"));
    FAIL() << "a cut gzip stream was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.csv.gz: the gzip stream is cut short"), std::string::npos)
        << e.what();
  }
  test::WriteText(dir.File("zeros.csv"), std::string(3 << 20, '\0'));
  try {
    ReadCsv(dir.File("zeros.csv"));
    FAIL() << "a line of 3 MiB was read";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), dir.File("zeros.csv") + ":1: a line longer than 1 MiB: not a CSV table");
  }
}

}  // namespace
}  // namespace crossid
