// The blackbox decoder (lib/blackbox) against what Betaflight's blackbox_decode gives for every
// shared log (../shared/data/real: the subset CSVs and the full default decode of LOG00037 are its
// output; the blackbox-log snapshots give frame counts and each field's range for every log), and
// on logs built byte by byte here for what the real files do not hold (Elias-delta, the old
// "P interval N/M" skipping, damage). The tests that read ../shared skip when it is absent.
#include "blackbox/blackbox.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "common/atomic_file.h"
#include "common/csv.h"
#include "common/error.h"
#include "dataset/dataset.h"
#include "importers/importers.h"
#include "test_util.h"

namespace crossid {
namespace {

const std::string kReal = crossid::test::SharedDir() + "/data/real/";
const std::string kBtfl001 = kReal + "gimbal-ghost/test/btfl_001.bbl";
const std::string kBtfl002 = kReal + "ilya-epifanov-fc-blackbox/src/test-data/btfl_002.bbl";
const std::string kLog37 = kReal + "ilya-epifanov-fc-blackbox/src/test-data/LOG00037.BFL";

bool Have(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}
#define NEED(path) \
  if (!Have(path)) GTEST_SKIP() << path << " is absent (../shared not beside the repository)"

std::string Text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// A column name of blackbox_decode's CSV without its unit: "time (us)" -> "time".
std::string Bare(std::string n) {
  while (!n.empty() && n.front() == ' ') n.erase(0, 1);
  const auto p = n.find(" (");
  return p == std::string::npos ? n : n.substr(0, p);
}

// The number after `key` in `text` (0 when `key` is not there), skipping spaces: no std::regex (GCC
// 12's -Wmaybe-uninitialized trips on it in the sanitizer build).
std::size_t NumberAfter(const std::string& text, const std::string& key) {
  const auto at = text.find(key);
  if (at == std::string::npos) return 0;
  return static_cast<std::size_t>(std::strtoul(text.c_str() + at + key.size(), nullptr, 10));
}
// "rendering N loop iterations unreadable" of a decode_stats.txt (0 when it does not say).
std::size_t Unreadable(const std::string& stats) {
  const std::string t = Text(stats);
  const auto at = t.find(" loop iterations unreadable");
  if (at == std::string::npos) return 0;
  const auto from = t.rfind("rendering ", at);
  return from == std::string::npos ? 0 : NumberAfter(t.substr(from, at - from), "rendering ");
}
// "I frames   4049 ..." of a decode_stats.txt.
std::size_t Frames(const std::string& stats, const char* kind) {
  return NumberAfter(Text(stats), std::string("\n") + kind + " frames");
}

// Every row of blackbox_decode's CSV `ref` is a row of `log` (matched by loopIteration) with equal
// values in every column they share; returns the rows of `log` the reference does not have.
std::size_t ExpectEqualToReference(const BlackboxLog& log, const CsvTable& ref, std::size_t* compared) {
  std::map<std::string, std::size_t> ours;
  for (std::size_t j = 0; j < log.i.size(); ++j) ours[log.i.names[j]] = j;
  std::map<std::int64_t, std::size_t> row_of;
  for (std::size_t r = 0; r < log.rows(); ++r) row_of[log.Value(r, 0)] = r;
  const std::vector<double>* it = ref.Find("loopIteration");
  EXPECT_NE(it, nullptr);
  if (!it) return 0;
  std::vector<std::pair<std::size_t, const std::vector<double>*>> cols;
  for (std::size_t c = 0; c < ref.names.size(); ++c) {
    const auto o = ours.find(Bare(ref.names[c]));
    if (o != ours.end()) cols.emplace_back(o->second, &ref.columns[c]);
  }
  EXPECT_GE(cols.size(), 30u);
  std::size_t bad = 0;
  for (std::size_t k = 0; k < it->size(); ++k) {
    const auto r = row_of.find(static_cast<std::int64_t>((*it)[k]));
    if (r == row_of.end()) {
      if (++bad < 5) ADD_FAILURE() << "loopIteration " << (*it)[k] << " of the reference is not decoded";
      continue;
    }
    for (const auto& [j, col] : cols) {
      if (static_cast<double>(log.Value(r->second, j)) != (*col)[k]) {
        if (++bad < 5)
          ADD_FAILURE() << log.i.names[j] << " at loopIteration " << (*it)[k] << ": "
                        << log.Value(r->second, j) << ", blackbox_decode " << (*col)[k];
        break;
      }
    }
  }
  EXPECT_EQ(bad, 0u);
  *compared = it->size() * cols.size();
  return log.rows() - it->size();
}

// The subset CSVs of ../shared (blackbox_decode --index N, default units, the integer fields):
// every frame equal; the frames crossid decodes beyond them are exactly the iterations
// blackbox_decode reports unreadable (inter frames after a flight-mode event, which the
// snapshots' decoder and crossid read and blackbox_decode skips to the next intra frame).
TEST(Blackbox, EveryFrameOfEverySharedSubsetEqualsBlackboxDecode) {
  struct Case {
    std::string file, csv, stats;
    int index;
  };
  const std::vector<Case> cases = {
      {kBtfl001, kReal + "gimbal-ghost/derived/btfl_001.bbl.03.subset.csv",
       kReal + "gimbal-ghost/derived/btfl_001.bbl.03.decode_stats.txt", 3},
      {kBtfl002, kReal + "ilya-epifanov-fc-blackbox/derived/btfl_002.bbl.01.subset.csv.gz",
       kReal + "ilya-epifanov-fc-blackbox/derived/btfl_002.bbl.01.decode_stats.txt", 1},
      {kLog37, kReal + "ilya-epifanov-fc-blackbox/derived/LOG00037.BFL.01.subset.csv",
       kReal + "ilya-epifanov-fc-blackbox/derived/LOG00037.BFL.01.decode_stats.txt", 1},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.csv);
    NEED(c.file);
    NEED(c.csv);
    const BlackboxLog log = DecodeBlackbox(Text(c.file), c.index, c.file);
    const CsvTable ref = ParseCsv(ReadTextMaybeGzip(c.csv), c.csv);
    std::size_t compared = 0;
    const std::size_t extra = ExpectEqualToReference(log, ref, &compared);
    EXPECT_GT(compared, 500000u);
    EXPECT_EQ(extra, Unreadable(c.stats));
    EXPECT_EQ(log.stats.i_frames, Frames(c.stats, "I"));
    EXPECT_EQ(log.stats.p_frames, Frames(c.stats, "P") + extra);
    EXPECT_EQ(log.stats.s_frames, Frames(c.stats, "S"));
    EXPECT_EQ(log.stats.g_frames, Frames(c.stats, "G"));
    EXPECT_EQ(log.stats.corrupt_frames, 0u);
    EXPECT_TRUE(log.stats.ended);
  }
}

// The whole default decode of LOG00037 (every column, as a Betaflight user gets it): each numeric
// column that is a logged field equals ours, the slow frame's numbers included.
TEST(Blackbox, TheFullDefaultDecodeOfLog00037) {
  const std::string csv = kReal + "ilya-epifanov-fc-blackbox/derived/LOG00037.BFL.01.default-decode.csv.gz";
  NEED(kLog37);
  NEED(csv);
  const BlackboxLog log = DecodeBlackbox(Text(kLog37), 1, kLog37);
  CsvOptions co;
  co.allow_text_columns = true;
  CsvTable ref = ParseCsv(ReadTextMaybeGzip(csv), csv, co);
  ASSERT_EQ(ref.columns[0].size(), log.rows());
  int columns = 0;
  for (std::size_t c = 0; c < ref.names.size(); ++c) {
    const std::string name = Bare(ref.names[c]);
    if (ref.text_columns.count(ref.names[c])) continue;  // flag names (--unit-flags flags)
    const int j = log.i.Find(name), s = log.s.Find(name);
    if (j < 0 && s < 0) continue;  // energyCumulative: the decoder's integral, not a logged field
    if (name == "vbatLatest" || name == "amperageLatest") {
      // In volts and amps: the raw value scaled (0.1 V and 0.01 A steps in Betaflight 4).
      const double step = name == "vbatLatest" ? 0.1 : 0.01;
      for (std::size_t r = 0; r < log.rows(); ++r)
        ASSERT_NEAR(ref.columns[c][r], static_cast<double>(log.Value(r, static_cast<std::size_t>(j))) * step,
                    1e-9)
            << name << " row " << r;
      ++columns;
      continue;
    }
    for (std::size_t r = 0; r < log.rows(); ++r) {
      const double ours = j >= 0 ? static_cast<double>(log.Value(r, static_cast<std::size_t>(j)))
                                 : static_cast<double>(log.SlowValue(r, static_cast<std::size_t>(s)));
      ASSERT_EQ(ours, ref.columns[c][r]) << name << " row " << r;
    }
    ++columns;
  }
  EXPECT_EQ(columns, 44);  // every logged numeric field of the 47 columns
  // Slow frames: flightModeFlags 0 until the first S frame, then 0x80001, which blackbox_decode
  // prints as "ANGLE_MODE" (its name for bit 0; the data's README: the ARM box in Betaflight 4).
  const int fm = log.s.Find("flightModeFlags");
  ASSERT_GE(fm, 0);
  EXPECT_EQ(log.SlowValue(0, static_cast<std::size_t>(fm)), 0);
  EXPECT_EQ(log.SlowValue(1, static_cast<std::size_t>(fm)), 0x80001);
  EXPECT_EQ(ref.text_columns.count("flightModeFlags (flags)"), 1u);
}

// The blackbox-log (Rust) snapshots: the main, slow and GPS frame counts of every log (btfl_001's
// logs 1 and 2 included, which no CSV covers; their values were checked against blackbox_decode
// built from its sources, docs/import.md). The snapshots' field ranges are not compared: that
// decoder's values differ from blackbox_decode's (motor[0] up to 2085 beyond motorOutput's 2047, its
// minima floored at 0), where crossid's equal blackbox_decode's for every frame above.
TEST(Blackbox, EveryLogHasTheSnapshotsFrameCounts) {
  const std::string dir = kReal + "blackbox-log-snapshots/tests/snapshots/";
  const std::vector<std::pair<std::string, std::string>> files = {
      {kBtfl001, dir + "snapshots__gimbal_ghost@btfl_001.bbl.snap"},
      {kBtfl002, dir + "snapshots__fc_blackbox@btfl_002.bbl.snap"},
      {kLog37, dir + "snapshots__fc_blackbox@LOG00037.BFL.snap"}};
  int logs_checked = 0;
  for (const auto& [bbl, snap] : files) {
    SCOPED_TRACE(snap);
    NEED(bbl);
    NEED(snap);
    const std::string s = Text(snap), bytes = Text(bbl);
    EXPECT_EQ(FindBlackboxLogs(bytes).size(), NumberAfter(s, "\n  count: "));
    int k = 0;
    for (std::size_t at = s.find("counts: FrameCounts("); at != std::string::npos;
         at = s.find("counts: FrameCounts(", at + 1)) {
      const std::string block = s.substr(at, 200);
      const BlackboxLog log = DecodeBlackbox(bytes, ++k, bbl);
      EXPECT_EQ(log.rows(), NumberAfter(block, "main: ")) << "log " << k;
      EXPECT_EQ(log.stats.s_frames, NumberAfter(block, "slow: ")) << "log " << k;
      EXPECT_EQ(log.stats.g_frames, NumberAfter(block, "gps: ")) << "log " << k;
      EXPECT_EQ(log.stats.corrupt_frames, 0u) << "log " << k;
      EXPECT_TRUE(log.stats.ended) << "log " << k;
      ++logs_checked;
    }
  }
  EXPECT_EQ(logs_checked, 4);  // the snapshots hold the first two logs of a file
}

// ---- logs built byte by byte ------------------------------------------------------------------

// An encoder for the test logs, from the format's description (each byte sequence also checked
// against the description's own examples below).
struct Bytes {
  std::string b;
  int bits = 0;  // Elias-delta bits pending in the last byte
  void Byte(int v) {
    Flush();
    b.push_back(static_cast<char>(v));
  }
  void Uvb(std::uint32_t v) {
    Flush();
    while (v > 127) {
      b.push_back(static_cast<char>((v & 0x7F) | 0x80));
      v >>= 7;
    }
    b.push_back(static_cast<char>(v));
  }
  void Svb(std::int32_t v) {
    Uvb((static_cast<std::uint32_t>(v) << 1) ^ static_cast<std::uint32_t>(v >> 31));
  }
  void Bit(int x) {
    if (bits == 0) b.push_back(0);
    if (x) b.back() = static_cast<char>(b.back() | (1 << (7 - bits)));
    bits = (bits + 1) % 8;
  }
  void BitsOf(std::uint32_t v, int n) {
    for (int i = n - 1; i >= 0; --i) Bit(static_cast<int>((v >> i) & 1));
  }
  static int Width(std::uint64_t v) {
    int n = 0;
    while (v) ++n, v >>= 1;
    return n;
  }
  void EliasInternal(std::uint32_t v) {
    const int len = Width(v), lenlen = Width(static_cast<std::uint32_t>(len));
    BitsOf(0, lenlen - 1);
    BitsOf(static_cast<std::uint32_t>(len), lenlen);
    BitsOf(v, len - 1);
  }
  void EliasU32(std::uint32_t v) {
    if (v >= 0xFFFFFFFEu) {
      EliasInternal(0xFFFFFFFFu);
      Bit(static_cast<int>(v - 0xFFFFFFFEu));
    } else {
      EliasInternal(v + 1);
    }
  }
  void Flush() { bits = 0; }
  std::string Hex() const {
    std::string s;
    for (unsigned char c : b) s += fmt::format("{:02x}", c);
    return s;
  }
};

TEST(Blackbox, EncodingsAsTheFormatDescribesThem) {
  // Unsigned and signed variable bytes (the description's tables).
  for (const auto& [v, hex] : std::vector<std::pair<std::uint32_t, std::string>>{
           {1, "01"}, {42, "2a"}, {127, "7f"}, {128, "8001"}, {129, "8101"}, {23456, "a0b701"}}) {
    Bytes e;
    e.Uvb(v);
    EXPECT_EQ(e.Hex(), hex) << v;
  }
  // Elias delta bit strings of the description, and back through a log (below).
  const std::vector<std::pair<std::uint32_t, std::string>> elias = {
      {0, "1"},
      {1, "0100"},
      {2, "0101"},
      {3, "01100"},
      {7, "00100000"},
      {15, "001010000"},
      {225, "00010001100010"},
      {4294967293u, "000001000001111111111111111111111111111110"},
      {4294967295u, "0000010000011111111111111111111111111111111"}};
  for (const auto& [v, bits] : elias) {
    Bytes e;
    e.EliasU32(v);
    std::string got;
    for (std::size_t i = 0; i < bits.size(); ++i) got += ((e.b[i / 8] >> (7 - i % 8)) & 1) ? '1' : '0';
    EXPECT_EQ(got, bits) << v;
  }
}

// A log of one frame type I with the given fields, then `frames` (each starting with its letter).
std::string Log(const std::string& names, const std::string& sign, const std::string& ipred,
                const std::string& ienc, const std::string& ppred, const std::string& penc,
                const std::string& frames, const std::string& extra_headers = "") {
  return "H Product:Blackbox flight data recorder by Nicholas Sherlock\nH Data version:2\nH I interval:4\n"
         "H P interval:1/2\nH minthrottle:1000\nH vbatref:400\nH motorOutput:100,2000\n" +
         extra_headers + "H Field I name:" + names + "\nH Field I signed:" + sign +
         "\nH Field I predictor:" + ipred + "\nH Field I encoding:" + ienc +
         "\nH Field P predictor:" + ppred + "\nH Field P encoding:" + penc + "\n" + frames;
}

TEST(Blackbox, PredictorsEncodingsAndTheOldPInterval) {
  // I interval 4, P interval 1/2: iterations 0 (I), 2 (P), 4 (I), 6 (P) are logged; the P frame's
  // loopIteration is the last plus one plus the skipped one.
  const std::string names = "loopIteration,time,a,b,c,d,e,f,g,motor[0],motor[1],vbat,z";
  const std::string sign = "0,0,1,1,1,1,1,1,1,0,0,0,1";
  // I: zero / zero / ... motor[0] minmotor (11), motor[1] motor[0] (5), vbat vbatref (9) neg-14, z Elias
  const std::string ipred = "0,0,0,0,0,0,0,0,0,11,5,9,0";
  const std::string ienc = "1,1,0,0,0,0,0,0,0,1,0,3,5";
  // P: increment, straight line, previous (tag2_3s32 x3), average 2 (tag8_4s16 x4), previous x2, 8SVB x2
  const std::string ppred = "6,2,1,1,1,3,3,3,3,1,1,1,1";
  const std::string penc = "9,0,7,7,7,8,8,8,8,6,6,6,4";
  Bytes f;
  // I frame: it 0, time 1000, a..g = 5, -3, 100, 7, -8, 1000, -1000, motor[0] 1100 (100 + 1000),
  // motor[1] 1150 (motor[0] + 50), vbat 390 (400 - 10: neg 14-bit of 10), z = -5 (Elias signed)
  f.Byte('I');
  f.Uvb(0);
  f.Uvb(1000);
  for (int v : {5, -3, 100, 7, -8, 1000, -1000}) f.Svb(v);
  f.Uvb(1000);
  f.Svb(50);
  f.Uvb(10);      // -(-10): the neg 14-bit of 390 - 400
  f.EliasU32(9);  // zigzag(-5) = 9
  f.Flush();
  // P frame: it 2 (iteration 1 is not logged at P interval 1/2), time on the straight line through
  // 1000 and 1000 plus 7
  f.Byte('P');
  f.Svb(7);  // time = 2*1000 - 1000 + 7 = 1007
  // tag2_3s32 of a, b, c deltas (+1, -2, +1000): the 4-byte-size selector form
  f.Byte(0xC0 | (1 << 4) | (0 << 2) | 0);  // sizes: a 1 byte, b 1 byte, c 2 bytes
  f.Byte(1);
  f.Byte(0xFE);
  f.Byte(1000 & 0xFF);
  f.Byte(1000 >> 8);
  // tag8_4s16 of d, e, f, g deltas against their average (7, -8, 1000, -1000 twice): 4 bits,
  // 16 bits at an odd nibble, 8 bits, 0 -> selectors 1, 3, 2, 0
  f.Byte(1 | (3 << 2) | (2 << 4) | (0 << 6));
  // nibbles: d = -3 (0xD), e = 0x1234 (4 nibbles 1 2 3 4), f = -100 (0x9C): D1 23 49 C0
  f.Byte(0xD1);
  f.Byte(0x23);
  f.Byte(0x49);
  f.Byte(0xC0);
  // tag8_8svb of motor[0], motor[1], vbat: header 0b101, motor[0] +20, vbat -5
  f.Byte(0x05);
  f.Svb(20);
  f.Svb(-5);
  f.EliasU32(2);  // z: previous -5 + 2 (unsigned Elias delta) -> -3
  f.Flush();
  f.Byte('E');  // log end
  f.Byte(255);
  for (char c : std::string("End of log")) f.Byte(c);
  f.Byte(0);
  const std::string log = Log(names, sign, ipred, ienc, ppred, penc, f.b);
  const BlackboxLog d = DecodeBlackbox(log, 1, "built.bbl");
  ASSERT_EQ(d.rows(), 2u);
  EXPECT_EQ(d.stats.corrupt_frames, 0u);
  EXPECT_TRUE(d.stats.ended);
  const std::vector<std::int64_t> i = {0, 1000, 5, -3, 100, 7, -8, 1000, -1000, 1100, 1150, 390, -5};
  const std::vector<std::int64_t> p = {2, 1007, 6, -5, 1100, 4, 0x1234 - 8, 900, -1000, 1120, 1150, 385, -3};
  for (std::size_t j = 0; j < i.size(); ++j) {
    EXPECT_EQ(d.Value(0, j), i[j]) << d.i.names[j];
    EXPECT_EQ(d.Value(1, j), p[j]) << d.i.names[j];
  }
}

// Damage: garbage between frames, a frame cut by a dropped byte, an implausible leap, a cut-off
// end: each skipped and counted, the inter frames after it waiting for the next intra frame.
TEST(Blackbox, DamageIsSkippedCountedAndResynchronised) {
  const std::string names = "loopIteration,time,a";
  const auto intra = [](Bytes* f, int it, int t, int a) {
    f->Byte('I');
    f->Uvb(static_cast<std::uint32_t>(it));
    f->Uvb(static_cast<std::uint32_t>(t));
    f->Svb(a);
  };
  const auto inter = [](Bytes* f, int da) {
    f->Byte('P');
    f->Svb(0);  // time on its straight line
    f->Svb(da);
  };
  Bytes f;
  intra(&f, 0, 1000, 1);
  inter(&f, 1);  // it 1: frame interval 1/1 below
  f.Byte(0x01);  // garbage: not a frame byte, so the frame before it is rejected
  f.Byte(0x02);
  inter(&f, 1);  // waits for an intra frame
  intra(&f, 4, 1400, 5);
  inter(&f, 2);
  intra(&f, 8, 1000000000, 9);  // time leaps 1000 s: damage
  intra(&f, 12, 2200, 13);
  inter(&f, 1);
  f.Byte('P');  // cut off: the file ends inside it
  const std::string log = Log(names, "0,0,1", "0,0,0", "1,1,0", "6,2,1", "9,0,0", f.b, "");
  std::string one = log;
  one.replace(one.find("H P interval:1/2"), 16, "H P interval:1/1");
  const BlackboxLog d = DecodeBlackbox(one, 1, "damaged.bbl");
  std::vector<std::int64_t> its;
  for (std::size_t r = 0; r < d.rows(); ++r) its.push_back(d.Value(r, 0));
  EXPECT_EQ(its, (std::vector<std::int64_t>{0, 4, 5, 12, 13}));
  EXPECT_EQ(d.Value(2, 2), 7);
  EXPECT_EQ(d.stats.corrupt_frames, 3u);  // the P before the garbage, the leap, the cut-off P
  EXPECT_GE(d.stats.unreadable_frames, 1u);
  EXPECT_FALSE(d.stats.ended);
  EXPECT_FALSE(d.warnings.empty());
}

TEST(Blackbox, BadHeadersAreOneLineErrors) {
  const auto error_of = [](const std::string& bytes, int index = 1) {
    try {
      DecodeBlackbox(bytes, index, "bad.bbl");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string names = "loopIteration,time,a";
  const std::string good = Log(names, "0,0,1", "0,0,0", "1,1,0", "6,2,1", "9,0,0", "");
  EXPECT_EQ(error_of(good), "no error");  // a log without frames decodes to none
  EXPECT_NE(error_of("not a log").find("bad.bbl: no blackbox log start marker"), std::string::npos);
  EXPECT_NE(error_of(good, 2).find("log 2 asked for, the file holds 1 log"), std::string::npos);
  std::string v1 = good;
  v1.replace(v1.find("Data version:2"), 14, "Data version:1");
  EXPECT_NE(error_of(v1).find("data version 1"), std::string::npos);
  EXPECT_NE(error_of(Log(names, "0,0,1", "0,0,12", "1,1,0", "6,2,1", "9,0,0", "")).find("predictor 12"),
            std::string::npos);
  EXPECT_NE(error_of(Log(names, "0,0,1", "0,0,0", "1,1,2", "6,2,1", "9,0,0", "")).find("encoding 2"),
            std::string::npos);
  EXPECT_NE(error_of(Log(names, "0,0", "0,0,0", "1,1,0", "6,2,1", "9,0,0", "")).find("headers disagree"),
            std::string::npos);
  // 300 fields whose lists agree: the count is what is wrong, and the message says so (it said the
  // headers "disagree"; issue 34).
  std::string many = "loopIteration,time", zeros = "0,0", ones = "1,1";
  for (int k = 0; k < 298; ++k) {
    many += ",f" + std::to_string(k);
    zeros += ",0";
    ones += ",1";
  }
  EXPECT_NE(error_of(Log(many, zeros, zeros, ones, "6,2,1", "9,0,0", ""))
                .find("the I frame declares 300 fields, more than the 256 a blackbox frame may have"),
            std::string::npos)
      << error_of(Log(many, zeros, zeros, ones, "6,2,1", "9,0,0", ""));
  EXPECT_NE(
      error_of(Log(names, "0,0,x", "0,0,0", "1,1,0", "6,2,1", "9,0,0", "")).find("not a list of integers"),
      std::string::npos);
  EXPECT_NE(error_of(Log("a,b,c", "0,0,1", "0,0,0", "1,1,0", "6,2,1", "9,0,0", "")).find("no loopIteration"),
            std::string::npos);
}

// Seeded damage of a real log: bytes flipped or dropped anywhere never crash, and every frame
// decoded before the first damaged byte equals the clean decode.
TEST(Blackbox, RandomDamageOfARealLogNeverCrashes) {
  NEED(kLog37);
  const std::string clean = Text(kLog37);
  const BlackboxLog ref = DecodeBlackbox(clean, 1, kLog37);
  std::mt19937_64 rng(37);
  for (int k = 0; k < 30; ++k) {
    std::string b = clean;
    const std::size_t first = 20000 + rng() % (b.size() - 20000);
    if (k % 2) {
      b.erase(first, 1 + rng() % 40);
    } else {
      for (int n = 0; n < 20; ++n) b[first + rng() % (b.size() - first)] = static_cast<char>(rng());
    }
    const BlackboxLog d = DecodeBlackbox(b, 1, "damaged");
    ASSERT_EQ(d.main.size(), d.rows() * d.i.size());
    // Frames wholly before the damage are the clean ones (the first 300 rows lie in its first 16 kB).
    for (std::size_t r = 0; r < 300 && r < d.rows(); ++r)
      for (std::size_t j = 0; j < d.i.size(); ++j) ASSERT_EQ(d.Value(r, j), ref.Value(r, j));
    EXPECT_GT(d.rows(), ref.rows() / 2);
  }
}

// crossid import X.bbl gives what the blackbox_decode CSV route gives for the same log.
TEST(Blackbox, ImportEqualsTheCsvRoute) {
  const std::string csv = kReal + "gimbal-ghost/derived/btfl_001.bbl.03.subset.csv";
  NEED(kBtfl001);
  NEED(csv);
  ImportOptions o;
  o.log = 3;
  const Dataset native = ImportFlight({kBtfl001}, o);
  const Dataset route = ImportFlight({csv}, {});
  EXPECT_EQ(*native.metadata().Find("source_format"), "betaflight-blackbox");
  EXPECT_EQ(*native.metadata().Find("t0_us"), *route.metadata().Find("t0_us"));
  // The native decode has the one inter frame blackbox_decode skipped; same grid otherwise.
  ASSERT_NEAR(static_cast<double>(native.size()), static_cast<double>(route.size()), 2);
  const std::size_t n = std::min(native.size(), route.size());
  int channels = 0;
  for (const char* c : {"p", "q", "r", "sp_p", "sp_r", "ua", "uth", "fx", "fz", "m1", "m4", "gyro_raw_p"}) {
    ASSERT_TRUE(native.Has(c) && route.Has(c)) << c;
    std::size_t differ = 0;
    for (std::size_t k = 0; k < n; ++k) differ += std::abs(native.Get(c)[k] - route.Get(c)[k]) > 1e-9;
    EXPECT_LE(differ, 5u) << c;  // the samples about the frame only the native decode has
    ++channels;
  }
  EXPECT_EQ(channels, 12);
  // The controllers' outputs to the mixer: the PID sum over 1000 (issue 29); yaw's D is not logged.
  ASSERT_TRUE(native.Has("ctl_roll") && native.Has("ctl_yaw"));
  for (std::size_t k = 100; k < n; k += 997) {
    EXPECT_NEAR(native.Get("ctl_roll")[k],
                (native.Get("axisP_0")[k] + native.Get("axisI_0")[k] + native.Get("axisD_0")[k] +
                 native.Get("axisF_0")[k]) /
                    1000,
                1e-12)
        << k;
    EXPECT_NEAR(native.Get("ctl_yaw")[k],
                (native.Get("axisP_2")[k] + native.Get("axisI_2")[k] + native.Get("axisF_2")[k]) / 1000,
                1e-12)
        << k;
  }
  // A file of three logs needs --log; a log out of range names the file.
  EXPECT_THROW(ImportFlight({kBtfl001}, {}), Error);
  o.log = 4;
  try {
    ImportFlight({kBtfl001}, o);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("log 4 asked for, the file holds 3 logs"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace crossid
