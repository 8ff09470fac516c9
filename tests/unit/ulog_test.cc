// The ULog reader and ulog2csv writer on small logs written here byte by byte: nested types
// with padding, char arrays, 64-bit integers at their extremes, info and multi-part info,
// corrupt messages. The expected text is pyulog 1.2.3's, worked out from its code
// (pyulog/core.py, ulog2csv.py) and checked against it on the real logs (UlogCsvEqualsPyulog).
#include "ulog/ulog.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

#include "common/error.h"

namespace crossid {
namespace {

class UlogWriter {
 public:
  UlogWriter() {
    b_ = std::string("ULog\x01\x12\x35\x01", 8);
    Put<std::uint64_t>(b_, 1000);
  }
  void Msg(char type, const std::string& body) {
    Put<std::uint16_t>(b_, static_cast<std::uint16_t>(body.size()));
    b_ += type;
    b_ += body;
  }
  void Info(const std::string& key, const std::string& value) { Msg('I', Key(key) + value); }
  void Multi(bool continued, const std::string& key, const std::string& value) {
    std::string body(1, continued ? '\x01' : '\x00');  // built in steps: GCC 12's -Wrestrict misfires
    body += Key(key);
    body += value;
    Msg('M', body);
  }
  void Subscribe(int msg_id, const std::string& topic, int multi = 0) {
    std::string s(1, static_cast<char>(multi));
    Put<std::uint16_t>(s, static_cast<std::uint16_t>(msg_id));
    Msg('A', s + topic);
  }
  void Data(int msg_id, const std::string& payload) {
    std::string s;
    Put<std::uint16_t>(s, static_cast<std::uint16_t>(msg_id));
    Msg('D', s + payload);
  }
  template <typename T>
  static void Put(std::string& s, T v) {
    s.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  const std::string& bytes() const { return b_; }

 private:
  static std::string Key(const std::string& k) { return std::string(1, static_cast<char>(k.size())) + k; }
  std::string b_;
};

TEST(UlogCsv, NestedPaddingCharArraysAndSixtyFourBitIntegersAsPyulogWritesThem) {
  UlogWriter w;
  w.Msg('F', "vec:float x;uint8_t[3] _padding0;bool ok;");
  w.Msg('F',
        "probe:uint64_t timestamp;int64_t big;uint64_t huge;char[6] name;vec v;char c;uint8_t[2] _padding1;");
  w.Subscribe(3, "probe");
  for (int row = 0; row < 2; ++row) {
    std::string p;
    UlogWriter::Put<std::uint64_t>(p, 2000 + static_cast<std::uint64_t>(row));
    UlogWriter::Put<std::int64_t>(
        p, row == 0 ? std::numeric_limits<std::int64_t>::max() : std::numeric_limits<std::int64_t>::min());
    UlogWriter::Put<std::uint64_t>(
        p, row == 0 ? (std::uint64_t{1} << 63) : std::numeric_limits<std::uint64_t>::max());
    p += row == 0 ? std::string("abc\0zz", 6) : std::string("abcdef", 6);
    UlogWriter::Put<float>(p, row == 0 ? 0.1f : 3.0f);
    p += std::string("\x07\x08\x09", 3);  // nested padding: pyulog keeps it
    p += static_cast<char>(1);
    p += static_cast<char>(-5);  // a single char is an int8
    // trailing top-level padding (2 bytes) not logged
    w.Data(3, p);
  }
  const UlogFile u = ParseUlog(w.bytes(), "probe.ulg", true);
  const UlogTopic* t = u.Find("probe");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->Rows(), 2u);
  EXPECT_EQ(t->min_message_size, 8u + 8 + 8 + 6 + 4 + 3 + 1 + 1);
  EXPECT_EQ(UlogTopicCsv(*t),
            "timestamp,big,huge,name,v.x,v._padding0[0],v._padding0[1],v._padding0[2],v.ok,c\n"
            "2000,9223372036854775807,9223372036854775808,abc,0.1,7,8,9,1,-5\n"
            "2001,-9223372036854775808,18446744073709551615,abcdef,3.0,7,8,9,1,-5\n");
  EXPECT_TRUE(u.warnings.empty());
}

TEST(UlogInfo, BinaryValuesAreHexAndMultiPartInfoJoinsAsPyulogDoes) {
  UlogWriter w;
  w.Info("char[9] ver_hw", std::string("FMU_V5\0\0\0", 9));
  w.Info("uint8_t[4] key", std::string("\x00\xff\x1b\x41", 4));
  w.Info("int32_t ver_sw_release", std::string("\x01\x02\x03\x04", 4));
  w.Info("uint64_t huge", std::string("\xff\xff\xff\xff\xff\xff\xff\xff", 8));
  w.Multi(false, "char[3] perf", "abc");
  w.Multi(true, "char[3] perf", "def");
  w.Multi(false, "char[2] perf", "gh");
  const UlogFile u = ParseUlog(w.bytes(), "info.ulg");
  EXPECT_EQ(u.info.at("ver_hw"), "FMU_V5");
  EXPECT_EQ(u.info.at("key"), "<4 bytes> 00ff1b41");
  EXPECT_EQ(u.info.at("ver_sw_release"), "67305985");
  EXPECT_EQ(u.info.at("huge"), "18446744073709551615");
  ASSERT_EQ(u.info_multiple.at("perf").size(), 2u);  // a continued part joins the sequence before it
  EXPECT_EQ(u.info_multiple.at("perf")[0], (std::vector<std::string>{"abc", "def"}));
  EXPECT_EQ(u.info_multiple.at("perf")[1], (std::vector<std::string>{"gh"}));
  EXPECT_EQ(u.info.count("perf"), 0u);
}

TEST(UlogData, MessagesOfTheWrongSizeAreSkippedAndCountedAsPyulogSkipsThem) {
  UlogWriter w;
  w.Msg('F', "t:uint64_t timestamp;float x;");
  w.Subscribe(1, "t");
  std::string ok;
  UlogWriter::Put<std::uint64_t>(ok, 5);
  UlogWriter::Put<float>(ok, 1.5f);
  w.Data(1, ok);
  w.Data(1, ok.substr(0, 9));  // too short
  w.Data(1, ok + "xxxx");      // too long
  w.Data(1, ok);
  const UlogFile u = ParseUlog(w.bytes(), "c.ulg", true);
  EXPECT_EQ(u.Find("t")->Rows(), 2u);
  EXPECT_EQ(u.Find("t")->corrupt_messages, 2u);
  EXPECT_EQ(u.corrupt_messages, 2u);
  ASSERT_EQ(u.warnings.size(), 1u);
  EXPECT_NE(u.warnings[0].find("2 data messages of the wrong size skipped as corrupt (the first at byte "),
            std::string::npos)
      << u.warnings[0];
  EXPECT_EQ(UlogTopicCsv(*u.Find("t")), "timestamp,x\n5,1.5\n5,1.5\n");
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// A format larger than a ULog message can be (its size is a uint16) is refused where it is declared,
// before it sizes anything: a 180-byte file declaring float[10000000] ran out of memory (issue 34).
TEST(UlogFormats, AnArrayNoMessageCouldHoldIsRefusedBeforeItSizesMemory) {
  for (const std::string& decl : {std::string("t:uint64_t timestamp;float[10000000] x;"),
                                  std::string("t:uint64_t timestamp;float[99999999999999999999] x;"),
                                  std::string("big:float[10000] a;float[10000] b;")}) {
    UlogWriter w;
    w.Msg('F', decl);
    if (decl.rfind("big:", 0) == 0) w.Msg('F', "t:uint64_t timestamp;big[2] x;");
    w.Subscribe(0, "t");
    try {
      ParseUlog(w.bytes(), "hostile.ulg");
      ADD_FAILURE() << "accepted " << decl;
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("hostile.ulg: byte "), std::string::npos) << m;
      EXPECT_NE(m.find("65535 bytes"), std::string::npos) << m;
    }
  }
  // The largest a message holds is read as before.
  UlogWriter w;
  w.Msg('F', "t:uint64_t timestamp;uint8_t[65000] x;");
  w.Subscribe(0, "t");
  EXPECT_NO_THROW(ParseUlog(w.bytes(), "big.ulg"));
}

}  // namespace
}  // namespace crossid
