#include "log/log_reader.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "common/error.h"
#include "test_util.h"

namespace crossid {
namespace {

// The message of the crossid::Error that parsing `text` throws ("" when it does not throw).
std::string ErrorOf(const std::string& text, const LogReadOptions& opt = {}) {
  try {
    ParseLog(text, "flight.log", opt);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const char* kSmall =
    "# crossid-log 1\n"
    "# rate_hz: 50\n"
    "# gyro_mode: cruise\n"
    "# note: roll chirp, gyro in cruise mode\n"
    "# columns: t phi p ua extra\n"
    "0.00 0.1 -0.5 0.066 7\n"
    "0.02 0.2 -1.5e-3 0.07 nan\n"
    "0.04 0.3 NaN 0.08 9\n";

TEST(LogReader, ReadsHeaderMetadataAndChannels) {
  const LogReadResult r = ParseLog(kSmall, "flight.log");
  const Dataset& d = r.data;
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d.source(), "flight.log");
  EXPECT_EQ(d.t()[1], 0.02);
  EXPECT_EQ(d.Get("phi")[2], 0.3);
  EXPECT_EQ(d.Get("p")[1], -1.5e-3);
  EXPECT_TRUE(std::isnan(d.Get("p")[2]));
  EXPECT_TRUE(std::isnan(d.Get("extra")[1]));  // unknown columns are kept
  EXPECT_EQ(d.Get("extra")[2], 9.0);
  EXPECT_EQ(*d.metadata().Find("rate_hz"), "50");
  EXPECT_EQ(*d.metadata().Find("gyro_mode"), "cruise");
  EXPECT_EQ(*d.metadata().Find("note"), "roll chirp, gyro in cruise mode");
  EXPECT_EQ(d.metadata().Find("columns"), nullptr);
  EXPECT_FALSE(r.report.default_layout);
  EXPECT_EQ(r.report.lines, 8u);
  EXPECT_EQ(r.report.data_lines, 3u);
  EXPECT_EQ(r.report.skipped_count, 0u);
}

// LogReadOptions::columns: only the columns asked for (and t) are kept, in the log's order, equal
// to a full read's; every line's fields are still counted and a bad number in a kept column is
// still an error naming it, but one in a column not asked for is skipped over; a name the log
// does not have is simply absent (the command names it).
TEST(LogReader, OnlyTheColumnsAskedFor) {
  LogReadOptions some;
  some.columns = {"ua", "phi", "nosuch"};
  const LogReadResult full = ParseLog(kSmall, "flight.log"), part = ParseLog(kSmall, "flight.log", some);
  ASSERT_EQ(part.data.size(), 3u);
  ASSERT_EQ(part.data.channels().size(), 2u);
  EXPECT_EQ(part.data.channels()[0].name, "phi");
  EXPECT_EQ(part.data.channels()[1].name, "ua");
  EXPECT_EQ(part.data.t(), full.data.t());
  EXPECT_EQ(part.data.Get("phi"), full.data.Get("phi"));
  EXPECT_EQ(part.data.Get("ua"), full.data.Get("ua"));
  EXPECT_FALSE(part.data.Has("p"));
  EXPECT_FALSE(part.data.Has("nosuch"));
  EXPECT_EQ(*part.data.metadata().Find("rate_hz"), "50");
  const std::string head = "# columns: t phi p ua\n0 0.1 0.2 0.3\n";
  EXPECT_EQ(ErrorOf(head + "0.02 0.1 0.2\n", some), "flight.log:3: expected 4 fields, found 3");
  EXPECT_EQ(ErrorOf(head + "0.02 0.1 x 0.3\n", some), "");  // p is not read
  EXPECT_EQ(ErrorOf(head + "0.02 0.1 0.2 x\n", some), "flight.log:3: field 4 (ua) is not a number: \"x\"");
  EXPECT_EQ(ErrorOf(head + "0.01 0.1 0.2 0.3\n0.005 0 0 0\n", some),
            "flight.log:4: t = 0.005 does not increase (the previous sample, line 3, has t = 0.01)");
}

TEST(LogReader, HeaderlessLogUsesTheDefaultLayout) {
  std::string text;
  for (int i = 0; i < 3; ++i) {
    text += std::to_string(i * 0.02);
    for (int k = 1; k < 25; ++k) {
      text += ' ';
      text += std::to_string(k + i);
    }
    text += "\n";
  }
  const LogReadResult r = ParseLog(text, "plain.log");
  EXPECT_TRUE(r.report.default_layout);
  ASSERT_EQ(r.data.channels().size(), 24u);
  EXPECT_EQ(r.data.channels()[0].name, "x");
  EXPECT_EQ(r.data.channels()[23].name, "mode");
  EXPECT_EQ(r.data.Get("mode")[2], 26.0);
  EXPECT_EQ(r.data.Get("uth")[0], 18.0);
}

TEST(LogReader, SpacesTabsCrLfBlankLinesAndComments) {
  const std::string text =
      "# crossid-log 1\r\n"
      "# a plain comment: with a colon, not metadata\r\n"
      "# columns: t\tq\r\n"
      "\r\n"
      "   0.0 \t  1\r\n"
      "# a comment between samples\n"
      "\t0.5\t\t+2   \r\n"
      "   \n";
  const LogReadResult r = ParseLog(text, "f.log");
  ASSERT_EQ(r.data.size(), 2u);
  EXPECT_EQ(r.data.Get("q")[1], 2.0);
  EXPECT_TRUE(r.data.metadata().empty());
}

TEST(LogReader, WrongFieldCountNamesFileAndLine) {
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 2 3\n"), "flight.log:9: expected 5 fields, found 4");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 2 3 4 5\n"), "flight.log:9: expected 5 fields, found 6");
}

TEST(LogReader, DefaultLayoutFieldCount) {
  EXPECT_EQ(ErrorOf("0 1 2 3\n"), "flight.log:1: expected 25 fields, found 4");
}

TEST(LogReader, NotANumberNamesFieldAndColumn) {
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 abc 3 4\n"),
            "flight.log:9: field 3 (p) is not a number: \"abc\"");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 2 3 1,5\n"),
            "flight.log:9: field 5 (extra) is not a number: \"1,5\"");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 inf 3 4\n"),
            "flight.log:9: field 3 (p) is not a number: \"inf\"");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.06 1 2 3 1e999\n"),
            "flight.log:9: field 5 (extra) is not a number: \"1e999\"");
}

