#include "frequency/margins.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

namespace crossid {

HandlingQualities AttitudeBandwidth(const FrequencyResponseEstimate& r, bool rate_response,
                                    double min_coherence) {
  HandlingQualities q;
  const std::vector<double> mag_all = r.MagnitudeDb(), ph_all = r.PhaseDegUnwrapped();
  std::vector<double> lf, mag, ph;  // the coherent points: log10 f, dB, deg
  for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
    const double f = r.freq_hz[k];
    if (!(f > 0) || !(r.coherence[k] >= min_coherence) || !r.Excited(k) || !std::isfinite(mag_all[k]) ||
        !std::isfinite(ph_all[k]))
      continue;
    double m = mag_all[k], p = ph_all[k];
    if (rate_response) {  // attitude = rate / (j w)
      m -= 20 * std::log10(2 * std::numbers::pi * f);
      p -= 90;
    }
    lf.push_back(std::log10(f));
    mag.push_back(m);
    ph.push_back(p);
  }
  if (lf.size() < 2) {
    q.note = "fewer than two frequencies reach the coherence bar";
    return q;
  }
  // The lowest frequency's phase on the principal branch, in (-180, 0] for an attitude response (an
  // integrator and lags, or a stable attitude hold near 0); a response of the other sense (the
  // stick rolls the vehicle the other way, K < 0) is taken as -H.
  const double p0 = ph.front() - 360 * std::floor((ph.front() + 180) / 360);  // in [-180, 180)
  double shift = ph.front() - p0;
  std::string sense;
  if (p0 > 0) {
    shift += 180;
    sense = "the response is of negative sense: taken as -H";
  }
  for (double& p : ph) p -= shift;
  // The first frequency at which `v` falls through `level`, linear in log f (NaN: none).
  const auto crossing = [&](const std::vector<double>& v, double level, std::size_t from = 0) {
    for (std::size_t k = std::max<std::size_t>(from, 1); k < v.size(); ++k) {
      if (v[k - 1] >= level && v[k] < level) {
        const double w = (v[k - 1] - level) / (v[k - 1] - v[k]);
        return std::pow(10.0, lf[k - 1] + w * (lf[k] - lf[k - 1]));
      }
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  const auto at = [&](const std::vector<double>& v, double f) {
    const double x = std::log10(f);
    if (!(x >= lf.front() && x <= lf.back())) return std::numeric_limits<double>::quiet_NaN();
    std::size_t k = 1;
    while (k + 1 < lf.size() && lf[k] < x) ++k;
    const double w = (x - lf[k - 1]) / (lf[k] - lf[k - 1]);
    return v[k - 1] + w * (v[k] - v[k - 1]);
  };
  std::vector<std::string> missing;
  q.bandwidth_phase_hz = crossing(ph, -135);
  q.f180_hz = crossing(ph, -180);
  if (std::isnan(q.bandwidth_phase_hz)) missing.push_back("the phase does not reach -135 deg");
  if (std::isnan(q.f180_hz)) {
    missing.push_back("the phase does not reach -180 deg: no gain bandwidth or phase delay");
  } else {
    const double m180 = at(mag, q.f180_hz);
    q.bandwidth_gain_hz = crossing(mag, m180 + 6);
    if (!(q.bandwidth_gain_hz < q.f180_hz)) q.bandwidth_gain_hz = NAN;
    const double p2 = at(ph, 2 * q.f180_hz);
    q.phase_delay_s = -(p2 + 180) * std::numbers::pi / 180 / (2 * std::numbers::pi * 2 * q.f180_hz);
    if (std::isnan(p2))
      missing.push_back("twice the -180 deg frequency is beyond the coherent band: no phase delay");
  }
  q.bandwidth_hz = q.bandwidth_phase_hz;
  if (q.bandwidth_gain_hz < q.bandwidth_phase_hz || std::isnan(q.bandwidth_phase_hz)) {
    q.bandwidth_hz = q.bandwidth_gain_hz;
    q.gain_limited = !std::isnan(q.bandwidth_gain_hz);
  }
  if (!sense.empty()) missing.insert(missing.begin(), sense);
  for (const auto& m : missing) q.note += (q.note.empty() ? "" : "; ") + m;
  return q;
}

FrequencyResponseEstimate BrokenLoopFromClosedLoop(const FrequencyResponseEstimate& closed) {
  FrequencyResponseEstimate l = closed;
  for (std::size_t k = 0; k < l.h.size(); ++k) {
    const std::complex<double> t = closed.h[k];
    l.h[k] = t / (1.0 - t);
    // eps of |T| carried to |L| = |T| / |1 - T|: d|L| / |L| = d|T| / |T| * |1 / (1 - T)| at most.
    if (k < l.random_error.size())
      l.random_error[k] = closed.random_error[k] / std::max(1e-12, std::abs(1.0 - t));
  }
  return l;
}

LoopMargins BrokenLoopMargins(const FrequencyResponseEstimate& r, double min_coherence) {
  LoopMargins m;
  const std::vector<double> mag_all = r.MagnitudeDb(), ph_all = r.PhaseDegUnwrapped();
  std::vector<double> lf, mag, ph, err;  // the coherent points: log10 f, dB, deg, eps
  for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
    if (!(r.freq_hz[k] > 0) || !(r.coherence[k] >= min_coherence) || !r.Excited(k) ||
        !std::isfinite(mag_all[k]) || !std::isfinite(ph_all[k]))
      continue;
    lf.push_back(std::log10(r.freq_hz[k]));
    mag.push_back(mag_all[k]);
    ph.push_back(ph_all[k]);
    err.push_back(k < r.random_error.size() ? r.random_error[k] : 0.0);
  }
  if (lf.size() < 2) {
    m.note = "fewer than two frequencies reach the coherence bar";
    return m;
  }
  // The lowest frequency's phase on the branch (-360, 0]: a loop with integrators starts at -90 or
  // -180 deg and falls; -180 itself is on the branch (a double integrator's limit).
  const double shift = ph.front() - (ph.front() - 360 * std::ceil(ph.front() / 360));
  for (double& p : ph) p -= shift;
  const auto interp = [&](const std::vector<double>& v, std::size_t k, double w) {
    return v[k - 1] + w * (v[k] - v[k - 1]);
  };
  // 0 dB crossings downward, and the phase margin at each.
  double worst_pm = std::numeric_limits<double>::infinity();
  for (std::size_t k = 1; k < lf.size(); ++k) {
    if (mag[k - 1] >= 0 && mag[k] < 0) {
      const double w = mag[k - 1] / (mag[k - 1] - mag[k]);
      const double fc = std::pow(10.0, interp(lf, k, w));
      const double p = interp(ph, k, w);
      const double pm = 180 + p - 360 * std::floor((180 + p + 180) / 360);  // in [-180, 180)
      m.crossovers_hz.push_back(fc);
      if (pm < worst_pm) {
        worst_pm = pm;
        m.crossover_hz = fc;
        m.phase_margin_deg = pm;
        m.phase_margin_error_deg = interp(err, k, w) * 180 / std::numbers::pi;
        const double slope = (mag[k] - mag[k - 1]) / (lf[k] - lf[k - 1]);  // dB per decade, < 0
        m.crossover_error_hz =
            fc * std::log(10.0) * 20 * std::log10(1 + interp(err, k, w)) / std::max(1e-9, std::abs(slope));
      }
    }
  }
  if (std::isfinite(m.crossover_hz)) {
    m.delay_margin_s = m.phase_margin_deg > 0 ? m.phase_margin_deg / (360 * m.crossover_hz) : 0.0;
  }
  // Phase crossings of -180 + k 360, either way.
  for (std::size_t k = 1; k < lf.size(); ++k) {
    const double a = ph[k - 1], b = ph[k];
    const double lo = std::min(a, b), hi = std::max(a, b);
    for (double level = -180 + 360 * std::ceil((lo + 180) / 360); level <= hi; level += 360) {
      if (a == b || (level == b && k + 1 < lf.size())) continue;  // a sample on the level: counted once
      const double w = (a - level) / (a - b);
      const double f = std::pow(10.0, interp(lf, k, w));
      const double gm = -interp(mag, k, w);
      m.phase_crossovers_hz.push_back(f);
      const bool above = !std::isfinite(m.crossover_hz) || f > m.crossover_hz;
      if (above && gm > 0 && !(gm >= m.gain_margin_db)) {
        m.gain_margin_db = gm;
        m.f180_hz = f;
        m.gain_margin_error_db = 20 * std::log10(1 + interp(err, k, w));
      }
      if (!above && (std::isnan(m.lower_f180_hz) || f > m.lower_f180_hz)) {
        m.lower_f180_hz = f;
        m.lower_gain_margin_db = gm;
      }
    }
  }
  std::vector<std::string> missing;
  if (std::isnan(m.crossover_hz)) missing.push_back("|L| does not fall through 0 dB in the coherent band");
  if (std::isnan(m.f180_hz))
    missing.push_back("the phase does not reach -180 deg above the crossover in the coherent band");
  for (const auto& s : missing) m.note += (m.note.empty() ? "" : "; ") + s;
  return m;
}

FrequencyResponseEstimate PredictedBrokenLoop(const ProcessModel& plant,
                                              const LinearLoopController& controller,
                                              const std::vector<double>& freq_hz) {
  FrequencyResponseEstimate r;
  std::vector<double> w;
  for (double f : freq_hz) w.push_back(2 * std::numbers::pi * f);
  const std::vector<std::complex<double>> g =
      DiscreteFrequencyResponses(Reduced(plant), w, controller.h, /*zero_order_hold=*/true);
  for (std::size_t i = 0; i < w.size(); ++i) {
    r.freq_hz.push_back(freq_hz[i]);
    r.h.push_back(-controller.FromOutput(w[i]) * g[i]);
    r.coherence.push_back(1.0);
    r.random_error.push_back(0.0);
  }
  return r;
}

}  // namespace crossid
