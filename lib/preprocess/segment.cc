#include "preprocess/segment.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "preprocess/signal.h"

namespace crossid {
namespace {

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

bool SegmentOptions::IsValid(std::string* why) const {
  if (!(window_s > 0) || !(min_duration_s >= 0) || !(merge_gap_s >= 0) || !(threshold >= 0) ||
      !(slow_window_s > 0)) {
    if (why) *why = "segment options must be positive (window, minimum duration, merge gap, threshold)";
    return false;
  }
  return true;
}

SegmentResult FindSegments(const Dataset& data, const std::string& channel, const SegmentOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  const std::string where = data.source().empty() ? "dataset" : data.source();
  const auto& x = data.Get(channel);
  for (double v : x) {
    if (std::isnan(v)) throw Error(where, fmt::format("channel {} has missing (nan) samples", channel));
  }
  const double fs = data.NominalRate();
  const std::size_t n = x.size();
  const auto half = static_cast<std::size_t>(std::max(1.0, std::round(opt.window_s * fs / 2)));
  if (n < 4 * half) throw Error(where, fmt::format("{} samples are too few to find segments", n));
  SegmentResult res;
  res.channel = channel;
  // The pilot's slow corrections (bringing the vehicle back between sweeps, holding the
  // altitude) are not excitation: take out what is slower than a sweep's first cycle by
  // subtracting a centred moving average over `slow_window_s`, then judge the rest.
  std::vector<double> fast(n);
  {
    const auto w = static_cast<std::size_t>(std::max(1.0, std::round(opt.slow_window_s * fs / 2)));
    std::vector<double> c(n + 1, 0.0);
    for (std::size_t i = 0; i < n; ++i) c[i + 1] = c[i] + x[i];
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t a = i > w ? i - w : 0, b = std::min(n, i + w + 1);
      fast[i] = x[i] - (c[b] - c[a]) / static_cast<double>(b - a);
    }
  }
  // Two passes: the hover level is the median of the quiet samples of the first pass.
  double level = Quantile(x.ToVector(), 0.5);
  std::vector<double> mrms(n);
  std::vector<bool> active(n);
  for (int pass = 0; pass < 2; ++pass) {
    // Centred moving RMS about the level, by prefix sums.
    std::vector<double> c(n + 1, 0.0);
    for (std::size_t i = 0; i < n; ++i) c[i + 1] = c[i] + fast[i] * fast[i];
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t a = i > half ? i - half : 0, b = std::min(n, i + half + 1);
      mrms[i] = std::sqrt((c[b] - c[a]) / static_cast<double>(b - a));
    }
    // Hover noise: the lower part of the moving RMS; excitation: well above it.
    res.noise_rms = Quantile(mrms, 0.10);
    const double high = Quantile(mrms, 0.98);
    res.threshold = opt.threshold > 0 ? opt.threshold : std::max(3.0 * res.noise_rms, 0.25 * high);
    std::vector<double> quiet;
    for (std::size_t i = 0; i < n; ++i) {
      active[i] = mrms[i] > res.threshold && high > 3.0 * res.noise_rms;
      if (!active[i]) quiet.push_back(x[i]);
    }
    if (pass == 0 && !quiet.empty()) level = Quantile(quiet, 0.5);
  }
  res.hover_level = level;
  // Runs of active samples, bridged over short quiet stretches, long enough to be sweeps.
  const auto& t = data.t();
  std::vector<std::pair<std::size_t, std::size_t>> runs;
  for (std::size_t i = 0; i < n;) {
    if (!active[i]) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < n && active[j + 1]) ++j;
    if (!runs.empty() && t[i] - t[runs.back().second] <= opt.merge_gap_s) {
      runs.back().second = j;
    } else {
      runs.emplace_back(i, j);
    }
    i = j + 1;
  }
  for (auto [a, b] : runs) {
    // The moving window widens a run by half a window each side; take that back.
    a = std::min(a + half / 2, b);
    b = b > half / 2 ? std::max(a, b - half / 2) : b;
    if (t[b] - t[a] < opt.min_duration_s) continue;
    Segment s;
    s.first = a;
    s.last = b;
    s.t0 = t[a];
    s.t1 = t[b];
    std::vector<double> seg(x.begin() + static_cast<std::ptrdiff_t>(a),
                            x.begin() + static_cast<std::ptrdiff_t>(b) + 1);
    double sq = 0;
    for (double v : seg) sq += (v - level) * (v - level);
    s.rms = std::sqrt(sq / static_cast<double>(seg.size()));
    if (seg.size() >= 8) {
      // Welch with about five windows: one window over the whole segment would weight its
      // middle (a sweep's middle frequencies) and hide its ends.
      const Spectrum sp = WelchSpectrum(seg, fs, std::max<std::size_t>(16, seg.size() / 5));
      s.band_lo_hz = sp.band_lo_hz;
      s.band_hi_hz = sp.band_hi_hz;
      s.peak_hz = sp.peak_hz;
    }
    res.segments.push_back(s);
  }
  return res;
}

}  // namespace crossid
