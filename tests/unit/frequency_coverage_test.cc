// Issue 28: the composite response's stated random error holds the truth. Seeded sweeps of known
// models (first order with and without a delay, the SystemID plant's second order with its delay;
// output noise from a few percent to half the output; sweeps that end far below the Nyquist
// frequency), the composite estimated as the frequency-domain fit estimates it (its windows chosen
// for the model's time scale) and as crossid frf does (for its own first estimate's), and every bin it
// reports (coherence >= 0.6, inside its excited band) checked against the model's exact response: the share
// of bins whose magnitude and phase are both within twice the stated error.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "frequency/fit.h"
#include "frequency/response.h"
#include "model/models.h"
#include "synthetic.h"

namespace crossid {
namespace {

struct Coverage {
  int bins = 0, magnitude = 0, phase = 0, both = 0;
  int in_sweep = 0, in_sweep_both = 0;
};

template <typename M>
Coverage Measure(const M& m, double rate, double f0, double f1, double duration, double noise, int seeds,
                 bool with_model = true) {
  test::SweepInput in;
  in.f0 = f0;
  in.f1 = f1;
  in.duration = duration;
  in.amplitude = 0.1;
  in.lead = 2;
  CompositeOptions o;
  if (with_model) o.time_scale = [m](double f) { return ResponseTimeScale(ProcessModel(m), f); };
  Coverage c;
  for (int seed = 1; seed <= seeds; ++seed) {
    const Experiment e = test::ModelSweep(m, in, rate, noise, static_cast<std::uint64_t>(seed));
    const FrequencyResponseEstimate r = CompositeFrequencyResponse({{e.u, e.y}}, rate, o);
    for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
      if (!(r.coherence[k] >= 0.6) || !r.Excited(k)) continue;
      const std::complex<double> q =
          r.h[k] / FrequencyResponse(ProcessModel(m), 2 * std::numbers::pi * r.freq_hz[k]);
      const bool mag = std::abs(std::log(std::abs(q))) <= std::log(1 + 2 * r.random_error[k]);
      const bool ph = std::abs(std::arg(q)) <= 2 * r.random_error[k];
      ++c.bins;
      c.magnitude += mag;
      c.phase += ph;
      c.both += mag && ph;
      if (r.freq_hz[k] >= f0 && r.freq_hz[k] <= f1) {
        ++c.in_sweep;
        c.in_sweep_both += mag && ph;
      }
    }
  }
  return c;
}

void Expect(const char* name, const Coverage& c) {
  SCOPED_TRACE(name);
  ASSERT_GT(c.bins, 250);
  const double n = c.bins;
  // Both magnitude and phase within 2 sigma at once in at least 90 % of the bins inside the sweep
  // (each alone in about 95 %, as a normal error would be), and each alone in at least 88 % of every
  // bin reported: below a sweep's start, where its ease-in still excites (the SystemID plant's slow
  // pole there, a 12 s window for a 0.6 s lag), the phase is the weak part (88 % at low noise).
  EXPECT_GE(c.magnitude / n, 0.88) << c.magnitude << " of " << c.bins;
  EXPECT_GE(c.phase / n, 0.88) << c.phase << " of " << c.bins;
  EXPECT_GE(static_cast<double>(c.in_sweep_both) / c.in_sweep, 0.90)
      << c.in_sweep_both << " of " << c.in_sweep;
}

TEST(FrequencyCoverage, FirstOrderSweepsEndingBelowNyquist) {
  const FirstOrderRate<> lag{-2.3167, 0.033855, 0.0};  // Table 3.7, cruise roll
  Expect("100 Hz, 0.2-8 Hz, noise 0.02", Measure(lag, 100, 0.2, 8, 120, 0.02, 8));
  Expect("100 Hz, 0.2-8 Hz, noise 0.1", Measure(lag, 100, 0.2, 8, 120, 0.1, 8));
  // The pilot's sweep to 3.5 Hz at 50 Hz: the bins beyond it, which short windows used to fill with
  // the band's edge, are now outside the excited band or within their error.
  Expect("50 Hz, 0.1-3.5 Hz, noise 0.02", Measure(lag, 50, 0.1, 3.5, 120, 0.02, 8));
  const FirstOrderRate<> delayed{-2.3167, 0.033855, 0.02};
  Expect("100 Hz, 0.2-8 Hz, 20 ms delay, noise 0.05", Measure(delayed, 100, 0.2, 8, 120, 0.05, 8));
}

TEST(FrequencyCoverage, TheSystemIdPlantWithItsDelay) {
  ProcessP2<> p2;  // b = 45, d = 1.6, tau_m = 24 ms, Td = 7.5 ms
  p2.K = 45 / 1.6, p2.Tp1 = 1 / 1.6, p2.Tp2 = 0.024, p2.Td = 0.0075;
  Expect("400 Hz, 0.5-15 Hz, noise 0.05", Measure(p2, 400, 0.5, 15, 60, 0.05, 6));
  Expect("400 Hz, 0.5-15 Hz, noise 0.5", Measure(p2, 400, 0.5, 15, 60, 0.5, 8));
}

// Without a model (crossid frf): the composite's windows chosen for its own first estimate's time
// scale, with the same coverage.
TEST(FrequencyCoverage, WithoutAModel) {
  const FirstOrderRate<> delayed{-2.3167, 0.033855, 0.02};
  Expect("100 Hz, 0.2-8 Hz, 20 ms delay, noise 0.05", Measure(delayed, 100, 0.2, 8, 120, 0.05, 8, false));
  Expect("50 Hz, 0.1-3.5 Hz, noise 0.02",
         Measure(FirstOrderRate<>{-2.3167, 0.033855, 0.0}, 50, 0.1, 3.5, 120, 0.02, 8, false));
  ProcessP2<> p2;
  p2.K = 45 / 1.6, p2.Tp1 = 1 / 1.6, p2.Tp2 = 0.024, p2.Td = 0.0075;
  Expect("400 Hz, 0.5-15 Hz, noise 0.5", Measure(p2, 400, 0.5, 15, 60, 0.5, 8, false));
}

}  // namespace
}  // namespace crossid
