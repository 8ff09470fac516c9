// The fleet's library: the manifest (CSV and YAML, every malformed row), the content hashes, the
// results database (one row per key, claims, merge) and the drift charts (EWMA and CUSUM against
// hand-computed values; seeded noise gives no alarm, a drift its alarm).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "common/error.h"
#include "fleet/content_hash.h"
#include "fleet/manifest.h"
#include "fleet/results_db.h"
#include "fleet/trend.h"
#include "test_util.h"

namespace crossid::fleet {
namespace {

using test::TempDir;
using test::WriteText;

// A folder with two logs and a base file for manifests to name.
struct Fleet {
  TempDir dir;
  Fleet() {
    WriteText(dir.File("a.log"), "a");
    WriteText(dir.File("b.log"), "b");
    WriteText(dir.File("base.yaml"), "format: crossid-params/1\n");
  }
  std::string Write(const std::string& name, const std::string& text) const {
    WriteText(dir.File(name), text);
    return dir.File(name);
  }
};

std::string ErrorOf(const std::string& path) {
  try {
    ReadManifest(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Manifest, ACsvRowPerFlightWithItsJobs) {
  Fleet f;
  const auto path =
      f.Write("m.csv",
              "# a comment\n"
              "vehicle,date,log,jobs,base\n"
              "v1,2026-01-02,a.log,thrust;yaw,base.yaml\n"
              "\"v 2\",2026-01-03T10:20,b.log,\"gyro --mode hover --axis roll --range '10:40'\",base.yaml\n");
  const Manifest m = ReadManifest(path);
  ASSERT_EQ(m.jobs.size(), 3u);
  EXPECT_EQ(m.jobs[0].model, "thrust");
  EXPECT_EQ(m.jobs[1].model, "yaw");
  EXPECT_EQ(m.jobs[1].line, 3u);
  EXPECT_EQ(m.jobs[2].vehicle, "v 2");
  EXPECT_EQ(m.jobs[2].model, "gyro");
  EXPECT_EQ(m.jobs[2].options,
            (std::vector<std::string>{"--mode", "hover", "--axis", "roll", "--range", "10:40"}));
  EXPECT_EQ(m.jobs[2].Canonical(), "gyro --mode hover --axis roll --range 10:40");
  EXPECT_EQ(m.jobs[2].log, f.dir.File("b.log"));
  EXPECT_EQ(m.jobs[2].log_text, "b.log");
  EXPECT_EQ(m.jobs[2].index, 2u);
}

TEST(Manifest, AYamlListOfFlightsWithDefaults) {
  Fleet f;
  const auto path = f.Write("m.yaml",
                            "format: crossid-manifest/1\nbase: base.yaml\njobs: [thrust]\nflights:\n"
                            "  - {vehicle: v1, date: 2026-01-02, log: a.log}\n"
                            "  - vehicle: v1\n    date: 2026-01-03\n    log: b.log\n    jobs: [yaw, \"gyro "
                            "--mode cruise --axis yaw\"]\n");
  const Manifest m = ReadManifest(path);
  ASSERT_EQ(m.jobs.size(), 3u);
  EXPECT_EQ(m.jobs[0].model, "thrust");
  EXPECT_EQ(m.jobs[1].model, "yaw");
  EXPECT_EQ(m.jobs[1].line, 6u);
  EXPECT_EQ(m.jobs[2].Canonical(), "gyro --mode cruise --axis yaw");
  EXPECT_EQ(m.jobs[2].base, f.dir.File("base.yaml"));
}

TEST(Manifest, EveryBadRowIsOneLineNamingIt) {
  Fleet f;
  const std::string h = "vehicle,date,log,jobs,base\n";
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {h + "v1,2026-01-02,missing.log,thrust,base.yaml\n", "m.csv:2: the log "},
      {h + "v1,2026-01-02,a.log,thrust,nobase.yaml\n", "m.csv:2: the base vehicle file"},
      {h + "v1,2026-13-02,a.log,thrust,base.yaml\n", "m.csv:2: date \"2026-13-02\" is not ISO 8601"},
      {h + "v1,yesterday,a.log,thrust,base.yaml\n", "m.csv:2: date"},
      {h + ",2026-01-02,a.log,thrust,base.yaml\n", "m.csv:2: no vehicle"},
      {h + "v1,2026-01-02,a.log,,base.yaml\n", "m.csv:2: no jobs"},
      {h + "v1,2026-01-02,a.log,thrust;;yaw,base.yaml\n", "m.csv:2: an empty job"},
      {h + "v1,2026-01-02,a.log,thrust,base.yaml\nv1,2026-01-05,a.log,thrust,base.yaml\n",
       "m.csv:3: duplicate of line 2"},
      {h + "v1,2026-01-02,a.log,thrust\n", "m.csv:2: 4 fields, the header has 5"},
      {h + "v1,2026-01-02,a.log,\"gyro --axis 'roll,base.yaml\n", "m.csv:2: a quoted field is not closed"},
      {h + "v1,2026-01-02,a.log,gyro --axis 'roll,base.yaml\n",
       "m.csv:2: job \"gyro --axis 'roll\": a single quote"},
      {"vehicle,date,log,jbos,base\n", "m.csv:1: no manifest column \"jbos\" (did you mean jobs?)"},
      {"vehicle,date,log\n", "m.csv:1: the header has no column \"jobs\""},
      {"vehicle,date,log,jobs,base,date\n", "m.csv:1: the column \"date\" appears twice"},
      {"", "m.csv: the manifest is empty"},
      {h, "m.csv: the manifest lists no flights"},
  };
  for (const auto& c : cases) {
    const std::string e = ErrorOf(f.Write("m.csv", c.text));
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.text << " -> " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  const std::vector<Case> yaml = {
      {"flights: 3\n", "m.yaml: a YAML manifest is a map with a list \"flights\""},
      {"base: base.yaml\nflights:\n  - {vehicle: v1, date: 2026-01-02, log: a.log, jbos: [thrust]}\n",
       "m.yaml:3: no flight key \"jbos\" (did you mean jobs?)"},
      {"format: crossid-manifest/2\nflights: []\n", "m.yaml:1: format must be crossid-manifest/1"},
      {"flights:\n  - [1, 2]\n", "m.yaml:2: a flight is a map"},
      {"flights: [\n", "m.yaml:2:"},
      {"flihgts: []\n", "m.yaml: a YAML manifest is a map"},
  };
  for (const auto& c : yaml) {
    const std::string e = ErrorOf(f.Write("m.yaml", c.text));
    EXPECT_NE(e.find(c.expect), std::string::npos) << c.text << " -> " << e;
  }
}

TEST(Manifest, TheCheckerJudgesEachJob) {
  Fleet f;
  const auto path =
      f.Write("m.csv", "vehicle,date,log,jobs,base\nv1,2026-01-02,a.log,thrust;tilt --fast,base.yaml\n");
  const JobChecker check = [](const std::string& model, const std::vector<std::string>&) {
    std::string why;
    if (model != "thrust") why.append("no model \"").append(model).append("\"");
    return why;
  };
  try {
    ReadManifest(path, check);
    FAIL() << "accepted an unknown job";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), (path + ":2: job \"tilt --fast\": no model \"tilt\"").c_str());
  }
}

TEST(Manifest, IsoDatesAndWords) {
  EXPECT_TRUE(IsIsoDate("2026-01-02"));
  EXPECT_TRUE(IsIsoDate("2026-01-02T23:59"));
  EXPECT_TRUE(IsIsoDate("2026-01-02 23:59:60"));
  for (const char* bad : {"2026-1-02", "2026-00-02", "2026-01-32", "2026-01-02T24:00", "2026-01-02T10:6",
                          "2026-01-02T10:00:61", "2026/01/02", ""})
    EXPECT_FALSE(IsIsoDate(bad)) << bad;
  EXPECT_EQ(SplitWords("  a \"b c\" 'd e'f  "), (std::vector<std::string>{"a", "b c", "d ef"}));
  EXPECT_EQ(SplitWords(""), std::vector<std::string>{});
  EXPECT_EQ(SplitWords("''"), std::vector<std::string>{""});
  EXPECT_THROW(SplitWords("a \"b"), Error);
}

TEST(ContentHash, Sha256OfKnownVectors) {
  // FIPS 180-2's examples.
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  TempDir d;
  std::string big(3 << 20, 'x');  // over several 1 MiB reads
  WriteText(d.File("big"), big);
  EXPECT_EQ(Sha256FileHex(d.File("big")), Sha256Hex(big));
  EXPECT_THROW(Sha256FileHex(d.File("none")), Error);
}

JobRecord Record(const std::string& key, const std::string& status, double value) {
  JobRecord r;
  r.key = key;
  r.vehicle = "v1";
  r.date = "2026-01-02";
  r.log = "a.log";
  r.job = "thrust";
  r.status = status;
  r.usable = status == "ok";
  r.fit = 70.5;
  r.parameters = {{"K_f", value, 0.01, 0.02}, {"tau_f", 0.1, std::nan(""), 0.003}};
  return r;
}

TEST(ResultsDb, AJobIsStoredOnceAndReadBackWhole) {
  TempDir d;
  ResultsDb db(d.File("r.sqlite"));
  EXPECT_TRUE(db.Store(Record("k1", "ok", 3.8)));
  EXPECT_FALSE(db.Store(Record("k1", "ok", 9.9)));  // another worker's copy: not stored twice
  EXPECT_TRUE(db.Store(Record("k2", "failed", 1)));
  const auto jobs = db.Jobs(true);
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].key, "k1");
  ASSERT_EQ(jobs[0].parameters.size(), 2u);
  EXPECT_EQ(jobs[0].parameters[0].value, 3.8);
  EXPECT_EQ(jobs[0].parameters[0].std_corrected, 0.02);
  EXPECT_TRUE(std::isnan(jobs[0].parameters[1].std));  // NaN travels as NULL
  EXPECT_EQ(jobs[0].fit, 70.5);
  const auto st = db.Statuses();
  EXPECT_EQ(st.at("k2"), "failed");
  EXPECT_EQ(db.Forget({"k1", "k2"}, "failed"), 1u);
  EXPECT_EQ(db.Statuses().size(), 1u);
  EXPECT_EQ(db.Meta("schema"), kResultsSchema);
  // Opened to read (trend, a merge's inputs): the jobs are there, and nothing is written.
  db.Checkpoint();
  const std::string before = test::ReadText(d.File("r.sqlite"));
  {
    ResultsDb reader(d.File("r.sqlite"), ResultsDb::Access::kReadOnly);
    EXPECT_EQ(reader.Jobs().size(), 1u);
    EXPECT_THROW(reader.Store(Record("k9", "ok", 1)), Error);
  }
  EXPECT_EQ(test::ReadText(d.File("r.sqlite")), before);
  // A copy of the database with no writer (no -wal beside it), read, and a damaged copy refused: no
  // -wal or -shm file is made beside either (they were: the campaign found them; issue 34). The name
  // holds characters a file: URI escapes.
  const std::string copy = d.File("a copy?#%.sqlite"), cut = d.File("cut.sqlite");
  WriteText(copy, before);
  WriteText(cut, before.substr(0, before.size() / 2));
  {
    ResultsDb reader(copy, ResultsDb::Access::kReadOnly);
    EXPECT_EQ(reader.Jobs().size(), 1u);
  }
  EXPECT_THROW(
      {
        ResultsDb broken(cut, ResultsDb::Access::kReadOnly);
        broken.Jobs();
      },
      Error);
  for (const std::string& f : {copy, cut})
    for (const char* side : {"-wal", "-shm", "-journal"})
      EXPECT_FALSE(std::filesystem::exists(f + side)) << f << side;
}

