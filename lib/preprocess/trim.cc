#include "preprocess/trim.h"

#include <fmt/format.h>

#include <cmath>

#include "common/error.h"

namespace crossid {

TrimResult EstimateHoverTrim(const Dataset& d, const TrimOptions& opt) {
  const std::string where = d.source().empty() ? "dataset" : d.source();
  TrimResult r;
  if (d.size() < 2 || d.Duration() < opt.min_duration_s) {
    throw Error(where,
                fmt::format("the hover window is {:.2f} s long: give at least {:.1f} s of steady hover",
                            d.Duration(), opt.min_duration_s));
  }
  r.t0 = d.t().front();
  r.t1 = d.t().back();
  r.samples = d.size();
  for (const char* name : {"ua", "ue", "uth", "ur"}) {
    if (!d.Has(name))
      throw Error(where, fmt::format("no channel {}: the trim needs the four gyro inputs", name));
  }
  const char* table[] = {"ua", "ue", "uth", "ur",  "u",   "v",   "w",  "phi", "theta", "psi",
                         "p",  "q",  "r",   "acx", "acy", "acz", "m1", "m2",  "m3",    "m4"};
  for (const char* name : table) {
    if (!d.Has(name)) continue;
    double s = 0, s2 = 0;
    std::size_t n = 0;
    for (double v : d.Get(name)) {
      if (std::isnan(v)) continue;
      s += v;
      s2 += v * v;
      ++n;
    }
    if (n == 0) continue;
    const double m = s / static_cast<double>(n);
    r.mean[name] = m;
    r.std[name] = std::sqrt(std::max(0.0, s2 / static_cast<double>(n) - m * m));
  }
  for (const char* name : {"p", "q", "r"}) {
    if (!r.mean.count(name)) continue;
    const double rms = std::hypot(r.mean[name], r.std[name]);
    if (rms > opt.max_rate_rms) {
      throw Error(where,
                  fmt::format("not a steady hover in {:.2f}-{:.2f} s: {} is {:.3f} rad/s RMS, above {:.3f} "
                              "(choose a calmer window)",
                              r.t0, r.t1, name, rms, opt.max_rate_rms));
    }
  }
  for (const char* name : {"ua", "ue", "uth", "ur"}) {
    if (r.std[name] > opt.max_input_std) {
      throw Error(where,
                  fmt::format("not a steady hover in {:.2f}-{:.2f} s: input {} spreads {:.4f} (std), above "
                              "{:.4f}: the pilot was correcting or sweeping (choose a calmer window)",
                              r.t0, r.t1, name, r.std[name], opt.max_input_std));
    }
  }
  for (const char* name : {"phi", "theta"}) {
    if (r.std.count(name) && r.std[name] > opt.max_attitude_std) {
      throw Error(
          where,
          fmt::format("not a steady hover in {:.2f}-{:.2f} s: {} spreads {:.4f} rad (std), above {:.4f}",
                      r.t0, r.t1, name, r.std[name], opt.max_attitude_std));
    }
  }
  return r;
}

}  // namespace crossid
