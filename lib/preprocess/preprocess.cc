#include "preprocess/preprocess.h"

#include <fmt/format.h>

#include <cmath>

#include "common/error.h"
#include "common/limits.h"
#include "common/numbers.h"
#include "dataset/timing.h"

namespace crossid {

bool IsDiscreteChannel(const std::string& name) { return name == "mode" || name == "nav_state"; }

bool PreprocessOptions::IsValid(std::string* why, std::string* field) const {
  auto fail = [&](const char* f, std::string m) {
    if (why) *why = std::move(m);
    if (field) *field = f;
    return false;
  };
  if (resample_hz < 0 || !std::isfinite(resample_hz))
    return fail("resample_hz", "the resampling rate must be a positive rate in Hz");
  if (lowpass_hz < 0 || !std::isfinite(lowpass_hz))
    return fail("lowpass_hz", "the low-pass cut-off must be a positive frequency in Hz");
  if (order < 1 || order > 20)
    return fail("order", fmt::format("the filter order must be 1..20, found {}", order));
  if (range && !(range->first < range->second)) return fail("range", "a time window T0:T1 needs T0 < T1");
  return true;
}

PreprocessResult Preprocess(const Dataset& in, const PreprocessOptions& opt) {
  return Preprocess(Dataset(in), opt);
}

PreprocessResult Preprocess(Dataset&& in, const PreprocessOptions& opt) {
  const std::string where = in.source().empty() ? "dataset" : in.source();
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  PreprocessResult res;
  Dataset d = std::move(in);
  if (opt.range) {
    d = d.Slice(opt.range->first, opt.range->second);
    res.steps.push_back(fmt::format("range {}:{}", FormatDouble(d.t().front()), FormatDouble(d.t().back())));
  }
  // Which channels carry signals to process.
  std::vector<std::string> chans = opt.channels;
  if (chans.empty()) {
    for (const auto& c : d.channels()) {
      if (!IsDiscreteChannel(c.name)) chans.push_back(c.name);
    }
  } else {
    for (const auto& c : chans) d.Get(c);  // throws naming the missing channel
  }
  if (opt.resample_hz > 0) {
    const double dt = 1.0 / opt.resample_hz;
    const double t0 = d.t().front(), t1 = d.t().back();
    std::string why;
    const std::size_t n = GridSamples(t1 - t0, opt.resample_hz, d.channels().size() + 1, &why);
    if (n == 0) throw Error(where, "cannot resample: " + why);
    if (n < 2) throw Error(where, "the data is too short to resample");
    std::vector<double> tq(n);
    for (std::size_t i = 0; i < n; ++i) tq[i] = t0 + static_cast<double>(i) * dt;
    Dataset r(d.source());
    r.metadata() = d.metadata();
    r.mutable_t() = tq;
    for (const auto& c : d.channels()) {
      r.AddChannel(c.name, IsDiscreteChannel(c.name) ? InterpolatePrevious(d.t(), c.values, tq)
                                                     : InterpolateLinear(d.t(), c.values, tq));
    }
    r.metadata().Set("rate_hz", FormatDouble(opt.resample_hz));
    d = std::move(r);
    res.steps.push_back(fmt::format("resample {} Hz (linear)", FormatDouble(opt.resample_hz)));
  }
  if (opt.lowpass_hz > 0) {
    const TimingReport tr = AnalyseTiming(d);
    if (tr.gap_count || tr.jitter_count) {
      throw Error(where,
                  fmt::format("the time base has {} gaps and {} jitter events (first at t = {:.3f} s): "
                              "a digital filter needs uniform samples; cut them out or resample the "
                              "log",
                              tr.gap_count, tr.jitter_count, tr.events.front().t));
    }
    const double fs = d.NominalRate();
    FilterCoefficients f;
    try {
      f = UsableButterworthLowPass(opt.order, opt.lowpass_hz, fs);
    } catch (const Error& e) {
      throw Error(where, e.reason());
    }
    for (const auto& name : chans) {
      auto& v = d.GetMutable(name);
      try {
        v = FiltFilt(f, v);
      } catch (const Error& e) {
        throw Error(where, fmt::format("channel {}: {}", name, e.reason()));
      }
    }
    res.filter = f;
    res.steps.push_back(fmt::format("lowpass {} Hz butterworth order {} zero-phase",
                                    FormatDouble(opt.lowpass_hz), opt.order));
  }
  switch (opt.detrend) {
    case DetrendKind::kNone:
      break;
    case DetrendKind::kMean:
      for (const auto& name : chans) d.GetMutable(name) = DetrendMean(d.Get(name));
      res.steps.push_back("detrend mean");
      break;
    case DetrendKind::kLinear:
      for (const auto& name : chans) d.GetMutable(name) = DetrendLinear(d.t(), d.Get(name));
      res.steps.push_back("detrend linear");
      break;
    case DetrendKind::kTrim: {
      if (opt.trims.empty()) {
        throw Error(where,
                    "a detrend against the trims needs the vehicle file's trim section (crossid "
                    "identify trim writes it)");
      }
      std::vector<std::string> done;
      for (const auto& [name, value] : opt.trims) {
        if (!d.Has(name)) continue;
        for (double& x : d.GetMutable(name)) x -= value;
        done.push_back(name);
      }
      std::string list;
      for (const auto& n : done) list += (list.empty() ? "" : ",") + n;
      res.steps.push_back("detrend trim (" + list + ")");
      break;
    }
  }
  std::string all;
  for (const auto& s : res.steps) all += (all.empty() ? "" : "; ") + s;
  if (!all.empty()) {
    const std::string* prev = d.metadata().Find("preprocess");
    d.metadata().Set("preprocess", prev ? *prev + "; " + all : all);
  }
  res.data = std::move(d);
  return res;
}

}  // namespace crossid
