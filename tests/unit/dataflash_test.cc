// The DataFlash reader against pymavlink DFReader's own output for the two real logs in
// ../shared/data/ardupilot/reference/ (skipped when ../shared is absent), and against every kind of
// damage a .bin file can carry.
#include "dataflash/dataflash.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "common/error.h"
#include "common/text.h"
#include "test_util.h"

namespace crossid {
namespace {

const std::string kDir = crossid::test::SharedDir() + "/data/ardupilot/";

bool Have(const std::string& p) { return std::ifstream(p).good(); }
#define NEED(path) \
  if (!Have(path)) GTEST_SKIP() << path << " is absent (../shared not beside the repository)"

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

// The reference's "NAME COUNT id=ID len=LEN fmt=FORMAT t0=T t1=T cols=... units=..." lines.
struct RefType {
  std::string name, format, t0, t1, cols, units;
  std::size_t count = 0;
  int id = 0, len = 0;
};
std::vector<RefType> ReadTypes(const std::string& path) {
  std::vector<RefType> out;
  std::istringstream in(test::ReadText(path));
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    RefType r;
    std::string id, len, fmt, t0, t1, cols, units;
    ls >> r.name >> r.count >> id >> len >> fmt >> t0 >> t1 >> cols >> units;
    r.id = std::stoi(id.substr(3));
    r.len = std::stoi(len.substr(4));
    r.format = fmt.substr(4);
    r.t0 = t0.substr(3);
    r.t1 = t1.substr(3);
    r.cols = cols.substr(5);
    r.units = units.size() > 6 ? units.substr(6) : "";
    out.push_back(r);
  }
  return out;
}

std::string Units(const DataflashType& t) {
  std::vector<std::string> u = t.units;
  if (u.empty()) u.assign(t.columns.size(), "-");
  for (auto& x : u) x = x.empty() ? "-" : x;
  return Joined(u);
}

TEST(Dataflash, BothRealLogsGiveDfReadersTypesCountsTimesAndColumns) {
  for (const char* stem : {"arducopter-4.6.2_backend_log_80k", "arduplane-3.8.2_pymavlink_test"}) {
    const std::string bin =
        kDir + stem + (std::string(stem).find("plane") != std::string::npos ? ".BIN" : ".bin");
    NEED(bin);
    const DataflashLog log = ReadDataflash(bin);
    const std::vector<RefType> ref = ReadTypes(kDir + "reference/" + stem + ".types.txt");
    ASSERT_GT(ref.size(), 40u) << stem;
    std::size_t with = 0;
    for (const auto& t : log.types) with += t.count > 0;
    EXPECT_EQ(with, ref.size()) << stem;
    for (const RefType& r : ref) {
      const DataflashType* t = log.Find(r.name);
      ASSERT_NE(t, nullptr) << stem << " " << r.name;
      EXPECT_EQ(t->count, r.count) << r.name;
      EXPECT_EQ(t->id, r.id) << r.name;
      EXPECT_EQ(t->length, r.len) << r.name;
      EXPECT_EQ(t->format, r.format) << r.name;
      EXPECT_EQ(Joined(t->columns), r.cols) << r.name;
      const int c = t->Column("TimeUS");
      EXPECT_EQ(c >= 0 ? log.Text(*t, 0, c) : "-", r.t0) << r.name;
      EXPECT_EQ(c >= 0 ? log.Text(*t, t->count - 1, c) : "-", r.t1) << r.name;
      // DFReader drops a FMTU that arrives after its type's first message (seven types of the
      // ArduCopter log: it shows them without units); crossid applies it.
      static const std::vector<std::string> late = {"CTRL", "DCM", "EAHR", "FCN", "FTN", "SURF", "TSYN"};
      if (r.units.empty()) {
        EXPECT_TRUE(t->units.empty()) << r.name;  // an old log without FMTU: no units
      } else if (std::find(late.begin(), late.end(), r.name) == late.end()) {
        EXPECT_EQ(Units(*t), r.units) << r.name;
      }
    }
  }
  const DataflashLog plane = ReadDataflash(kDir + "arduplane-3.8.2_pymavlink_test.BIN");
  EXPECT_TRUE(plane.truncated);  // its last message is cut off
  ASSERT_FALSE(plane.warnings.empty());
  EXPECT_NE(plane.warnings.back().find("cut off"), std::string::npos);
  const DataflashLog copter = ReadDataflash(kDir + "arducopter-4.6.2_backend_log_80k.bin");
  EXPECT_EQ(copter.messages, 1817u);
  EXPECT_EQ(copter.parameters.size(), 1077u);
}

TEST(Dataflash, CsvsEqualDfReadersByteForByte) {
  const std::vector<std::pair<std::string, std::vector<std::string>>> refs = {
      {"arducopter-4.6.2_backend_log_80k.bin", {"ATT", "RATE", "RCOU"}},
      {"arduplane-3.8.2_pymavlink_test.BIN", {"ATT", "RCOU"}}};
  for (const auto& [file, types] : refs) {
    NEED(kDir + file);
    const DataflashLog log = ReadDataflash(kDir + file);
    const std::string stem = file.substr(0, file.rfind('.'));
    for (const std::string& t : types) {
      const DataflashType* ty = log.Find(t);
      ASSERT_NE(ty, nullptr) << t;
      EXPECT_EQ(DataflashCsv(log, *ty), test::ReadText(kDir + "reference/" + stem + "." + t + ".csv"))
          << file << " " << t;
    }
  }
}

// A small log built by hand: the FMT of FMT, a type TST (Q f c L n), its messages.
std::string Message(int id, const std::string& payload) {
  return std::string("\xA3\x95", 2) + static_cast<char>(id) + payload;
}
std::string Fmt(int id, int length, const std::string& name, const std::string& format,
                const std::string& cols) {
  std::string p(86, '\0');
  p[0] = static_cast<char>(id);
  p[1] = static_cast<char>(length);
  std::memcpy(&p[2], name.data(), std::min<std::size_t>(4, name.size()));
  std::memcpy(&p[6], format.data(), std::min<std::size_t>(16, format.size()));
  std::memcpy(&p[22], cols.data(), std::min<std::size_t>(64, cols.size()));
  return Message(128, p);
}
template <typename T>
void Put(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof v);
}
std::string Tst(std::uint64_t t, float f, std::int16_t c, std::int32_t lat, const char* name) {
  std::string p;
  Put(&p, t);
  Put(&p, f);
  Put(&p, c);
  Put(&p, lat);
  p.append(name, 4);
  return Message(200, p);
}