TEST(LogReader, TimeMustIncreaseStrictly) {
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.04 1 2 3 4\n"),
            "flight.log:9: t = 0.04 does not increase (the previous sample, line 8, has t = 0.04)");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "0.01 1 2 3 4\n"),
            "flight.log:9: t = 0.01 does not increase (the previous sample, line 8, has t = 0.04)");
  EXPECT_EQ(ErrorOf(std::string(kSmall) + "nan 1 2 3 4\n"),
            "flight.log:9: t is nan: every sample needs a time");
}

TEST(LogReader, SkipBadLinesCountsAndReportsEach) {
  const std::string text = std::string(kSmall) +
                           "0.06 1 2 3\n"     // line 9: field count
                           "0.08 1 x 3 4\n"   // line 10: not a number
                           "0.02 1 2 3 4\n"   // line 11: t goes back
                           "0.10 1 2 3 4\n";  // line 12: fine
  LogReadOptions opt;
  opt.skip_bad_lines = true;
  const LogReadResult r = ParseLog(text, "flight.log", opt);
  EXPECT_EQ(r.data.size(), 4u);
  EXPECT_EQ(r.data.t().back(), 0.10);
  EXPECT_EQ(r.report.skipped_count, 3u);
  ASSERT_EQ(r.report.skipped.size(), 3u);
  EXPECT_EQ(r.report.skipped[0].line, 9u);
  EXPECT_EQ(r.report.skipped[0].message, "expected 5 fields, found 4");
  EXPECT_EQ(r.report.skipped[1].line, 10u);
  EXPECT_EQ(r.report.skipped[2].line, 11u);
  EXPECT_EQ(r.report.data_lines, 4u);
}

