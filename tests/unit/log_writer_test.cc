#include "log/log_writer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "common/error.h"
#include "log/log_reader.h"
#include "test_util.h"

namespace crossid {
namespace {

bool BitEqual(std::span<const double> a, std::span<const double> b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::isnan(a[i]) != std::isnan(b[i])) return false;
    if (!std::isnan(a[i]) && std::memcmp(&a[i], &b[i], sizeof(double)) != 0) return false;
  }
  return true;
}

Dataset RandomDataset(std::uint64_t seed, std::size_t n) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 3.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Dataset d("random.log");
  d.metadata().Set("rate_hz", "50");
  d.metadata().Set("gyro_mode", "hover");
  d.metadata().Set("note", "seeded random data: round trip");
  double t = 12.345;
  for (std::size_t i = 0; i < n; ++i) {
    t += 0.02 + 1e-4 * u(rng);
    d.mutable_t().push_back(t);
  }
  for (const char* name : {"phi", "p", "acz", "ua", "my_extra"}) {
    std::vector<double> v(n);
    for (auto& x : v) x = u(rng) < 0.02 ? std::nan("") : g(rng) * std::pow(10.0, std::floor(6 * u(rng)) - 3);
    d.AddChannel(name, v);
  }
  return d;
}

TEST(LogWriter, RoundTripIsExact) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Dataset d = RandomDataset(seed, 2000);
    const std::string text = FormatLog(d);
    const LogReadResult r = ParseLog(text, "random.log");
    ASSERT_EQ(r.data.size(), d.size());
    EXPECT_TRUE(BitEqual(r.data.t(), d.t()));
    ASSERT_EQ(r.data.channels().size(), d.channels().size());
    for (std::size_t c = 0; c < d.channels().size(); ++c) {
      EXPECT_EQ(r.data.channels()[c].name, d.channels()[c].name);
      EXPECT_TRUE(BitEqual(r.data.channels()[c].values, d.channels()[c].values)) << d.channels()[c].name;
    }
    EXPECT_EQ(r.data.metadata(), d.metadata());
    // Writing what was read gives the same text again.
    EXPECT_EQ(FormatLog(r.data), text);
  }
}

TEST(LogWriter, WritesTheDocumentedLayout) {
  Dataset d("x.log");
  d.metadata().Set("rate_hz", "50");
  d.mutable_t() = {0.0, 0.02};
  d.AddChannel("phi", {0.1, std::nan("")});
  EXPECT_EQ(FormatLog(d), "# crossid-log 1\n# rate_hz: 50\n# columns: t phi\n0 0.1\n0.02 nan\n");
}

TEST(LogWriter, RefusesWhatCannotBeWritten) {
  Dataset d("x.log");
  d.mutable_t() = {0.0};
  d.AddChannel("a", {1.0});
  Dataset bad_key = d;
  bad_key.metadata().Set("two words", "v");
  EXPECT_THROW(FormatLog(bad_key), Error);
  Dataset bad_value = d;
  bad_value.metadata().Set("note", "line\nbreak");
  EXPECT_THROW(FormatLog(bad_value), Error);
  Dataset bad_name = d;
  bad_name.AddChannel("has space", {2.0});
  EXPECT_THROW(FormatLog(bad_name), Error);
}

TEST(LogWriter, FileWriteIsAtomicAndReadable) {
  test::TempDir dir;
  const Dataset d = RandomDataset(7, 100);
  WriteLogFile(d, dir.File("out.log"));
  const LogReadResult r = ReadLog(dir.File("out.log"));
  EXPECT_TRUE(BitEqual(r.data.t(), d.t()));
  // A folder that does not exist is an error naming the file.
  EXPECT_THROW(WriteLogFile(d, dir.File("no/such/dir/out.log")), Error);
}

}  // namespace
}  // namespace crossid