// A field holding a comma, a quote or a line break is quoted as RFC 4180 (and Python's csv
// module) writes it: FMT's column lists no longer split into extra fields.
TEST(Dataflash, CsvFieldsAreQuotedAsCsvQuotesThem) {
  EXPECT_EQ(CsvField("AB"), "AB");
  EXPECT_EQ(CsvField(""), "");
  EXPECT_EQ(CsvField("TimeUS,F"), "\"TimeUS,F\"");
  EXPECT_EQ(CsvField("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(CsvField("two\nlines"), "\"two\nlines\"");
  const std::string log = Fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns") +
                          Fmt(200, 25, "TST", "QfcLn", "TimeUS,F,C,Lat,Nm");
  const DataflashLog d = ParseDataflash(log, "hand.bin");
  const std::string csv = DataflashCsv(d, *d.Find("FMT"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "Type,Length,Name,Format,Columns");
  EXPECT_NE(csv.find(",\"TimeUS,F,C,Lat,Nm\"\n"), std::string::npos) << csv;
  // Every row has the header's five fields once the quotes are read.
  std::size_t rows = 0;
  for (std::size_t at = 0; at < csv.size();) {
    const std::size_t end = csv.find('\n', at);
    int fields = 1;
    bool quoted = false;
    for (std::size_t i = at; i < end; ++i) {
      if (csv[i] == '"') quoted = !quoted;
      if (csv[i] == ',' && !quoted) ++fields;
    }
    EXPECT_EQ(fields, 5) << csv.substr(at, end - at);
    ++rows;
    at = end + 1;
  }
  EXPECT_EQ(rows, 3u);  // the header and the two FMT messages
}

TEST(Dataflash, ValuesFollowDfReadersConventions) {
  const std::string log = Fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns") +
                          Fmt(200, 25, "TST", "QfcLn", "TimeUS,F,C,Lat,Nm") +
                          Tst(1000, 0.1f, -44, 473977418, "AB\0\0") + Tst(2000, 2.0f, 57, -1, "WXYZ");
  const DataflashLog d = ParseDataflash(log, "hand.bin");
  const DataflashType* t = d.Find("TST");
  ASSERT_NE(t, nullptr);
  ASSERT_EQ(t->count, 2u);
  EXPECT_TRUE(d.warnings.empty()) << d.warnings.front();
  EXPECT_EQ(DataflashCsv(d, *t),
            "TimeUS,F,C,Lat,Nm\n"
            "1000,0.10000000149011612,-0.44,47.3977418,AB\n"
            "2000,2.0,0.57,-1e-07,WXYZ\n");
  EXPECT_DOUBLE_EQ(d.Value(*t, 0, 2), -0.44);
  EXPECT_TRUE(std::isnan(d.Value(*t, 0, 4)));  // a text field has no number
}

// The reader streams through a 4 MiB window: messages and garbage that straddle its edges read as
// the bytes say (a 12 MB log of 480,000 messages with a garbage run every 1,000), and a type not
// asked for is counted but not held (issue 34: a 1 GiB log was read whole into memory).
TEST(Dataflash, StreamedAcrossTheWindowAndOnlyTheTypesAskedForAreHeld) {
  std::string log = Fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns") +
                    Fmt(200, 25, "TST", "QfcLn", "TimeUS,F,C,Lat,Nm") + Fmt(201, 11, "OTH", "Q", "TimeUS");
  std::mt19937 rng(34);
  std::size_t garbage = 0;
  for (int i = 0; i < 480000; ++i) {
    log += Tst(static_cast<std::uint64_t>(i), 0.5f * static_cast<float>(i),
               static_cast<std::int16_t>(i % 3000), i, "ABCD");
    if (i % 1000 == 500) {
      const std::size_t n = 1 + rng() % 300;
      log += std::string(n, 'z');
      garbage += n;
    }
    if (i % 2 == 0) {
      std::string p;
      Put(&p, static_cast<std::uint64_t>(i));
      log += Message(201, p);
    }
  }
  ASSERT_GT(log.size(), std::size_t{12} << 20);
  const DataflashLog all = ParseDataflash(log, "big.bin");
  const DataflashType* t = all.Find("TST");
  ASSERT_NE(t, nullptr);
  ASSERT_EQ(t->count, 480000u);
  EXPECT_EQ(all.skipped_bytes, garbage);
  EXPECT_FALSE(all.truncated);
  for (const std::size_t r : {0ul, 167771ul, 167772ul, 335544ul, 479999ul}) {
    EXPECT_EQ(all.Value(*t, r, 0), static_cast<double>(r)) << r;
    EXPECT_EQ(all.Value(*t, r, 1), 0.5 * static_cast<double>(r)) << r;
    EXPECT_EQ(all.Value(*t, r, 3), static_cast<double>(r) / 1e7) << r;
    EXPECT_EQ(all.Text(*t, r, 4), "ABCD") << r;
  }
  EXPECT_EQ(all.Find("OTH")->count, 240000u);
  EXPECT_EQ(all.Find("OTH")->payloads.size(), 240000u * 8);
  const DataflashLog some = ParseDataflash(log, "big.bin", {{"OTH"}});
  EXPECT_EQ(some.Find("TST")->count, 480000u);
  EXPECT_FALSE(some.Find("TST")->kept);
  EXPECT_TRUE(some.Find("TST")->payloads.empty());
  EXPECT_TRUE(some.Find("OTH")->kept);
  EXPECT_EQ(some.Value(*some.Find("OTH"), 239999, 0), 479998.0);
  EXPECT_EQ(some.messages, all.messages);
  // A message cut by the end of the stream is still seen as cut when the window ends there.
  const DataflashLog cut = ParseDataflash(std::string_view(log).substr(0, log.size() - 3), "cut.bin");
  EXPECT_TRUE(cut.truncated);
}

TEST(Dataflash, DamageIsSkippedAndCountedNeverACrash) {
  const std::string head = Fmt(128, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns") +
                           Fmt(200, 25, "TST", "QfcLn", "TimeUS,F,C,Lat,Nm");
  std::string body;
  for (int i = 0; i < 10; ++i) body += Tst(1000 * static_cast<std::uint64_t>(i), 1.0f, 1, 1, "ABCD");
  // Garbage between messages (with a stray header byte in it).
  std::string g = head + body.substr(0, 2 * 25) + "junk\xA3" + body.substr(2 * 25);
  DataflashLog d = ParseDataflash(g, "garbage.bin");
  EXPECT_EQ(d.Find("TST")->count, 10u);
  EXPECT_EQ(d.skipped_bytes, 5u);
  ASSERT_FALSE(d.warnings.empty());
  EXPECT_NE(d.warnings.back().find("5 bytes skipped between messages (1 runs"), std::string::npos)
      << d.warnings.back();
  // A truncated last message.
  d = ParseDataflash(head + body.substr(0, body.size() - 7), "cut.bin");
  EXPECT_EQ(d.Find("TST")->count, 9u);
  EXPECT_TRUE(d.truncated);
  // A header of a type no FMT declared.
  d = ParseDataflash(head + Message(201, std::string(10, 'x')) + body, "unknown.bin");
  EXPECT_EQ(d.Find("TST")->count, 10u);
  EXPECT_GT(d.unknown_messages, 0u);
  // A FMT whose length lies: framed by its length, not decoded when too short for its format.
  d = ParseDataflash(Fmt(201, 9, "SHRT", "Qf", "TimeUS,F") + Message(201, std::string(6, 'x')), "short.bin");
  ASSERT_NE(d.Find("SHRT"), nullptr);
  EXPECT_FALSE(d.Find("SHRT")->decodable);
  EXPECT_EQ(d.Find("SHRT")->count, 1u);
  EXPECT_NE(Joined(d.warnings).find("its FMT says 9 bytes, its format \"Qf\" needs 15: not decoded"),
            std::string::npos)
      << Joined(d.warnings);
  EXPECT_EQ(DataflashCsv(d, *d.Find("SHRT")), "TimeUS,F\n");
  // A length below the header, an unknown format character, columns that do not match.
  d = ParseDataflash(Fmt(202, 1, "TINY", "B", "A") + Fmt(203, 8, "ODD", "Qx", "TimeUS,X") +
                         Fmt(204, 11, "COL", "Q", "TimeUS,Extra") + Message(202, "") + Message(203, "12345"),
                     "odd.bin");
  EXPECT_FALSE(d.Find("ODD")->decodable);
  EXPECT_FALSE(d.Find("COL")->decodable);
  // Nothing that is a DataFlash message: a clear error naming the file.
  for (const std::string& bad : {std::string(), std::string("hello world"), std::string(300, '\xA3')}) {
    try {
      ParseDataflash(bad, "not.bin");
      FAIL();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("not.bin: no DataFlash message"), std::string::npos) << e.what();
    }
  }
  // Random damage to a real log: never a crash, and the types still found.
  NEED(kDir + "arducopter-4.6.2_backend_log_80k.bin");
  const std::string raw = test::ReadText(kDir + "arducopter-4.6.2_backend_log_80k.bin");
  std::mt19937_64 rng(7);
  for (int k = 0; k < 50; ++k) {
    std::string b = raw;
    for (int i = 0; i < 20; ++i) b[rng() % b.size()] = static_cast<char>(rng());
    b.resize(b.size() / 2 + rng() % (b.size() / 2));
    try {
      const DataflashLog dl = ParseDataflash(b, "flipped.bin");
      EXPECT_GT(dl.messages, 0u);
      for (const auto& t : dl.types)
        for (std::size_t r = 0; r < t.count && t.decodable; ++r)
          for (int c = 0; c < static_cast<int>(t.columns.size()); ++c) (void)dl.Text(t, r, c);
    } catch (const Error&) {
    }
  }
}

}  // namespace
}  // namespace crossid