TEST(LogReader, SkippedListIsBoundedButCountIsExact) {
  std::string text = "# columns: t a\n0 0\n";
  for (int i = 0; i < 250; ++i) text += "bad\n";
  text += "1 1\n";
  LogReadOptions opt;
  opt.skip_bad_lines = true;
  const LogReadResult r = ParseLog(text, "f.log", opt);
  EXPECT_EQ(r.report.skipped_count, 250u);
  EXPECT_EQ(r.report.skipped.size(), LogReadReport::kMaxListed);
  EXPECT_EQ(r.data.size(), 2u);
}

TEST(LogReader, BinaryGarbageIsAnError) {
  std::string bin(
      "\x7f"
      "ELF\x02\x01\x01\0\0\0\0\0\0\0\0\0\x03\0>\0\x01\0\0\0",
      24);
  EXPECT_EQ(ErrorOf(bin), "flight.log:1: binary data (NUL bytes): not a crossid text log");
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16);
  EXPECT_EQ(ErrorOf(png), "flight.log:1: binary data (NUL bytes): not a crossid text log");
  // High bytes without NULs: reported as a field that is not a number.
  EXPECT_EQ(ErrorOf("# columns: t a\n0 \xff\xfe\n"),
            "flight.log:2: field 2 (a) is not a number: \"\\xff\\xfe\"");
}

TEST(LogReader, EmptyAndHeaderOnlyFiles) {
  EXPECT_EQ(ErrorOf(""), "flight.log: empty file: no header and no samples");
  EXPECT_EQ(ErrorOf("# crossid-log 1\n# columns: t a\n"),
            "flight.log: no samples: the log has a header but no data lines");
  EXPECT_EQ(ErrorOf("\n\n"), "flight.log: no samples: the log has a header but no data lines");
  LogReadOptions opt;
  opt.skip_bad_lines = true;
  EXPECT_EQ(ErrorOf("# columns: t a\nx y\n", opt), "flight.log: no valid samples (1 bad lines skipped)");
}

TEST(LogReader, FiveMegabyteLineIsAnErrorNotACrash) {
  std::string text = "# columns: t a\n0 0\n";
  text += std::string(5 << 20, '1');
  text += "\n1 1\n";
  EXPECT_EQ(ErrorOf(text),
            "flight.log:3: line is 5242880 bytes long, over the limit of 1048576 bytes: not a log line");
  LogReadOptions opt;
  opt.skip_bad_lines = true;
  const LogReadResult r = ParseLog(text, "flight.log", opt);
  EXPECT_EQ(r.data.size(), 2u);
  EXPECT_EQ(r.data.t().back(), 1.0);
  EXPECT_EQ(r.report.skipped_count, 1u);
  EXPECT_EQ(r.report.skipped[0].line, 3u);
}

TEST(LogReader, OverlongLastLineWithoutNewline) {
  std::string text = "# columns: t a\n0 0\n" + std::string(3 << 20, 'x');
  const LogReadResult r = ParseLog(text, "f.log");
  EXPECT_EQ(r.data.size(), 1u);
  ASSERT_EQ(r.report.warnings.size(), 1u);
  EXPECT_EQ(r.report.warnings[0].line, 3u);
}

TEST(LogReader, CutOffLastLineIsDroppedWithAWarning) {
  const std::string text = std::string(kSmall) + "0.06 0.4 -0.";
  const LogReadResult r = ParseLog(text, "flight.log");
  EXPECT_EQ(r.data.size(), 3u);
  ASSERT_EQ(r.report.warnings.size(), 1u);
  EXPECT_EQ(r.report.warnings[0].line, 9u);
  EXPECT_NE(r.report.warnings[0].message.find("cut-off last line dropped"), std::string::npos);
  EXPECT_NE(r.report.warnings[0].message.find("expected 5 fields, found 3"), std::string::npos);
}

TEST(LogReader, CompleteLastLineWithoutNewlineIsKept) {
  const std::string text = std::string(kSmall) + "0.06 0.4 1 2 3";
  const LogReadResult r = ParseLog(text, "flight.log");
  EXPECT_EQ(r.data.size(), 4u);
  EXPECT_TRUE(r.report.warnings.empty());
}

