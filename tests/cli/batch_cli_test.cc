// crossid batch and crossid trend (issue 32) on the bundled campaign: a batch's results equal the
// CLI's own identify, a flight's jobs read the earlier ones' results, a second run runs nothing, a
// failed job is stored with its one-line error, bad manifests are refused naming the row with the
// database untouched, the Slurm script, the merge, and trend's JSON.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_util.h"

namespace crossid::test {
namespace {

// A manifest of two flights of the bundled campaign's vehicle: the throttle and rudder sweeps of
// each, thrust then yaw, and a third flight whose log has no motor inputs (its thrust fails).
struct Campaign {
  TempDir dir;
  std::string manifest = dir.File("fleet.csv"), db = dir.File("fleet.sqlite");
  Campaign() {
    namespace fs = std::filesystem;
    for (const char* f : {"throttle_est", "rudder_est", "throttle_val", "rudder_val", "sample"})
      fs::copy_file(kData + "/flights/" + f + ".log", dir.File(std::string(f) + ".log"));
    fs::copy_file(kData + "/vehicles/thesis.yaml", dir.File("base.yaml"));
    WriteText(manifest,
              "vehicle,date,log,jobs,base\n"
              "quad,2026-03-01,throttle_est.log,thrust,base.yaml\n"
              "quad,2026-03-01,rudder_est.log,yaw,base.yaml\n"
              "quad,2026-03-02,throttle_val.log,thrust,base.yaml\n"
              "quad,2026-03-02,rudder_val.log,yaw,base.yaml\n"
              "quad,2026-03-03,sample.log,thrust,base.yaml\n");
  }
};

nlohmann::json Json(const CmdResult& r) { return nlohmann::json::parse(r.out); }

TEST(CliBatch, ResultsEqualTheCliAndAFlightsJobsReadEachOthers) {
  Campaign c;
  const CmdResult r = Crossid("batch " + c.manifest + " --db " + c.db + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto s = Json(r);
  EXPECT_EQ(s["schema"], "crossid.batch/1");
  EXPECT_EQ(s["jobs"], 5);
  EXPECT_EQ(s["flights"], 3);
  EXPECT_EQ(s["ok"], 4);
  EXPECT_EQ(s["failed"], 1);
  // The CLI itself, as the batch runs a flight: thrust into a copy of the base file, yaw reading it.
  TempDir w;
  std::filesystem::copy_file(c.dir.File("base.yaml"), w.File("v.yaml"));
  const auto thrust = Json(
      Crossid("identify thrust " + c.dir.File("throttle_est.log") + " -p " + w.File("v.yaml") + " --json"));
  const auto yaw =
      Json(Crossid("identify yaw " + c.dir.File("rudder_est.log") + " -p " + w.File("v.yaml") + " --json"));
  const auto yaw_alone = Json(Crossid("identify yaw " + c.dir.File("rudder_est.log") + " -p " +
                                      c.dir.File("base.yaml") + " --json --dry-run"));
  const CmdResult t = Crossid("trend " + c.db + " --json");
  ASSERT_EQ(t.status, 0) << t.err;
  const auto tr = Json(t);
  EXPECT_EQ(tr["schema"], "crossid.trend/1");
  std::map<std::string, nlohmann::json> by;
  for (const auto& x : tr["trends"]) by[x["parameter"].get<std::string>()] = x;
  ASSERT_EQ(by.size(), 3u);
  EXPECT_EQ(by["rotor.K_f"]["series"][0]["value"].get<double>(),
            thrust["parameters"]["K_f"]["value"].get<double>());
  EXPECT_EQ(by["rotor.tau_f"]["series"][0]["value"].get<double>(),
            thrust["parameters"]["tau_f"]["value"].get<double>());
  EXPECT_EQ(by["rotor.K_f"]["series"][0]["std"].get<double>(),
            thrust["parameters"]["K_f"]["std_corrected"].get<double>());
  EXPECT_EQ(by["rotor.d"]["series"][0]["value"].get<double>(), yaw["parameters"]["d"]["value"].get<double>());
  // (the yaw job read this flight's tau_f, not the base file's: another d to the last digit)
  EXPECT_NE(yaw["parameters"]["d"]["value"].get<double>(),
            yaw_alone["parameters"]["d"]["value"].get<double>());
  EXPECT_EQ(by["rotor.K_f"]["flights"], 2);
  EXPECT_EQ(by["rotor.K_f"]["alarm"], false);
  EXPECT_TRUE(by["rotor.K_f"]["alarm_detail"].is_null());
  EXPECT_EQ(by["rotor.K_f"]["too_few_flights"], true);
  // The failed job: its one-line error, listed by trend --failed.
  const CmdResult f = Crossid("trend " + c.db + " --failed");
  EXPECT_NE(f.out.find("sample.log [thrust] failed: crossid identify thrust: sample.log:"), std::string::npos)
      << f.out;
  // --independent: each job on the base file alone, keyed apart; the yaw job is then the CLI's --dry-run.
  const auto ind = Json(Crossid("batch " + c.manifest + " --db " + c.db + " --independent --json"));
  EXPECT_EQ(ind["to_run"], 5);
  // The newest result of a (vehicle, log, job) is the series' point: the independent yaw's d now.
  const auto tr2 = Json(Crossid("trend " + c.db + " --json --parameter d"));
  ASSERT_EQ(tr2["trends"].size(), 1u);
  EXPECT_EQ(tr2["trends"][0]["flights"], 2);
  EXPECT_EQ(tr2["trends"][0]["series"][0]["value"].get<double>(),
            yaw_alone["parameters"]["d"]["value"].get<double>());
}

TEST(CliBatch, ASecondRunRunsNothingAndRetryFailedReruns) {
  Campaign c;
  ASSERT_EQ(Crossid("batch " + c.manifest + " --db " + c.db).status, 0);
  auto s = Json(Crossid("batch " + c.manifest + " --db " + c.db + " --json"));
  EXPECT_EQ(s["already_stored"], 5);
  EXPECT_EQ(s["to_run"], 0);
  s = Json(Crossid("batch " + c.manifest + " --db " + c.db + " --json --retry-failed"));
  EXPECT_EQ(s["retried"], 1);
  EXPECT_EQ(s["to_run"], 1);
  EXPECT_EQ(s["failed"], 1);
  // A changed log is another job; its old result stays. (The same content as another flight's would be
  // that flight's job: a job is known by what it ran on.)
  const std::string val = ReadText(kData + "/flights/throttle_val.log");
  std::size_t cut = 0;
  for (int k = 0; k < 5000; ++k) cut = val.find('\n', cut) + 1;
  WriteText(c.dir.File("sample.log"), val.substr(0, cut));
  s = Json(Crossid("batch " + c.manifest + " --db " + c.db + " --json"));
  EXPECT_EQ(s["to_run"], 1);
  EXPECT_EQ(s["ok"], 1);
  // --max-jobs stops inside a flight; the next run replays its stored job into the copy, stores the rest.
  Campaign d;
  s = Json(Crossid("batch " + d.manifest + " --db " + d.db + " --json --max-jobs 1"));
  EXPECT_EQ(s["ok"], 1);
  s = Json(Crossid("batch " + d.manifest + " --db " + d.db + " --json"));
  EXPECT_EQ(s["replayed"], 1);
  EXPECT_EQ(s["to_run"], 4);
  const auto a = Json(Crossid("trend " + c.db + " --json --parameter d")),
             b = Json(Crossid("trend " + d.db + " --json --parameter d"));
  EXPECT_EQ(a["trends"][0]["series"][0]["value"], b["trends"][0]["series"][0]["value"]);
}

TEST(CliBatch, BadManifestsAreRefusedNamingTheRowAndNothingStoredIsLost) {
  Campaign c;
  ASSERT_EQ(Crossid("batch " + c.manifest + " --db " + c.db).status, 0);
  const std::string before = ReadText(c.db);
  const std::string h = "vehicle,date,log,jobs,base\n";
  struct Case {
    std::string rows, expect;
  };
  const std::vector<Case> cases = {
      {"quad,2026-03-01,missing.log,thrust,base.yaml\n", "bad.csv:2: the log "},
      {"quad,2026-03-01,rudder_est.log,tilt,base.yaml\n",
       "bad.csv:2: job \"tilt\": crossid identify has no model \"tilt\""},
      {"quad,2026-03-01,rudder_est.log,yaw --rnage 1:2,base.yaml\n", "(did you mean --range?)"},
      {"quad,2026-03-01,rudder_est.log,yaw -p x.yaml,base.yaml\n", "-p is the batch's own"},
      {"quad,2026-03-01,rudder_est.log,yaw,base.yaml\nquad,2026-03-04,rudder_est.log,yaw,base.yaml\n",
       "bad.csv:3: duplicate of line 2"},
  };
  for (const auto& k : cases) {
    WriteText(c.dir.File("bad.csv"), h + k.rows);
    const CmdResult r = Crossid("batch " + c.dir.File("bad.csv") + " --db " + c.db);
    EXPECT_EQ(r.status, 1) << k.rows;
    EXPECT_NE(r.err.find(k.expect), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_EQ(ReadText(c.db), before);
  EXPECT_EQ(Crossid("batch " + c.manifest + " --shard 2/2").status, 2);
  EXPECT_EQ(Crossid("batch " + c.manifest + " --shard x").status, 2);
  EXPECT_EQ(Crossid("batch merge " + c.db).status, 2);  // no -o
  WriteText(c.dir.File("notdb.sqlite"), "hello");
  const CmdResult m = Crossid("batch merge -o " + c.dir.File("m.sqlite") + " " + c.dir.File("notdb.sqlite"));
  EXPECT_EQ(m.status, 1);
  EXPECT_NE(m.err.find("notdb.sqlite: not an SQLite database"), std::string::npos) << m.err;
  EXPECT_FALSE(std::filesystem::exists(c.dir.File("m.sqlite")));
  const CmdResult t = Crossid("trend " + c.db + " --vehicle qaud");
  EXPECT_EQ(t.status, 1);
  EXPECT_NE(t.err.find("no vehicle qaud (did you mean quad?)"), std::string::npos) << t.err;
}

TEST(CliBatch, ShardsMergeIntoTheSerialRunAndSlurmGetsItsScript) {
  Campaign c;
  ASSERT_EQ(Crossid("batch " + c.manifest + " --db " + c.db).status, 0);
  for (int i = 0; i < 2; ++i)
    ASSERT_EQ(Crossid("batch " + c.manifest + " --shard " + std::to_string(i) + "/2 --db " +
                      c.dir.File("s" + std::to_string(i) + ".sqlite"))
                  .status,
              0);
  const CmdResult m = Crossid("batch merge -o " + c.dir.File("m.sqlite") + " " + c.dir.File("s0.sqlite") +
                              " " + c.dir.File("s1.sqlite") + " --json");
  ASSERT_EQ(m.status, 0) << m.err;
  EXPECT_EQ(Json(m)["added"], 5);
  EXPECT_EQ(Json(Crossid("trend " + c.db + " --json"))["trends"],
            Json(Crossid("trend " + c.dir.File("m.sqlite") + " --json"))["trends"]);
  const CmdResult s =
      Crossid("batch " + c.manifest + " --emit-slurm --shards 4 --shard-dir " + c.dir.File("shards"));
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_NE(s.out.find("#SBATCH --array=0-3\n"), std::string::npos) << s.out;
  EXPECT_NE(s.out.find("--shard \"${SLURM_ARRAY_TASK_ID}/4\""), std::string::npos) << s.out;
  EXPECT_NE(s.out.find("batch merge -o "), std::string::npos) << s.out;
}

}  // namespace
}  // namespace crossid::test