TEST(ResultsDb, ClaimsKeepTwoWorkersOffOneJob) {
  TempDir d;
  ResultsDb a(d.File("r.sqlite")), b(d.File("r.sqlite"));
  const long me = static_cast<long>(::getpid());
  EXPECT_TRUE(a.Claim("f1", "hostA", 1, 3600));
  EXPECT_FALSE(b.Claim("f1", "hostB", 2, 3600));  // another host's claim, fresh
  EXPECT_TRUE(b.Claim("f1", "hostB", 2, 0));      // stale
  // On one host a claim lives as long as its process: this process is alive, pid 2^22+ is not.
  EXPECT_TRUE(a.Claim("f2", "here", me, 3600));
  EXPECT_FALSE(b.Claim("f2", "here", me + 1, 3600));
  EXPECT_TRUE(a.Claim("f3", "here", 4'999'999, 3600));
  EXPECT_TRUE(b.Claim("f3", "here", me, 3600));
  a.Store(Record("f4", "ok", 1));
  EXPECT_FALSE(b.Claim("f4", "here", me, 3600));  // stored: nothing to claim
}

TEST(ResultsDb, MergeAddsWhatIsMissingAndCountsTheRest) {
  TempDir d;
  {
    ResultsDb a(d.File("a.sqlite"));
    a.Store(Record("k1", "ok", 1));
    a.Store(Record("k2", "ok", 2));
    ResultsDb b(d.File("b.sqlite"));
    b.Store(Record("k2", "ok", 2));
    auto other = Record("k3", "ok", 3);
    other.fit = 10;
    b.Store(other);
  }
  ResultsDb m(d.File("m.sqlite"));
  auto c = m.MergeFrom(d.File("a.sqlite"));
  EXPECT_EQ(c.added, 2u);
  c = m.MergeFrom(d.File("b.sqlite"));
  EXPECT_EQ(c.added, 1u);
  EXPECT_EQ(c.present, 1u);
  EXPECT_EQ(c.differing, 0u);
  const auto jobs = m.Jobs();
  ASSERT_EQ(jobs.size(), 3u);
  EXPECT_EQ(jobs[2].parameters.size(), 2u);
  EXPECT_EQ(jobs[2].fit, 10);
}