TEST(LogReader, HeaderErrors) {
  EXPECT_EQ(ErrorOf("# crossid-log 2\n0 1\n"),
            "flight.log:1: unsupported log version \"2\" (this crossid reads version 1)");
  EXPECT_EQ(ErrorOf("# columns: t a a\n0 1 2\n"), "flight.log:1: column a is named twice (columns 2 and 3)");
  EXPECT_EQ(ErrorOf("# columns: x y\n0 1\n"),
            "flight.log:1: \"# columns:\" has no t column: every sample needs a time");
  EXPECT_EQ(ErrorOf("# columns:\n0 1\n"), "flight.log:1: \"# columns:\" names no columns");
  EXPECT_EQ(ErrorOf("# columns: t a\n# columns: t b\n0 1\n"),
            "flight.log:2: a second \"# columns:\" line (the first is line 1)");
  EXPECT_EQ(ErrorOf("# columns: t a\n0 1\n# columns: t a\n"),
            "flight.log:3: a second \"# columns:\" line (the first is line 1)");
  std::string headerless;
  for (int k = 0; k < 25; ++k) headerless += std::to_string(k) + " ";
  EXPECT_EQ(
      ErrorOf(headerless + "\n# columns: t a\n"),
      "flight.log:2: \"# columns:\" after the first data line: the header must come before the samples");
  EXPECT_EQ(ErrorOf("# rate_hz: fast\n# columns: t\n0\n"),
            "flight.log:1: rate_hz must be a positive number, found \"fast\"");
  EXPECT_EQ(ErrorOf("# rate_hz: -50\n# columns: t\n0\n"),
            "flight.log:1: rate_hz must be a positive number, found \"-50\"");
  EXPECT_EQ(ErrorOf("# gyro_mode: sport\n# columns: t\n0\n"),
            "flight.log:1: gyro_mode must be hover or cruise, found \"sport\"");
  EXPECT_EQ(ErrorOf(std::string("# note: a\0b\n# columns: t\n0\n", 24)),
            "flight.log:1: binary data (NUL bytes): not a crossid text log");
}

TEST(LogReader, MissingFileAndFolder) {
  test::TempDir dir;
  try {
    ReadLog(dir.File("none.log"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), dir.File("none.log") + ": cannot open: No such file or directory");
  }
  try {
    ReadLog(dir.path());
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), dir.path() + ": is a folder, not a log file");
  }
}

TEST(LogReader, FileReadMatchesMemoryParseAcrossChunkBoundaries) {
  // Over 3 MiB, so lines straddle the reader's 1 MiB chunks.
  std::string text = "# crossid-log 1\n# rate_hz: 100\n# columns: t a b c\n";
  for (int i = 0; i < 120000; ++i) {
    text +=
        std::to_string(i * 0.01) + " " + std::to_string(i * 0.5) + " -" + std::to_string(i) + ".125 1e-3\n";
  }
  test::TempDir dir;
  test::WriteText(dir.File("big.log"), text);
  const LogReadResult a = ReadLog(dir.File("big.log"));
  const LogReadResult b = ParseLog(text, dir.File("big.log"));
  EXPECT_EQ(a.data, b.data);
  ASSERT_EQ(a.data.size(), 120000u);
  EXPECT_EQ(a.data.Get("b")[119999], -119999.125);
  EXPECT_EQ(a.data.Get("c")[5], 1e-3);
  // Memory: the parsed doubles, reserved once from the first MiB's lines per byte (a tenth more;
  // here the first lines are the shortest, as the numbers grow: 15 % more in all), and nothing
  // more; memory parsing reserves from the exact line count.
  const std::size_t doubles = 4 * (a.report.lines + 1);
  EXPECT_LE(a.data.StorageBytes(),
            static_cast<std::size_t>(1.2 * static_cast<double>(doubles * sizeof(double))));
  EXPECT_LE(b.data.StorageBytes(), doubles * sizeof(double));
}

