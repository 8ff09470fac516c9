#include "dataset/dataset.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "common/error.h"
#include "dataset/channels.h"
#include "dataset/summary.h"
#include "dataset/timing.h"

namespace crossid {
namespace {

Dataset Uniform(std::size_t n, double rate) {
  Dataset d("test.log");
  for (std::size_t i = 0; i < n; ++i) d.mutable_t().push_back(static_cast<double>(i) / rate);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<double>(i);
  d.AddChannel("phi", x);
  return d;
}

TEST(Dataset, ChannelsByNameWithUnits) {
  Dataset d = Uniform(10, 50);
  EXPECT_TRUE(d.Has("phi"));
  EXPECT_TRUE(d.Has("t"));
  EXPECT_FALSE(d.Has("theta"));
  EXPECT_EQ(d.Get("phi")[3], 3.0);
  EXPECT_EQ(ChannelUnit("phi"), "rad");
  EXPECT_EQ(ChannelUnit("acz"), "m/s^2");
  EXPECT_EQ(ChannelUnit("mystery"), "");
  EXPECT_EQ(DefaultColumns().size(), 25u);
  try {
    d.Get("theta");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "test.log: no channel theta (the log has: t phi)");
  }
  EXPECT_THROW(d.AddChannel("phi", std::vector<double>(10)), Error);
  EXPECT_THROW(d.AddChannel("q", std::vector<double>(9)), Error);
}

TEST(Dataset, SliceKeepsClosedRange) {
  Dataset d = Uniform(101, 50);  // t = 0 .. 2 s
  Dataset s = d.Slice(0.5, 1.0);
  ASSERT_EQ(s.size(), 26u);
  EXPECT_DOUBLE_EQ(s.t().front(), 0.5);
  EXPECT_DOUBLE_EQ(s.t().back(), 1.0);
  EXPECT_EQ(s.Get("phi").front(), 25.0);
  EXPECT_THROW(d.Slice(1.0, 0.5), Error);
  EXPECT_THROW(d.Slice(5.0, 6.0), Error);
}

TEST(Samples, BorrowedMemoryIsReadInPlaceAndReleasedWithTheLastReference) {
  // An owner whose deleter counts: the memory is someone else's (a NumPy array in the module).
  auto values = std::make_shared<std::vector<double>>(std::vector<double>{1, 2, 3, 4, 5});
  int released = 0;
  {
    const std::shared_ptr<const void> owner(values.get(), [&released, values](const void*) { ++released; });
    const Samples s = Samples::Borrow(*values, owner);
    EXPECT_EQ(s.data(), values->data());  // no copy
    EXPECT_TRUE(s.IsShared());
    EXPECT_EQ(s.StorageBytes(), 5 * sizeof(double));
    Samples sub = s.Sub(1, 3);  // a range of it: still its memory
    EXPECT_EQ(sub.data(), values->data() + 1);
    EXPECT_EQ(sub.size(), 3u);
    EXPECT_EQ(sub, (std::vector<double>{2, 3, 4}));
    EXPECT_EQ(s.Sub(4, 99).size(), 1u);  // clamped to the samples there are
    EXPECT_TRUE(s.Sub(9, 2).empty());
    // A write copies first: the borrowed memory never changes.
    sub.Mutable()[0] = 20;
    EXPECT_EQ((*values)[1], 2.0);
    EXPECT_EQ(sub, (std::vector<double>{20, 3, 4}));
    EXPECT_FALSE(sub.IsShared());
    EXPECT_EQ(released, 0);
  }
  EXPECT_EQ(released, 1);  // once, when the last samples referring to it went
}

TEST(Samples, CopiesShareUntilOneIsWritten) {
  Samples a(std::vector<double>{1, 2, 3});
  EXPECT_FALSE(a.IsShared());
  const double* before = a.data();
  EXPECT_EQ(a.Mutable().data(), before);  // alone: written in place
  Samples b = a;
  EXPECT_EQ(b.data(), a.data());
  EXPECT_TRUE(a.IsShared());
  b.Mutable().push_back(4);  // shared: b copies, a is untouched
  EXPECT_NE(b.data(), a.data());
  EXPECT_EQ(a, (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(b, (std::vector<double>{1, 2, 3, 4}));
  // A range keeps the whole vector alive and makes it shared.
  Samples whole(std::vector<double>{5, 6, 7});
  const Samples tail = whole.Sub(1, 2);
  whole.Mutable()[1] = 60;
  EXPECT_EQ(tail, (std::vector<double>{6, 7}));
  EXPECT_EQ(whole, (std::vector<double>{5, 60, 7}));
  // NaN equals nothing, as in a vector.
  EXPECT_FALSE(Samples({std::nan("")}) == Samples({std::nan("")}));
  EXPECT_EQ(Samples(), std::vector<double>{});
}

TEST(Samples, GrownThroughMutableTheyAreReadWhereTheVectorNowIsAndMovedOrCopiedSo) {
  Samples s;
  for (int i = 0; i < 1000; ++i) s.Mutable().push_back(i);  // the vector moves as it grows
  EXPECT_EQ(s.size(), 1000u);
  EXPECT_EQ(s.back(), 999.0);
  Samples moved = std::move(s);
  EXPECT_EQ(moved.size(), 1000u);
  EXPECT_EQ(moved[500], 500.0);
  EXPECT_TRUE(s.empty());  // NOLINT(bugprone-use-after-move): a moved-from Samples is empty
  const Samples copy = moved;
  EXPECT_EQ(copy.data(), moved.data());
  moved.Mutable().resize(3);  // shared: copied first, the copy keeps its 1000
  EXPECT_EQ(moved.size(), 3u);
  EXPECT_EQ(copy.size(), 1000u);
  EXPECT_EQ(copy[999], 999.0);
  Samples assigned;
  assigned = copy;
  EXPECT_EQ(assigned.data(), copy.data());
  assigned = std::move(moved);
  EXPECT_EQ(assigned, (std::vector<double>{0, 1, 2}));
}

TEST(Dataset, CopiesAndCutsShareTheSamplesAndAWriteCopiesThemFirst) {
  Dataset d = Uniform(101, 50);
  const Dataset copy = d;
  EXPECT_EQ(copy.Get("phi").data(), d.Get("phi").data());
  EXPECT_EQ(copy.t().data(), d.t().data());
  const Dataset cut = d.Slice(0.5, 1.0);
  EXPECT_EQ(cut.Get("phi").data(), d.Get("phi").data() + 25);
  EXPECT_EQ(cut.t().data(), d.t().data() + 25);
  d.GetMutable("phi")[25] = -1;
  d.mutable_t()[0] = -5;
  EXPECT_EQ(copy.Get("phi")[25], 25.0);
  EXPECT_EQ(cut.Get("phi")[0], 25.0);
  EXPECT_EQ(copy.t()[0], 0.0);
  EXPECT_EQ(d.Get("phi")[25], -1.0);
  // Take moves a channel out without a copy.
  Dataset e = copy;
  const double* phi = e.Get("phi").data();
  const Samples taken = e.Take("phi");
  EXPECT_EQ(taken.data(), phi);
  EXPECT_TRUE(e.Get("phi").empty());
}

TEST(Dataset, NominalRateFromMetadataOrMedian) {
  Dataset d = Uniform(50, 100);
  EXPECT_NEAR(d.NominalRate(), 100.0, 1e-9);
  d.metadata().Set("rate_hz", "50");
  EXPECT_EQ(d.NominalRate(), 50.0);
}

// MedianStep is the exact (upper) median of the steps, as a sort gives it: when most steps are equal
// (its fast path), when they all differ (its fallback), for odd and even counts and ties across the
// median.
TEST(Dataset, MedianStepIsTheSortedMedian) {
  std::mt19937 rng(3);
  const auto sorted_median = [](const std::vector<double>& t) {
    std::vector<double> dt;
    for (std::size_t i = 1; i < t.size(); ++i) dt.push_back(t[i] - t[i - 1]);
    std::sort(dt.begin(), dt.end());
    return dt[dt.size() / 2];
  };
  EXPECT_EQ(MedianStep(std::vector<double>{}), 0.0);
  EXPECT_EQ(MedianStep(std::vector<double>{1.0}), 0.0);
  EXPECT_EQ(MedianStep(std::vector<double>{0.0, 0.25}), 0.25);
  EXPECT_EQ(MedianStep(std::vector<double>{0.0, 1.0, 3.0}), 2.0);  // steps 1, 2: the upper one
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = 2 + rng() % 5000;
    const int kind = trial % 3;  // a clock with rare jitter, two rates half and half, all distinct
    std::vector<double> t{0.0};
    for (std::size_t i = 1; i < n; ++i) {
      double step = 0.001;
      if (kind == 0 && rng() % 50 == 0) step = 0.0005 * static_cast<double>(1 + rng() % 4);
      if (kind == 1) step = rng() % 2 ? 0.001 : 0.002;
      if (kind == 2) step = 0.001 + 1e-9 * static_cast<double>(rng() % 100000);
      t.push_back(t.back() + step);
    }
    ASSERT_EQ(MedianStep(t), sorted_median(t)) << "trial " << trial << ", " << n << " times";
  }
}

TEST(Dataset, ParseTimeRange) {
  EXPECT_EQ(ParseTimeRange("12:58.5"), std::make_pair(12.0, 58.5));
  EXPECT_TRUE(std::isinf(ParseTimeRange(":3").first));
  EXPECT_TRUE(std::isinf(ParseTimeRange("3:").second));
  for (const char* bad : {"12", "a:b", "5:1", "1:2:3", "1:1"})
    EXPECT_THROW(ParseTimeRange(bad), Error) << bad;
}

TEST(Timing, CleanLogHasNoEvents) {
  const TimingReport r = AnalyseTiming(Uniform(500, 50));
  EXPECT_EQ(r.gap_count, 0u);
  EXPECT_EQ(r.jitter_count, 0u);
  EXPECT_NEAR(r.measured_rate_hz, 50.0, 1e-6);
  EXPECT_LT(r.jitter_max, 1e-12);
}

TEST(Timing, GapsAndJitterAreFound) {
  Dataset d("g.log");
  d.metadata().Set("rate_hz", "50");
  // 0, .02, .04, [gap of 3 periods] .10, .12, [jitter .005] .125, .14
  for (double t : {0.0, 0.02, 0.04, 0.10, 0.12, 0.125, 0.14, 0.16}) d.mutable_t().push_back(t);
  const TimingReport r = AnalyseTiming(d);
  EXPECT_EQ(r.gap_count, 1u);
  EXPECT_EQ(r.missing_samples, 2u);
  EXPECT_EQ(r.jitter_count, 1u);
  ASSERT_EQ(r.events.size(), 2u);
  EXPECT_EQ(r.events[0].kind, TimingEvent::Kind::kGap);
  EXPECT_DOUBLE_EQ(r.events[0].t, 0.10);
  EXPECT_EQ(r.events[1].kind, TimingEvent::Kind::kJitter);
  EXPECT_DOUBLE_EQ(r.events[1].t, 0.125);
  EXPECT_NEAR(r.jitter_max, 0.015, 1e-12);
}

TEST(Timing, RateMetadataMismatchIsFlagged) {
  Dataset d = Uniform(100, 100);
  d.metadata().Set("rate_hz", "50");
  EXPECT_TRUE(AnalyseTiming(d).rate_mismatch);
}

// One summary for info, view and validate's relative limit: finite samples only, hand-computed values.
TEST(ChannelSummary, FiniteSamplesOnly) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> v{1, 3, nan, -2, std::numeric_limits<double>::infinity(), 4};
  const ChannelSummary s = Summarise(v);
  EXPECT_EQ(s.finite, 4u);
  EXPECT_EQ(s.missing, 2u);
  EXPECT_EQ(s.min, -2);
  EXPECT_EQ(s.max, 4);
  EXPECT_EQ(s.Range(), 6);
  EXPECT_DOUBLE_EQ(s.mean, 1.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt((0.25 + 2.25 + 12.25 + 6.25) / 4));
  const ChannelSummary one = Summarise(std::vector<double>{7});
  EXPECT_TRUE(std::isnan(one.std));
  const ChannelSummary none = Summarise(std::vector<double>{nan});
  EXPECT_TRUE(std::isnan(none.min));
  EXPECT_EQ(none.Range(), 0);
}

}  // namespace
}  // namespace crossid
