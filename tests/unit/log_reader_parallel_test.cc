// The log reader's parts (LogReadOptions::parallel_min_bytes, read_threads): a file read by
// several threads gives what one thread gives, data, report and errors alike, whatever the parts
// hold; and the columns not asked for, skipped sixteen bytes at a time, are counted as a full
// read counts them.
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "common/error.h"
#include "log/log_reader.h"
#include "test_util.h"

namespace crossid {
namespace {

// Every byte of the file read in parts (small parts: the reader's rule asks for 16 MiB).
LogReadOptions InParts(std::size_t threads, LogReadOptions o = {}) {
  o.parallel_min_bytes = 1;
  o.read_threads = threads;
  return o;
}

// What a read gives: its data and report, or its error's message.
struct Outcome {
  Dataset data;
  std::size_t lines = 0, data_lines = 0, skipped_count = 0;
  std::vector<std::string> issues;  // "skipped LINE: message" and "warning LINE: message"
  std::string error;
};

template <typename Read>
Outcome OutcomeOf(const Read& read) {
  Outcome o;
  try {
    const LogReadResult r = read();
    o.data = r.data;
    o.lines = r.report.lines;
    o.data_lines = r.report.data_lines;
    o.skipped_count = r.report.skipped_count;
    for (const LogLineIssue& i : r.report.skipped)
      o.issues.push_back("skipped " + std::to_string(i.line) + ": " + i.message);
    for (const LogLineIssue& i : r.report.warnings)
      o.issues.push_back("warning " + std::to_string(i.line) + ": " + i.message);
  } catch (const Error& e) {
    o.error = e.what();
  }
  return o;
}

// A field as loggers write them: integers, decimals, exponents, a long double's 17 digits.
std::string Field(std::mt19937& rng) {
  std::uniform_int_distribution<int> kind(0, 4), digits(0, 99999);
  switch (kind(rng)) {
    case 0:
      return "0";
    case 1:
      return std::to_string(digits(rng));
    case 2:
      return "-" + std::to_string(digits(rng)) + "." + std::to_string(digits(rng));
    case 3:
      return std::to_string(digits(rng)) + "e-" + std::to_string(digits(rng) % 9);
    default:
      return "0." + std::to_string(digits(rng)) + std::to_string(digits(rng)) + std::to_string(digits(rng)) +
             std::to_string(digits(rng));
  }
}

// Separators: one space mostly, sometimes runs of spaces, tabs and a CR before the newline.
std::string Separator(std::mt19937& rng) {
  std::uniform_int_distribution<int> kind(0, 9);
  switch (kind(rng)) {
    case 0:
      return "\t";
    case 1:
      return "  \t ";
    case 2:
      return std::string(17, ' ');  // a run longer than one 16-byte block
    default:
      return " ";
  }
}

constexpr int kColumns = 9;

// A log of `lines` samples of kColumns columns, t increasing; `edit` may change each data line.
template <typename Edit>
std::string MakeLog(int lines, unsigned seed, const Edit& edit) {
  std::mt19937 rng(seed);
  std::string text = "# crossid-log 1\n# rate_hz: 100\n# columns: t a b c d e f g h\n";
  for (int i = 0; i < lines; ++i) {
    std::string line = std::to_string(i) + ".5";
    for (int c = 1; c < kColumns; ++c) line += Separator(rng) + Field(rng);
    if (rng() % 7 == 0) line = "  " + line + " \r";
    text += edit(i, line) + "\n";
  }
  return text;
}

std::string Same(int, const std::string& line) { return line; }

// The file read in 2, 3 and 5 parts against the text parsed in memory by one thread, with all the
// columns and with two of them.
void ExpectReadsAgree(const std::string& text, LogReadOptions base = {}) {
  test::TempDir dir;
  const std::string path = dir.File("flight.log");
  test::WriteText(path, text);
  for (const std::vector<std::string>& columns : {std::vector<std::string>{}, {"c", "g"}}) {
    base.columns = columns;
    const Outcome one = OutcomeOf([&] { return ParseLog(text, path, base); });
    for (std::size_t threads : {2u, 3u, 5u}) {
      SCOPED_TRACE(testing::Message() << threads << " threads, " << columns.size() << " columns asked for");
      const Outcome parts = OutcomeOf([&] { return ReadLog(path, InParts(threads, base)); });
      EXPECT_EQ(parts.error, one.error);
      EXPECT_EQ(parts.data, one.data);
      EXPECT_EQ(parts.lines, one.lines);
      EXPECT_EQ(parts.data_lines, one.data_lines);
      EXPECT_EQ(parts.skipped_count, one.skipped_count);
      EXPECT_EQ(parts.issues, one.issues);
    }
  }
}

TEST(LogReaderParts, CleanLogAsOneThreadReadsIt) {
  const std::string text = MakeLog(3000, 1, Same);
  ExpectReadsAgree(text);
  // and that is the log's content (not two equal wrong reads)
  const LogReadResult r = ReadLog(
      [&] {
        static test::TempDir dir;
        test::WriteText(dir.File("a.log"), text);
        return dir.File("a.log");
      }(),
      InParts(3));
  ASSERT_EQ(r.data.size(), 3000u);
  EXPECT_EQ(r.data.t()[2999], 2999.5);
  EXPECT_EQ(r.report.lines, 3003u);
}

TEST(LogReaderParts, HeaderLinesAndBlankLinesAfterTheData) {
  ExpectReadsAgree(MakeLog(3000, 2, [](int i, const std::string& l) {
    if (i == 2100) return "# note: the battery was changed here\n" + l;
    if (i % 500 == 7) return "\n  \n" + l;
    return l;
  }));
  // a second "# columns:" late in the file: the one-thread error, with its line
  ExpectReadsAgree(MakeLog(3000, 3, [](int i, const std::string& l) {
    return i == 2500 ? "# columns: t a b c d e f g h\n" + l : l;
  }));
}

TEST(LogReaderParts, MalformedLinesFailOrAreSkippedAsInOneThread) {
  const auto bad = [](int i, const std::string& l) {
    if (i == 1700) return l + " 12";                  // a field too many
    if (i == 2600) return l.substr(0, l.rfind(' '));  // one too few
    if (i == 2900) return l + "x";                    // not a number
    if (i % 211 == 5) return "-" + l;                 // t goes back
    return l;
  };
  const std::string text = MakeLog(3000, 4, bad);
  ExpectReadsAgree(text);  // the first bad line's error
  LogReadOptions skip;
  skip.skip_bad_lines = true;
  ExpectReadsAgree(text, skip);  // every bad line skipped and listed, in order
  // From line 1500 on, the clock set back by 1000 s: the parts in the stretch it repeats are in
  // order within themselves but not after the part before them.
  const auto set_back = [](int i, const std::string& l) {
    return i < 1500 ? l : std::to_string(i - 1000) + l.substr(l.find('.'));
  };
  ExpectReadsAgree(MakeLog(3000, 9, set_back));
  ExpectReadsAgree(MakeLog(3000, 9, set_back), skip);
  // A time that does not increase at any line: some of them fall on the parts' boundaries.
  ExpectReadsAgree(MakeLog(3000, 5, [](int i, const std::string& l) { return i % 97 == 0 ? "1" + l : l; }),
                   skip);
}

TEST(LogReaderParts, CutOffLastLineAndOverlongLines) {
  std::string text = MakeLog(3000, 6, Same);
  ExpectReadsAgree(text.substr(0, text.size() - 9));  // no final newline, the last line cut
  LogReadOptions small;
  small.max_line_bytes = 200;
  small.skip_bad_lines = true;
  ExpectReadsAgree(
      MakeLog(3000, 7, [](int i, const std::string& l) { return i == 2222 ? l + std::string(300, ' ') : l; }),
      small);
}

// The columns not asked for are skipped in bulk: a line's field count, and so every "expected N
// fields" error, is the full read's, for lines with separators of every kind and length.
TEST(LogReaderParts, SkippedColumnsAreCountedAsAFullReadCountsThem) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 200; ++trial) {
    std::string text = "# columns: t a b c d e f g h\n";
    const int fields = kColumns + static_cast<int>(rng() % 3) - 1;  // 8, 9 or 10
    text += "0";
    for (int c = 1; c < fields; ++c) text += Separator(rng) + Field(rng);
    text += "\n";
    for (const std::vector<std::string>& columns :
         {std::vector<std::string>{"a"}, {"h"}, {"b", "e"}, {"nosuch"}}) {
      LogReadOptions o;
      o.columns = columns;
      const Outcome full = OutcomeOf([&] { return ParseLog(text, "f.log"); });
      const Outcome some = OutcomeOf([&] { return ParseLog(text, "f.log", o); });
      SCOPED_TRACE(text);
      EXPECT_EQ(some.error, full.error);
      if (full.error.empty()) {
        for (const std::string& c : columns) {
          if (full.data.Has(c)) {
            EXPECT_EQ(some.data.Get(c), full.data.Get(c));
          }
        }
      } else {
        EXPECT_NE(full.error.find("expected 9 fields, found " + std::to_string(fields)), std::string::npos);
      }
    }
  }
}

}  // namespace
}  // namespace crossid