TEST(LogReader, ColumnsGrowWhenLaterLinesAreShorter) {
  // The first MiB of long lines makes the reader reserve for few samples; the short lines after
  // it are four times as many per byte: the columns grow, and the file reads as the memory parse.
  std::string text = "# crossid-log 1\n# rate_hz: 100\n# columns: t a\n";
  int i = 0;
  while (text.size() < (std::size_t{3} << 19)) {
    text += std::to_string(i * 0.01) + " 0.12345678901234567890123456789012345678901234567890" + "\n";
    ++i;
  }
  const int first = i;
  for (; i < first + 200000; ++i) text += std::to_string(i) + " 1\n";
  test::TempDir dir;
  test::WriteText(dir.File("grow.log"), text);
  const LogReadResult a = ReadLog(dir.File("grow.log"));
  const LogReadResult b = ParseLog(text, dir.File("grow.log"));
  EXPECT_EQ(a.data, b.data);
  ASSERT_EQ(a.data.size(), static_cast<std::size_t>(i));
  EXPECT_EQ(a.data.Get("a")[static_cast<std::size_t>(i) - 1], 1.0);
}

TEST(LogReader, BlankLinesDoNotSizeTheColumns) {
  // 2 MiB of blank lines, then two samples of 200 columns: the columns are reserved for what the
  // bytes can hold as samples (a line per byte would reserve 800 MB here), not per line.
  std::string text = "# crossid-log 1\n# rate_hz: 100\n# columns: t";
  for (int c = 1; c < 200; ++c) text += " c" + std::to_string(c);
  text += "\n" + std::string(std::size_t{2} << 20, '\n');
  for (int k = 0; k < 2; ++k) {
    text += std::to_string(k * 0.01);
    for (int c = 1; c < 200; ++c) text += " 1";
    text += "\n";
  }
  test::TempDir dir;
  test::WriteText(dir.File("blank.log"), text);
  const LogReadResult a = ReadLog(dir.File("blank.log"));
  ASSERT_EQ(a.data.size(), 2u);
  // At most the file's bytes / (2 x 200 columns) samples per column: 200 x 5.3 k x 8 B = 8.4 MB.
  EXPECT_LE(a.data.StorageBytes(), 200u * (text.size() / 400 + 1) * sizeof(double));
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// Seeded random corruption of a valid log: the reader either reads it or throws a
// crossid::Error naming the file; it never crashes (run under ASan + UBSan in test.sh).
TEST(LogReader, RandomCorruptionNeverCrashes) {
  std::mt19937 rng(1234);
  const std::string base = std::string(kSmall) + "0.06 0.4 1 2 3\n0.08 0.5 1 2 3\n";
  int errors = 0, reads = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string s = base;
    const int edits = 1 + static_cast<int>(rng() % 6);
    for (int e = 0; e < edits; ++e) {
      const std::size_t pos = rng() % s.size();
      switch (rng() % 4) {
        case 0:
          s[pos] = static_cast<char>(rng() % 256);
          break;  // flip a byte
        case 1:
          s.erase(pos, 1 + rng() % 8);
          break;  // drop bytes
        case 2:
          s.insert(pos, std::string(1 + rng() % 4, static_cast<char>(rng() % 256)));
          break;
        case 3:
          s.resize(pos);
          break;  // truncate
      }
      if (s.empty()) s = "x";
    }
    LogReadOptions opt;
    opt.skip_bad_lines = (i % 2) == 0;
    try {
      const LogReadResult r = ParseLog(s, "fuzz.log", opt);
      ++reads;
      for (const auto& c : r.data.channels()) ASSERT_EQ(c.values.size(), r.data.size());
      for (std::size_t k = 1; k < r.data.size(); ++k) ASSERT_GT(r.data.t()[k], r.data.t()[k - 1]);
    } catch (const Error& e) {
      ++errors;
      ASSERT_EQ(std::string(e.what()).rfind("fuzz.log", 0), 0u) << e.what();
    }
  }
  EXPECT_GT(errors, 100);
  EXPECT_GT(reads, 100);
}

}  // namespace
}  // namespace crossid
