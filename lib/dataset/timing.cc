#include "dataset/timing.h"

#include <algorithm>
#include <cmath>

namespace crossid {

TimingReport AnalyseTiming(const Dataset& data) {
  TimingReport rep;
  const auto& t = data.t();
  if (t.size() < 2) return rep;
  // The steps dt[k] = t[k+1] - t[k], computed where used (a 10-minute 2 kHz log's would be 10 MB).
  const std::size_t steps = t.size() - 1;
  const auto dt = [&](std::size_t k) { return t[k + 1] - t[k]; };
  double sum = 0;
  for (std::size_t k = 0; k < steps; ++k) sum += dt(k);
  rep.mean_dt = sum / static_cast<double>(steps);
  rep.median_dt = MedianStep(t);
  rep.measured_rate_hz = rep.median_dt > 0 ? 1.0 / rep.median_dt : 0;
  rep.nominal_rate_hz = data.NominalRate();
  if (rep.nominal_rate_hz <= 0) return rep;
  const double period = 1.0 / rep.nominal_rate_hz;
  rep.rate_mismatch = std::abs(rep.measured_rate_hz - rep.nominal_rate_hz) > 0.05 * rep.nominal_rate_hz;
  double sq = 0;
  std::size_t n_sq = 0;
  for (std::size_t k = 0; k < steps; ++k) {
    const double step = dt(k);
    const double dev = step - period;
    TimingEvent ev{TimingEvent::Kind::kGap, k + 1, t[k + 1], step, 0};
    if (step > 1.5 * period) {
      ev.missing = static_cast<std::size_t>(std::llround(step / period)) - 1;
      if (ev.missing == 0) ev.missing = 1;
      ++rep.gap_count;
      rep.missing_samples += ev.missing;
      if (rep.events.size() < TimingReport::kMaxEvents) rep.events.push_back(ev);
      continue;
    }
    sq += dev * dev;
    ++n_sq;
    rep.jitter_max = std::max(rep.jitter_max, std::abs(dev));
    if (step < 0.5 * period) {
      ev.kind = TimingEvent::Kind::kJitter;
      ++rep.jitter_count;
      if (rep.events.size() < TimingReport::kMaxEvents) rep.events.push_back(ev);
    }
  }
  rep.jitter_rms = n_sq ? std::sqrt(sq / static_cast<double>(n_sq)) : 0;
  return rep;
}

}  // namespace crossid
