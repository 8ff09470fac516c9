// Hostile and odd inputs through the whole program: every number in an option or a file is
// bounded before it sizes anything, every failure is one line naming the file with exit 1 (2
// for usage), and no run loses or corrupts a file it writes.
#include <dirent.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../unit/test_util.h"
#include "cli_util.h"

namespace {

using crossid::test::CmdResult;
using crossid::test::Crossid;
using crossid::test::kData;
using crossid::test::ReadText;
using crossid::test::TempDir;
using crossid::test::WriteText;

const std::string kSample = kData + "/flights/sample.log";
const std::string kVehicle = kData + "/vehicles/thesis.yaml";

// One line on stderr, starting with "crossid CMD: ".
void ExpectOneLine(const CmdResult& r, const std::string& fragment) {
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
}

std::vector<std::string> Entries(const std::string& dir) {
  std::vector<std::string> out;
  DIR* d = ::opendir(dir.c_str());
  while (const dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    if (n != "." && n != "..") out.push_back(n);
  }
  ::closedir(d);
  return out;
}

// The text of `src` with its first `from` replaced by `to`; `from` must be there (a data file
// that changed under the test is its failure, not a silent no-op).
std::string Edited(const std::string& src, const std::string& from, const std::string& to) {
  std::string text = ReadText(src);
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << src << " no longer holds " << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// The word after `before` in `text` (up to a space, ')' or the end), or "" when `before` is absent.
std::string WordAfter(const std::string& text, const std::string& before) {
  const auto at = text.find(before);
  if (at == std::string::npos) return "";
  const auto a = at + before.size();
  return text.substr(a, text.find_first_of(" )\n", a) - a);
}

bool AnyTempFile(const std::string& dir) {
  for (const auto& n : Entries(dir)) {
    if (n.find(".tmp.") != std::string::npos) return true;
  }
  return false;
}

TEST(Reliability, OptionsThatSizeBuffersAreBoundedUpFront) {
  TempDir dir;
  const std::string v = dir.File("v.yaml"), o = dir.File("o.log");
  WriteText(v, ReadText(kVehicle));
  struct Case {
    std::string args, fragment;
  };
  const std::vector<Case> usage = {
      {"info " + kSample + " --spectrum u --nperseg 0", "--nperseg must be 8"},
      {"info " + kSample + " --spectrum u --nperseg 1", "--nperseg must be 8"},
      {"info " + kSample + " --spectrum u --nperseg -1", "--nperseg must be a whole number >= 0"},
      {"chirp --f0 0.1 --f1 1 --duration 1e7 --amplitude 1 -o " + o, "above the limit of 50 M samples"},
      {"chirp --f0 0.1 --f1 1 --duration 10 --amplitude 1 --repeat 100000 --gap 10 -o " + o,
       "above the limit"},
      {"chirp --f0 0.1 --f1 1 --duration 1e308 --amplitude 1 -o " + o, "above the limit"},
      {"simulate -p " + v + " --scenario trim-hover -o " + o + " --duration 1e7", "above the 2 M samples"},
      {"simulate -p " + v + " --scenario trim-hover -o " + o + " --rate 1e6", "--rate must lie in 1 .. 2000"},
      {"simulate -p " + v + " --scenario trim-hover -o " + o + " --duration inf",
       "--duration must be a finite"},
      {"simulate -p " + v + " --scenario trim-hover -o " + o + " --gains bogus",
       "--gains must be tuned or thesis"},
      {"import " + kSample + " -o " + o + " --rate 1e9", "--rate must lie in"},
      {"import " + kSample + " -o " + o + " --rate 0", "--rate must lie in"},
      {"identify trim " + kSample + " --range 1:5 -p " + v + " --max-rate nan",
       "--max-rate must be a finite"},
      {"preprocess " + kSample + " -o " + o + " --lowpass 0", "--lowpass must be a positive"},
      {"preprocess " + kSample + " -o " + o + " --resample -5", "--resample must be a positive"},
      {"record --port /dev/null -o " + o + " --duration -1", "--duration must lie in"},
      {"record --port /dev/null -o " + o + " --duration nan", "--duration must be a finite"},
      {"replay " + kSample + " --port /dev/null --duration -1", "--duration must lie in"},
      {"replay " + kSample + " --port /dev/null --rate 1e-9 --duration 0.3",
       "--rate must lie in 0.1 .. 10000"},
  };
  for (const auto& c : usage) {
    const auto t0 = std::chrono::steady_clock::now();
    const CmdResult r = Crossid(c.args);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.err;
    ExpectOneLine(r, c.fragment);
    EXPECT_LT(secs, 5.0) << c.args;
  }
  EXPECT_EQ(::access(o.c_str(), F_OK), -1);  // nothing was written by any of them
  // A grid sized by the data, not by an option alone: exit 1, naming the log and the number.
  const CmdResult r = Crossid("preprocess " + kSample + " -o " + o + " --resample 1e6");
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, kSample + ": cannot resample: 20 s at 1e+06 Hz is 2e+07 samples of 25 channels");
}

TEST(Reliability, BetaflightCsvWithoutATimeBaseIsRefusedNotResampledForever) {
  TempDir dir;
  const std::string head =
      "loopIteration,time (us),gyroADC[0],gyroADC[1],gyroADC[2],setpoint[0],setpoint[1],setpoint[2]\n";
  WriteText(dir.File("one.csv"), head + "0,1000,1,2,3,1,2,3\n");
  CmdResult r = Crossid("import " + dir.File("one.csv") + " -o " + dir.File("o.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("one.csv") + ": 1 data row: at least two are needed");
  WriteText(dir.File("same.csv"), head + "0,1000,1,2,3,1,2,3\n1,1000,1,2,3,1,2,3\n2,1000,1,2,3,1,2,3\n");
  r = Crossid("import " + dir.File("same.csv") + " -o " + dir.File("o.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("same.csv") + ": its time stamps do not advance");
  std::string gap = head;
  for (int i = 0; i < 10; ++i) gap += std::to_string(i) + "," + std::to_string(1000 * i) + ",1,2,3,1,2,3\n";
  gap += "10,10000001000,1,2,3,1,2,3\n";  // a 10^10 us gap after 10 rows at 1 kHz
  WriteText(dir.File("gap.csv"), gap);
  r = Crossid("import " + dir.File("gap.csv") + " -o " + dir.File("o.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, "above the limit");
  EXPECT_EQ(::access(dir.File("o.log").c_str(), F_OK), -1);
}

TEST(Reliability, DevicesFifosAndHugeFilesAreRefusedBeforeTheyAreRead) {
  TempDir dir;
  const std::string fifo = dir.File("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  for (const std::string& in : {std::string("/dev/zero"), std::string("/dev/urandom"), fifo}) {
    for (const std::string& cmd : {"info " + in, "ulog " + in, "import " + in + " -o " + dir.File("o.log"),
                                   "simulate -p " + in + " --scenario trim-hover -o " + dir.File("o.log"),
                                   "inertia " + in + " -p " + dir.File("v.yaml")}) {
      const CmdResult r = Crossid(cmd);
      EXPECT_EQ(r.status, 1) << cmd << "\n" << r.err;
      ExpectOneLine(r, in + ": is ");
    }
  }
  // A 20 MB vehicle file (one long line) is refused by its size, not parsed for 40 s.
  WriteText(dir.File("big.yaml"), "format: crossid-params/1\nnote: " + std::string(20 << 20, 'x') + "\n");
  CmdResult r =
      Crossid("simulate -p " + dir.File("big.yaml") + " --scenario trim-hover -o " + dir.File("o.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("big.yaml") + ": is 20971552 bytes, more than the 16777216");
  // A large file of zeros: the ULog reader reads its magic, the log reader its first bytes.
  {
    const int fd = ::open(dir.File("zeros.bin").c_str(), O_WRONLY | O_CREAT, 0644);
    ASSERT_EQ(::ftruncate(fd, 200 << 20), 0);
    ::close(fd);
  }
  const auto t0 = std::chrono::steady_clock::now();
  r = Crossid("ulog " + dir.File("zeros.bin"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, "not a ULog file (bad magic at byte 0)");
  r = Crossid("info " + dir.File("zeros.bin"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("zeros.bin") + ":1: binary data (NUL bytes)");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(Reliability, ConcurrentWritersOfOneVehicleFileLoseNothing) {
  TempDir dir;
  const std::string v = dir.File("v.yaml");
  WriteText(v, "format: crossid-params/1\nvehicle: {mass: 1.37, arm_length: 0.325}\n");
  std::vector<std::string> cmds;
  for (const char* m : {"hover", "cruise"}) {
    for (const char* a : {"roll", "pitch", "yaw"}) {
      cmds.push_back(std::string("identify gyro --mode ") + m + " --axis " + a + " " + kData + "/flights/" +
                     m + "_" + a + "_est.log -p " + v);
    }
  }
  cmds.push_back("identify trim " + kData + "/flights/trim_hover.log --range 5:25 -p " + v);
  cmds.push_back("inertia " + kData + "/ground/rig.yaml -p " + v);
  for (int round = 0; round < 3; ++round) {
    std::vector<std::thread> threads;
    std::vector<int> status(cmds.size(), -2);
    for (std::size_t i = 0; i < cmds.size(); ++i) {
      threads.emplace_back([&, i] { status[i] = Crossid(cmds[i]).status; });
    }
    for (auto& t : threads) t.join();
    for (std::size_t i = 0; i < cmds.size(); ++i) EXPECT_EQ(status[i], 0) << cmds[i];
    const std::string text = ReadText(v);
    for (const char* key :
         {"roll:", "pitch:", "yaw_rate:", "roll_rate:", "pitch_rate:", "trim:", "inertia:", "mass: 1.37"}) {
      EXPECT_NE(text.find(key), std::string::npos) << "round " << round << ": " << key << " lost\n" << text;
    }
    EXPECT_NE(text.find("cruise:"), std::string::npos);
    EXPECT_NE(text.find("hover:"), std::string::npos);
    // Every writer's section is complete: the file loads and checks whole for one more merge.
    EXPECT_EQ(Crossid("cg " + kData + "/ground/photos.yaml -p " + v).status, 0);
  }
}

TEST(Reliability, WritesFollowSymlinksKeepModesAndRefuseWhatIsNotARegularFile) {
  TempDir dir;
  const std::string real = dir.File("real.yaml"), link = dir.File("link.yaml");
  WriteText(real, ReadText(kVehicle));
  ::chmod(real.c_str(), 0640);
  ASSERT_EQ(::symlink("real.yaml", link.c_str()), 0);
  CmdResult r = Crossid("cg " + kData + "/ground/photos.yaml -p " + link);
  ASSERT_EQ(r.status, 0) << r.err;
  struct stat st {};
  ASSERT_EQ(::lstat(link.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode));                          // still a link
  EXPECT_NE(ReadText(real).find("cg:"), std::string::npos);  // the real file took the update
  ASSERT_EQ(::stat(real.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640u);
  // A FIFO, a device and a read-only file are refused, and left as they were.
  const std::string fifo = dir.File("fifo.log");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  r = Crossid("preprocess " + kSample + " -o " + fifo);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, fifo + ": is a FIFO: refusing to replace it");
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  r = Crossid("preprocess " + kSample + " -o /dev/full");
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, "/dev/full: is a character device");
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  const std::string ro = dir.File("ro.yaml");
  WriteText(ro, ReadText(kVehicle));
  ::chmod(ro.c_str(), 0444);
  r = Crossid("cg " + kData + "/ground/photos.yaml -p " + ro);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, ro + ": is read-only (mode 0444)");
  EXPECT_EQ(ReadText(ro), ReadText(kVehicle));
  r = Crossid("preprocess " + kSample + " -o " + dir.File("no/such/dir/o.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("no/such/dir/o.log") + ": cannot create a temporary file");
  EXPECT_FALSE(AnyTempFile(dir.path()));
}

TEST(Reliability, ASignalMidWriteLeavesNoTemporaryFileAndStaleOnesAreSwept) {
  TempDir dir;
  const std::string out = dir.File("long.log");
  bool caught = false;
  // A 4 M-sample profile takes a second or more to write: SIGINT / SIGTERM land inside it.
  for (int sig : {SIGTERM, SIGINT}) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      const int devnull = ::open("/dev/null", O_WRONLY);
      ::dup2(devnull, 1);
      ::dup2(devnull, 2);
      ::execl(CROSSID_EXE, CROSSID_EXE, "chirp", "--f0", "0.1", "--f1", "5", "--duration", "4000",
              "--amplitude", "1", "--rate", "1000", "-o", out.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    // Wait until the temporary file exists, then interrupt.
    for (int i = 0; i < 400 && !AnyTempFile(dir.path()); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ::kill(pid, sig);
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) {
      caught = true;
      EXPECT_EQ(WTERMSIG(status), sig);
      EXPECT_FALSE(AnyTempFile(dir.path())) << "signal " << sig;
      if (::access(out.c_str(), F_OK) == 0) {
        // The signal landed after the rename, as the process was leaving: the output is then
        // whole (its last line the profile's last sample), never half written.
        std::ifstream f(out, std::ios::binary | std::ios::ate);
        const auto size = static_cast<long>(f.tellg());
        std::string tail(64, '\0');
        f.seekg(std::max(0L, size - 64));
        f.read(tail.data(), 64);
        EXPECT_EQ(tail.back(), '\n') << "signal " << sig;
        EXPECT_NE(tail.substr(0, tail.size() - 1).rfind("\n4000"), std::string::npos)
            << "signal " << sig << ": " << tail;
        ::unlink(out.c_str());
      }
    }
  }
  EXPECT_TRUE(caught) << "the write finished before the signal: make the profile longer";
  // A temporary file whose process is gone is swept by the next write to the same file; one
  // of a live process (this test's) is left alone.
  const std::string dead = dir.File(".o.log.tmp.4194303.AbCdEf");
  const std::string live = dir.File(".o.log.tmp." + std::to_string(::getpid()) + ".AbCdEf");
  WriteText(dead, "stale");
  WriteText(live, "busy");
  ASSERT_EQ(Crossid("preprocess " + kSample + " -o " + dir.File("o.log")).status, 0);
  EXPECT_EQ(::access(dead.c_str(), F_OK), -1);
  EXPECT_EQ(::access(live.c_str(), F_OK), 0);
}

TEST(Reliability, NothingNonFiniteReachesOrLeavesAVehicleFile) {
  TempDir dir;
  const std::string v = dir.File("v.yaml");
  WriteText(v, ReadText(kVehicle));
  // cg with scale 1e308: the photo file is at fault, the vehicle file is untouched.
  WriteText(dir.File("ph.yaml"), Edited(kData + "/ground/photos.yaml", "scale: 0.0005", "scale: 1e308"));
  CmdResult r = Crossid("cg " + dir.File("ph.yaml") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("ph.yaml") + ": the CG's x is not a finite number");
  EXPECT_EQ(ReadText(v), ReadText(kVehicle));
  // A rig period of 1e200 is the rig file's fault.
  WriteText(dir.File("rig.yaml"), Edited(kData + "/ground/rig.yaml", "[2.455, 2.434, 2.442]", "[1e200]"));
  r = Crossid("inertia " + dir.File("rig.yaml") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(
      r, dir.File("rig.yaml") + ": axes.zz: the inertia from a period of 1e+200 s is not a finite number");
  EXPECT_EQ(ReadText(v), ReadText(kVehicle));
  // Non-finite or mistyped numbers in sections that used to go unchecked.
  struct Case {
    std::string from, to, fragment;
  };
  const std::vector<Case> cases = {
      {"  arm_length: 0.325", "  arm_length: 0.325\n  cg: {x: nan}", "vehicle.cg.x must be a finite number"},
      {"  arm_length: 0.325", "  arm_length: 0.325\n  cg: {x: abc}", "vehicle.cg.x must be a number"},
      {"    x:     {kp: 0.8, kd: 1.4, ki: 0.05}", "    x:     {kp: .inf, kd: 1.4, ki: 0.05}",
       "control.tuned.x.kp must be a finite number"},
      {"    x:     {kp: 0.8, kd: 1.4, ki: 0.05}", "    x:     {kd: 1.4, ki: 0.05}",
       "control.tuned.x.kp is missing"},
      {"    x:     {kp: 0.8, kd: 1.4, ki: 0.05}", "    x: 5", "control.tuned.x must be a map"},
      {"  attitude: {", "  velocity: {u: [1], v: 0}\n  attitude: {", "trim.velocity.u must be a number"},
      {"channels: {ua: 0,", "channels: {ua: [0],", "servo.channels.ua must be a number >= 0, found a list"},
      {"roll_rate:  {K: -2.3167, tau: 0.033855}", "roll_rate:  {K: -2.3167, tau: 0.033855, std: {K: x}}",
       "gyro.cruise.roll_rate.std.K must be a number >= 0"},
  };
  for (const auto& c : cases) {
    const std::string text = Edited(kVehicle, c.from, c.to);
    WriteText(v, text);
    r = Crossid("simulate -p " + v + " --scenario trim-hover --duration 1 -o " + dir.File("s.log"));
    EXPECT_EQ(r.status, 1) << c.to;
    ExpectOneLine(r, v + ": " + c.fragment);
    r = Crossid("cg " + kData + "/ground/photos.yaml -p " + v);  // a merge never writes past a bad file
    EXPECT_EQ(r.status, 1) << c.to;
    EXPECT_EQ(ReadText(v), text);
  }
}

TEST(Reliability, VehicleYamlThatTwoToolsWouldReadDifferentlyIsRefused) {
  TempDir dir;
  const std::string v = dir.File("v.yaml");
  const std::string sim = " --scenario trim-hover --duration 1 -o " + dir.File("s.log");
  WriteText(v, "format: crossid-params/1\nvehicle: {mass: 1.37}\nvehicle: {mass: 2}\n");
  CmdResult r = Crossid("simulate -p " + v + sim);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, v + ":3: key \"vehicle\" appears twice in one map");
  WriteText(v, "format: crossid-params/1\nvehicle: {mass: 1.37, mass: 2}\n");
  r = Crossid("simulate -p " + v + sim);
  ExpectOneLine(r, v + ":2: key \"mass\" appears twice in one map");
  WriteText(v, "format: crossid-params/1\nvehicle: {mass: 1.37}\n---\nvehicle: {mass: 2}\n");
  r = Crossid("cg " + kData + "/ground/photos.yaml -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, v + ":3: a second YAML document");
  WriteText(v, "format: crossid-params/1\nvehicle: {mass: 1.37}\nnote: \"\xff\xfe\"\n");
  r = Crossid("simulate -p " + v + sim);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, v + ":3: not UTF-8 text (byte 0xFF)");
}

TEST(Reliability, GroundFilesOfTheWrongShapeAreOneLineErrorsNamingTheFile) {
  TempDir dir;
  const std::string v = dir.File("v.yaml");
  WriteText(v, ReadText(kVehicle));
  WriteText(dir.File("rig.yaml"), Edited(kData + "/ground/rig.yaml", "  zz: {", "  zz: 5\n  ww: {"));
  CmdResult r = Crossid("inertia " + dir.File("rig.yaml") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("rig.yaml") + ": axes.zz must be a map");
  WriteText(dir.File("ph.yaml"), Edited(kData + "/ground/photos.yaml", "axes: [x, y]", "axes: [[1], y]"));
  r = Crossid("cg " + dir.File("ph.yaml") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("ph.yaml") + ": axes[0] must be a name");
  WriteText(dir.File("st.csv"), "input,thrust\n1,2\n");
  r = Crossid("identify static " + dir.File("st.csv") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("st.csv") + ": too few points");
  // A step record whose time goes backwards.
  WriteText(dir.File("step.csv"), Edited(kData + "/ground/step.csv", "\n0.01,", "\n-0.01,"));
  r = Crossid("identify static " + dir.File("step.csv") + " -p " + v);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("step.csv") + ": data row 2 (t = -0.01) does not come after");
  EXPECT_EQ(ReadText(v), ReadText(kVehicle));
}

TEST(Reliability, AnUnusableFilterDesignIsRefusedWithOneThatWorks) {
  TempDir dir;
  const std::string o = dir.File("o.log");
  CmdResult r = Crossid("preprocess " + kSample + " -o " + o + " --lowpass 0.001");
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, "a Butterworth low-pass of order 4 at 0.001 Hz (sample rate 50 Hz) cannot be used");
  EXPECT_EQ(::access(o.c_str(), F_OK), -1);
  const std::string order = WordAfter(r.err, "an order of at most ");
  ASSERT_FALSE(order.empty()) << r.err;
  // The advice works, and gives finite samples.
  r = Crossid("preprocess " + kSample + " -o " + o + " --lowpass 0.001 --order " + order);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(ReadText(o).find("nan"), std::string::npos);
  r = Crossid("preprocess " + kSample + " -o " + o + " --lowpass 24.99 --order 20");
  EXPECT_EQ(r.status, 1);
  const auto advice = r.err.find("a cut-off of ");
  ASSERT_NE(advice, std::string::npos) << r.err;
  const std::string top = WordAfter(r.err.substr(advice), " to ");  // "... of LO to HI Hz works"
  ASSERT_FALSE(top.empty()) << r.err;
  r = Crossid("preprocess " + kSample + " -o " + o + " --lowpass " + top + " --order 20");
  EXPECT_EQ(r.status, 0) << r.err;
}

TEST(Reliability, ValidateOnALogWithNanSamplesSaysWhereToCutQuietly) {
  TempDir dir;
  const std::string text = ReadText(kData + "/flights/cruise_roll_val.log");
  std::string out;
  int row = 0, field = -1;
  for (std::size_t p = 0; p < text.size();) {
    std::size_t e = text.find('\n', p);
    std::string l = text.substr(p, e - p + 1);
    p = e + 1;
    if (l.rfind("# columns:", 0) == 0) {  // the output p's place among the columns
      const std::string cols = l.substr(10);
      field = static_cast<int>(
          std::count(cols.begin(), cols.begin() + static_cast<std::ptrdiff_t>(cols.find(" p ")), ' '));
    }
    if (l[0] != '#' && (++row == 300 || row == 900)) {
      ASSERT_GT(field, 0);
      std::size_t a = 0;
      for (int f = 0; f < field; ++f) a = l.find(' ', a) + 1;
      l.replace(a, l.find(' ', a) - a, "nan");
    }
    out += l;
  }
  WriteText(dir.File("nan.log"), out);
  CmdResult r = Crossid("validate " + dir.File("nan.log") + " -p " + kVehicle);
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("nan.log") + ": the output has missing (nan) samples");
  EXPECT_LT(r.err.size(), 400u);
  const std::string range = WordAfter(r.err, "the window ");
  ASSERT_NE(range.find(':'), std::string::npos) << r.err;
  r = Crossid("validate " + dir.File("nan.log") + " -p " + kVehicle + " --range " + range);
  EXPECT_EQ(r.status, 0) << r.err;  // the suggested range holds no NaN: validate runs (and the model passes)
  EXPECT_EQ(r.err.find("nan"), std::string::npos) << r.err;
}

TEST(Reliability, InfoJsonOnANonUtf8ColumnNameIsAnErrorNamingTheFile) {
  TempDir dir;
  WriteText(dir.File("a.log"),
            "# crossid-log 1\n# columns: t m\xf6"
            "de\n0 1\n0.02 2\n0.04 3\n");
  CmdResult r = Crossid("info --json " + dir.File("a.log"));
  EXPECT_EQ(r.status, 1);
  ExpectOneLine(r, dir.File("a.log") + ": column \"m\\xf6de\" is not UTF-8 text");
  r = Crossid("info " + dir.File("a.log"));  // the text view still shows it
  EXPECT_EQ(r.status, 0) << r.err;
}

TEST(Reliability, ACorruptULogNeverPrintsRawBytes) {
  TempDir dir;
  // A header, then a format message whose name and field hold binary bytes.
  std::string u("ULog\x01\x12\x35\x01", 8);
  u += std::string(8, '\0');  // timestamp
  const std::string body = std::string("\x01\xff\x1b[31m:bad\x02 \x01name;", 18);
  u += static_cast<char>(body.size() & 0xff);
  u += static_cast<char>(body.size() >> 8);
  u += 'F';
  u += body;
  const std::string sub = std::string("\0\0\0", 3) + std::string("\x01\xff\x1b[31m", 7);  // subscribe to it
  u += static_cast<char>(sub.size());
  u += '\0';
  u += 'A';
  u += sub;
  WriteText(dir.File("bad.ulg"), u);
  const CmdResult r = Crossid("ulog " + dir.File("bad.ulg"));
  EXPECT_EQ(r.status, 1);
  for (char c : r.err) {
    EXPECT_TRUE(c == '\n' || (c >= 0x20 && c < 0x7f))
        << "raw byte " << static_cast<int>(static_cast<unsigned char>(c));
  }
  EXPECT_NE(r.err.find(dir.File("bad.ulg") + ": byte "), std::string::npos) << r.err;
}

}  // namespace

// Past a file-size limit (ulimit -f) a write fails (EFBIG) instead of SIGXFSZ killing the process: the
// error names the output and the reason, the temporary file goes, an existing target is untouched
// (issue 34). The log writer's failure names the output, not the log the data came from.
TEST(Reliability, AFileSizeLimitFailsTheWriteNotTheProcess) {
  TempDir dir;
  const std::string out = dir.File("o.log"), err = dir.File("err");
  WriteText(out, "before\n");
  const std::string bbl = std::string(CROSSID_SOURCE_DIR) + "/data/real/LOG00037.BFL";
  for (const std::string& args :
       {std::string("chirp --f0 0.1 --f1 5 --duration 400 --amplitude 1 --rate 1000 -o ") + out,
        "import " + bbl + " -o " + out}) {
    const std::string cmd =
        "ulimit -f 64; '" + std::string(CROSSID_EXE) + "' " + args + " >/dev/null 2>" + err;
    const int rc = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(rc)) << args << ": killed by a signal";
    EXPECT_EQ(WEXITSTATUS(rc), 1) << args;
    const std::string e = ReadText(err);
    EXPECT_NE(e.find(out + ": write failed: File too large"), std::string::npos) << args << ": " << e;
    EXPECT_EQ(e.find("LOG00037.BFL: write failed"), std::string::npos) << e;
    EXPECT_EQ(ReadText(out), "before\n");
    EXPECT_FALSE(AnyTempFile(dir.path())) << args;
  }
}

// A 1 GiB input under a 1 GB address-space limit, as the hostile campaign ran them (issue 34: identify
// static, import, dataflash and segment --systemid ran out of memory, 4.2 GB peak, naming no file): the
// CSV reader streams and refuses the endless first line at once; the DataFlash reader streams (memory
// is the messages held, not the file), so a log whose FMT is followed by 1 GiB of nothing lists its
// types and says what it skipped. A CSV whose numbers do not fit in memory is refused naming the file.
TEST(Reliability, GigabyteInputsAreStreamedOrRefusedNamingTheFile) {
  if (CROSSID_EXE_SANITIZED)
    GTEST_SKIP() << "AddressSanitizer's shadow memory does not fit under an address-space limit (ulimit -v)";
  TempDir dir;
  const auto sparse = [&](const std::string& name, const std::string& head) {
    const std::string p = dir.File(name);
    WriteText(p, head);
    EXPECT_EQ(::truncate(p.c_str(), off_t{1} << 30), 0);
    return p;
  };
  std::string fmt_of_fmt("\xA3\x95\x80\x80\x59", 5);
  fmt_of_fmt += std::string("FMT\0", 4) + std::string("BBnNZ").append(11, '\0');
  fmt_of_fmt += std::string("Type,Length,Name,Format,Columns").append(64 - 31, '\0');
  ASSERT_EQ(fmt_of_fmt.size(), 89u);
  const std::string csv = sparse("huge.csv", ""), bin = sparse("huge.bin", fmt_of_fmt);
  struct Case {
    std::string args, file;
    int status;
    std::string says;
  };
  for (const Case& c : std::vector<Case>{
           {"identify static " + csv + " -p " + dir.File("v.yaml"), csv, 1, ":1: a line longer than 1 MiB"},
           {"import " + csv + " -o " + dir.File("o.log"), csv, 1, ":1: a line longer than 1 MiB"},
           {"dataflash " + bin, bin, 0, "1073741733 bytes skipped between messages"},
           {"segment --systemid " + bin, bin, 0, "huge.bin: 0 SystemID sweeps"},
           {"import " + bin + " -o " + dir.File("o.log"), bin, 1, ""}}) {
    const std::string err = dir.File("err"), out = dir.File("out");
    const std::string cmd =
        "ulimit -v 1000000; '" + std::string(CROSSID_EXE) + "' " + c.args + " >" + out + " 2>" + err;
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = std::system(cmd.c_str());
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(WIFEXITED(rc)) << c.args << ": killed by a signal";
    EXPECT_EQ(WEXITSTATUS(rc), c.status) << c.args << ": " << ReadText(err);
    const std::string e = ReadText(err), o = ReadText(out);
    EXPECT_EQ(e.find("out of memory"), std::string::npos) << c.args << ": " << e;
    if (c.status != 0) {
      EXPECT_NE(e.find(c.file + ":"), std::string::npos) << c.args << ": " << e;
      EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << c.args << ": " << e;
    }
    if (!c.says.empty()) {
      EXPECT_NE((e + o).find(c.says), std::string::npos) << c.args << ": " << e << o;
    }
    EXPECT_LT(secs, 10.0) << c.args;  // a bound that says "not a hang", not a speed figure
  }
  // Numbers that need more memory than the process may have: refused naming the file.
  std::string rows = "input,thrust\n";
  for (int k = 0; k < 20'000'000; ++k) rows += "1,2\n";  // 80 MB: 320 MB of numbers
  WriteText(dir.File("rows.csv"), rows);
  const std::string err = dir.File("err");
  const std::string cmd = "ulimit -v 300000; '" + std::string(CROSSID_EXE) + "' identify static " +
                          dir.File("rows.csv") + " -p " + dir.File("v.yaml") + " >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  EXPECT_EQ(ReadText(err), "crossid identify static: " + dir.File("rows.csv") +
                               ": out of memory reading it (the file is 80000013 bytes; this process may use "
                               "292 MiB of memory (ulimit -v)): read a shorter log, or give the process more "
                               "memory\n");
}

// An option's value holding a line break is echoed in the message as \n: the error stays one line (it
// was two; issue 34). PX4's ulog2csv files compressed (.csv.gz) import as the plain ones do (they were
// not recognised as topics).
TEST(Reliability, MessagesStayOneLineAndCompressedUlog2csvFilesImport) {
  TempDir dir;
  const std::string log = std::string(CROSSID_SOURCE_DIR) + "/data/flights/sample.log";
  const CmdResult r = Crossid("frf " + log + " --input ua --output p --range '1:2\n3'");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("\"1:2\\n3\""), std::string::npos) << r.err;
  const std::string ulg = std::string(CROSSID_SOURCE_DIR) + "/data/real/sample_log_small.ulg";
  ASSERT_EQ(Crossid("ulog " + ulg + " --csv " + dir.File("csv")).status, 0);
  ASSERT_EQ(std::system(("mkdir " + dir.File("gz") + " && for f in " + dir.File("csv") +
                         "/*.csv; do gzip -c \"$f\" > " + dir.File("gz") + "/$(basename \"$f\").gz; done")
                            .c_str()),
            0);
  const CmdResult a = Crossid("import " + dir.File("csv") + "/*.csv -o " + dir.File("a.log"));
  const CmdResult b = Crossid("import " + dir.File("gz") + "/*.csv.gz -o " + dir.File("b.log"));
  ASSERT_EQ(a.status, 0) << a.err;
  ASSERT_EQ(b.status, 0) << b.err;
  const auto data = [](const std::string& text) {  // the note names the files it came from
    std::string out;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
      if (line.rfind("# note", 0) != 0) out += line + "\n";
    return out;
  };
  EXPECT_EQ(data(ReadText(dir.File("a.log"))), data(ReadText(dir.File("b.log"))));
}

// `ulog --csv` of a ULog of 3,000 topics writes its 3,000 files with one sync for all (one fsync a
// file took 18 s for a 190 KB log; issue 34). A damaged blackbox header never echoes its raw bytes.
TEST(Reliability, ThousandsOfTopicsAreWrittenInOneBatchAndRawBytesAreNeverEchoed) {
  TempDir dir;
  const auto msg = [](char kind, const std::string& payload) {
    std::string m(2, '\0');
    m[0] = static_cast<char>(payload.size() & 0xff);
    m[1] = static_cast<char>(payload.size() >> 8);
    m.push_back(kind);
    m.append(payload);
    return m;
  };
  const auto le = [](std::uint64_t v, int bytes) {
    std::string out;
    for (int b = 0; b < bytes; ++b) out += static_cast<char>((v >> (8 * b)) & 0xff);
    return out;
  };
  std::string u = std::string("ULog\x01\x12\x35\x01", 8) + le(1000, 8);
  for (int t = 0; t < 3000; ++t) u += msg('F', fmt::format("t{}:uint64_t timestamp;float x;", t));
  for (int t = 0; t < 3000; ++t) {
    std::string a(1, '\0');
    a.append(le(static_cast<std::uint64_t>(t), 2)).append("t").append(std::to_string(t));
    u += msg('A', a);
    std::string d = le(static_cast<std::uint64_t>(t), 2);
    d.append(le(5000 + static_cast<std::uint64_t>(t), 8)).append(std::string("\x00\x00\x80\x3f", 4));
    u += msg('D', d);
  }
  WriteText(dir.File("many.ulg"), u);
  const CmdResult r = Crossid("ulog " + dir.File("many.ulg") + " --csv " + dir.File("csv"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("3000 topics written"), std::string::npos) << r.out;
  EXPECT_EQ(ReadText(dir.File("csv/many_t2999_0.csv")), "timestamp,x\n7999,1.0\n");
  std::string raw = ReadText(std::string(CROSSID_SOURCE_DIR) + "/data/real/LOG00037.BFL");
  const std::size_t at = raw.find("H Field I name:");
  ASSERT_NE(at, std::string::npos);
  raw.insert(at + 15, "\x9f");
  WriteText(dir.File("bad.bbl"), raw);
  for (const std::string& args :
       {"info " + dir.File("bad.bbl"), "import " + dir.File("bad.bbl") + " -o " + dir.File("x.log")}) {
    const CmdResult b = Crossid(args);
    EXPECT_EQ(b.status, 1) << b.err;
    EXPECT_TRUE(std::all_of(b.err.begin(), b.err.end(), [](char c) {
      return static_cast<unsigned char>(c) < 0x80;
    })) << b.err;
    EXPECT_NE(b.err.find("bad.bbl"), std::string::npos) << b.err;
  }
}

// `info FILE.bbl` on a file of 3,000 tiny logs (each a header and no frames): every log listed, the
// file's log starts found once, not once a log (it was quadratic: 3,000 logs over 10 s; issue 34).
TEST(Reliability, ABlackboxFileOfThousandsOfLogsIsListedWhole) {
  const std::string raw = ReadText(std::string(CROSSID_SOURCE_DIR) + "/data/real/LOG00037.BFL");
  const std::size_t header_end = raw.find("\nI");
  ASSERT_NE(header_end, std::string::npos);
  const std::string one = raw.substr(0, header_end + 1);
  std::string many;
  for (int k = 0; k < 3000; ++k) many += one;
  TempDir dir;
  WriteText(dir.File("many.bbl"), many);
  const CmdResult r = Crossid("info " + dir.File("many.bbl") + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.contains("logs")) << r.out.substr(0, 300);
  EXPECT_EQ(j["logs"].size(), 3000u);
}

// An import resampled far above the log's own rate is refused before it sizes anything: --rate 100000
// of a 400 Hz DataFlash log peaked at 1.96 GB and wrote 1.8 GB (issue 34). Up to 8 times is taken.
TEST(Reliability, AnImportFarAboveTheLogsOwnRateIsRefused) {
  TempDir dir;
  const std::string bbl = std::string(CROSSID_SOURCE_DIR) + "/data/real/LOG00037.BFL";
  const CmdResult r = Crossid("import " + bbl + " --rate 100000 -o " + dir.File("o.log"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("LOG00037.BFL: --rate 100000 Hz is "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at most 8 times"), std::string::npos) << r.err;
  EXPECT_FALSE(std::ifstream(dir.File("o.log")).good());
  const CmdResult ok = Crossid("import " + bbl + " -o " + dir.File("n.log"));
  ASSERT_EQ(ok.status, 0) << ok.err;
  const std::string native = ok.out.substr(ok.out.find(" at ") + 4);
  const double hz = std::stod(native);
  EXPECT_EQ(
      Crossid("import " + bbl + " --rate " + std::to_string(4 * hz) + " -o " + dir.File("x.log")).status, 0);
}

// `ulog --csv DIR` writes files named by the log's topics: a symbolic link planted at one of those
// names is refused, not followed to the file it names (as root, to any file; issue 34).
TEST(Reliability, AFolderOfCsvsDoesNotWriteThroughAPlantedLink) {
  TempDir dir;
  const std::string ulg = std::string(CROSSID_SOURCE_DIR) + "/data/real/sample_log_small.ulg";
  ASSERT_EQ(Crossid("ulog " + ulg + " --csv " + dir.File("first")).status, 0);
  DIR* d = ::opendir(dir.File("first").c_str());
  ASSERT_NE(d, nullptr);
  std::string name;
  while (const dirent* e = ::readdir(d))
    if (std::string(e->d_name).size() > 4 && std::string(e->d_name).find(".csv") != std::string::npos)
      name = e->d_name;
  ::closedir(d);
  ASSERT_FALSE(name.empty());
  ::mkdir(dir.File("out").c_str(), 0755);
  WriteText(dir.File("victim"), "keep me\n");
  ASSERT_EQ(::symlink(dir.File("victim").c_str(), (dir.File("out") + "/" + name).c_str()), 0);
  const CmdResult r = Crossid("ulog " + ulg + " --csv " + dir.File("out"));
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(name + ": is a symbolic link in the output folder: refused"), std::string::npos)
      << r.err;
  EXPECT_EQ(ReadText(dir.File("victim")), "keep me\n");
  // The folders of fixed names too: a report's index.html, segment --split's logs.
  const std::string log = std::string(CROSSID_SOURCE_DIR) + "/data/flights/sample.log";
  ::mkdir(dir.File("view").c_str(), 0755);
  ASSERT_EQ(::symlink(dir.File("victim").c_str(), dir.File("view/index.html").c_str()), 0);
  const CmdResult v = Crossid("view " + log + " -o " + dir.File("view"));
  EXPECT_EQ(v.status, 1) << v.err;
  EXPECT_NE(v.err.find("index.html: is a symbolic link in the output folder: refused"), std::string::npos)
      << v.err;
  ::mkdir(dir.File("split").c_str(), 0755);
  ASSERT_EQ(::symlink(dir.File("victim").c_str(), dir.File("split/sample_ua_seg1.log").c_str()), 0);
  const CmdResult g = Crossid("segment " + log + " --channel ua --split " + dir.File("split"));
  EXPECT_EQ(g.status, 1) << g.err;
  EXPECT_NE(g.err.find("sample_ua_seg1.log: is a symbolic link in the output folder"), std::string::npos)
      << g.err;
  EXPECT_EQ(ReadText(dir.File("victim")), "keep me\n");
}