TEST(ResultsDb, AFileThatIsNotOneIsRefusedUntouched) {
  TempDir d;
  WriteText(d.File("text.sqlite"), std::string(4096, 'x'));
  try {
    ResultsDb db(d.File("text.sqlite"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("text.sqlite: not an SQLite database"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(test::ReadText(d.File("text.sqlite")), std::string(4096, 'x'));
  {  // an SQLite database of something else
    ResultsDb db(d.File("ok.sqlite"));
  }
  EXPECT_THROW(ResultsDb(d.File("missing.sqlite"), ResultsDb::Access::kReadOnly), Error);
}

TEST(Trend, TheChartsMatchTheirEquationsByHand) {
  std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>> s;
  // Baseline 2 (mean 1.0), sigma 0.1 (the estimates' own; fewer flights than the scatter needs).
  s[{"v", "p"}] = {
      {"d1", "a", 0.9, 0.1}, {"d2", "b", 1.1, 0.1}, {"d3", "c", 1.5, 0.1}, {"d4", "d", 1.5, 0.1}};
  TrendOptions o;
  o.baseline = 2;
  o.ewma_lambda = 0.5;
  o.ewma_limit = 3;
  o.cusum_k = 0.5;
  o.cusum_h = 4;
  o.min_flights = 8;  // too few: charted, no alarm
  const auto few = AnalyseTrends(s, o);
  EXPECT_TRUE(few[0].too_few);
  EXPECT_FALSE(few[0].alarm.has_value());
  o.min_flights = 4;
  const auto t = AnalyseTrends(s, o);
  ASSERT_EQ(t.size(), 1u);
  const auto& r = t[0];
  EXPECT_DOUBLE_EQ(r.level, 1.0);
  EXPECT_DOUBLE_EQ(r.sigma, 0.1);
  // z1 = 0.5 0.9 + 0.5 1.0 = 0.95, z2 = 1.025, z3 = 1.2625, z4 = 1.38125.
  EXPECT_NEAR(r.ewma[0], 0.95, 1e-12);
  EXPECT_NEAR(r.ewma[2], 1.2625, 1e-12);
  EXPECT_NEAR(r.ewma[3], 1.38125, 1e-12);
  // Its half-width: L sigma sqrt(lambda / (2 - lambda) (1 - (1 - lambda)^2k) + 1 / baseline).
  EXPECT_NEAR(r.ewma_limit[0], 3 * 0.1 * std::sqrt(1.0 / 3 * (1 - 0.25) + 0.5), 1e-12);
  EXPECT_NEAR(r.ewma_limit[2], 3 * 0.1 * std::sqrt(1.0 / 3 * (1 - std::pow(0.5, 6)) + 0.5), 1e-12);
  // CUSUM on (x - level) / (sigma sqrt(1 + 1/baseline)) = -0.8165, 0.8165, 4.0825, 4.0825.
  const double u = 0.1 * std::sqrt(1.5);
  EXPECT_NEAR(r.cusum_up[1], 0.1 / u - 0.5, 1e-12);
  EXPECT_NEAR(r.cusum_up[2], 0.1 / u - 0.5 + 0.5 / u - 0.5, 1e-12);
  // The EWMA crosses at flight 4 (0.38125 > 0.3 sqrt(0.8320)= 0.2737; at flight 3, 0.2625 < 0.2736);
  // the CUSUM reaches 3.90 at flight 3 and 7.48 at flight 4: both at flight 4, the run from flight 2.
  ASSERT_TRUE(r.alarm.has_value());
  EXPECT_EQ(*r.alarm, 3u);
  EXPECT_EQ(r.alarm_by, "ewma+cusum");
  EXPECT_EQ(r.change_from, 1u);
}

// 57 stationary series of 50 flights (the fleet test's stable series) raise no alarm at the default
// limits; a drift of 0.25 sigma a flight is caught within 12 flights of its 3 sigma point.
TEST(Trend, SeededNoiseGivesNoAlarmAndADriftItsAlarm) {
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> g(0.0, 1.0);
  std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>> s;
  for (int v = 0; v < 57; ++v)
    for (int k = 0; k < 50; ++k) {
      std::string name = "v";
      name += std::to_string(100 + v);
      s[{name, "p"}].push_back({"", "", 3.8 + 0.05 * g(rng), 0.02});
    }
  for (int k = 0; k < 50; ++k)
    s[{"drift", "p"}].push_back({"", "", 3.8 * (1 - 0.0033 * k) + 0.05 * g(rng), 0.02});
  const auto t = AnalyseTrends(s);
  int alarms = 0;
  for (const auto& r : t) {
    if (r.vehicle != "drift") alarms += r.alarm ? 1 : 0;
    if (r.vehicle == "drift") {
      ASSERT_TRUE(r.alarm.has_value());
      // 3 sigma = 0.15 = 3.8 * 0.0033 k at k = 12.
      EXPECT_LE(*r.alarm, 12u + 12u);
      EXPECT_GE(*r.alarm, 4u);
      EXPECT_LT(r.shift_sigma, -3);
    }
  }
  EXPECT_EQ(alarms, 0);
}

}  // namespace
}  // namespace crossid::fleet
