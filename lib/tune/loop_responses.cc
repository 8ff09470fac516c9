#include "tune/loop_responses.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unsupported/Eigen/FFT>

#include "common/error.h"

namespace crossid {
namespace {

constexpr int kShapePoints = 300;

std::complex<double> Sum(const std::vector<std::complex<double>>& basis, const std::vector<double>& g) {
  std::complex<double> s = 0;
  for (std::size_t i = 0; i < g.size(); ++i) s += g[i] * basis[i];
  return s;
}

}  // namespace

LoopSample::LoopSample(std::string name, At at, double interval, int gains, double f_low_hz,
                       LoopSensors sensors, double span_s)
    : name_(std::move(name)), at_(std::move(at)), sensors_(std::move(sensors)), h_(interval), n_(gains) {
  time_step_ = interval * std::max(1.0, std::ceil(span_s / (kCirclePoints * interval)));
  if (!(interval > 0) || !(f_low_hz > 0) || f_low_hz >= 0.5 / interval)
    throw Error(
        fmt::format("a loop sample needs a positive interval and a lowest frequency below Nyquist, "
                    "found {} s and {} Hz",
                    interval, f_low_hz));
  const double f_high = 0.499 / interval;
  shape_hz_.resize(kShapePoints);
  shape_.reserve(kShapePoints);
  for (int i = 0; i < kShapePoints; ++i) {
    shape_hz_[i] = f_low_hz * std::pow(f_high / f_low_hz, static_cast<double>(i) / (kShapePoints - 1));
    shape_.push_back(at_(2 * std::numbers::pi * shape_hz_[i]));
  }
}

const std::vector<LoopBasisPoint>& LoopSample::circle() const {
  if (circle_.empty()) {
    const double w1 = 2 * std::numbers::pi / (kCirclePoints * time_step_);
    circle_.reserve(kCirclePoints / 2 + 1);
    // At w = 0 the loop's integrators make L infinite; a frequency far below the first bin stands
    // for it (T and D there are their limits to within its square).
    circle_.push_back(at_(1e-5 * w1));
    for (int k = 1; k <= kCirclePoints / 2; ++k) circle_.push_back(at_(k * w1));
  }
  return circle_;
}

FrequencyResponseEstimate BrokenLoopOn(const LoopSample& s, const std::vector<double>& gains) {
  FrequencyResponseEstimate r;
  const std::size_t n = s.shape_hz().size();
  r.freq_hz = s.shape_hz();
  r.h.resize(n);
  for (std::size_t k = 0; k < n; ++k) r.h[k] = Sum(s.shape()[k].L, gains);
  r.coherence.assign(n, 1.0);
  r.random_error.assign(n, 0.0);
  return r;
}

ClosedLoopCurves ClosedLoopOn(const LoopSample& s, const std::vector<double>& gains) {
  ClosedLoopCurves c;
  c.freq_hz = s.shape_hz();
  const std::size_t n = s.shape().size();
  c.L.reserve(n);
  c.T.reserve(n);
  c.S.reserve(n);
  c.D.reserve(n);
  for (const LoopBasisPoint& p : s.shape()) {
    const std::complex<double> l = Sum(p.L, gains), den = 1.0 + l, inv = std::conj(den) / std::norm(den);
    c.L.push_back(l);
    c.T.push_back(Sum(p.R, gains) * inv);
    c.S.push_back(inv);
    c.D.push_back(p.P * inv);
  }
  return c;
}

LoopTimeResponses TimeResponses(const LoopSample& s, const std::vector<double>& gains, double seconds) {
  const int n = LoopSample::kCirclePoints;
  const std::vector<LoopBasisPoint>& c = s.circle();
  // The two real sequences in one inverse transform: z = t + j d from Z[k] = T[k] + j D[k], with
  // T[n - k] = conj T[k] and D likewise.
  thread_local std::vector<std::complex<double>> spec, z;
  thread_local Eigen::FFT<double> fft;  // its plans kept between calls
  spec.resize(n);
  const std::complex<double> j(0.0, 1.0);
  for (int k = 0; k <= n / 2; ++k) {
    const std::complex<double> den = 1.0 + Sum(c[k].L, gains), inv = std::conj(den) / std::norm(den);
    std::complex<double> t = Sum(c[k].R, gains) * inv, d = c[k].P * inv;
    if (k == 0 || k == n / 2) t = t.real(), d = d.real();  // a real sequence's DC and Nyquist bins
    spec[k] = t + j * d;
    if (k > 0 && k < n / 2) spec[n - k] = std::conj(t) + j * std::conj(d);
  }
  fft.inv(z, spec);
  const int len = std::clamp(static_cast<int>(std::round(seconds / s.time_step())), 5, n);
  LoopTimeResponses r;
  r.t.reserve(len);
  r.step.reserve(len);
  r.disturbance.reserve(len);
  double a = 0, b = 0;
  for (int i = 0; i < len; ++i) {
    a += z[i].real();
    b += z[i].imag();
    r.t.push_back(i * s.time_step());
    r.step.push_back(a);
    r.disturbance.push_back(b);
  }
  return r;
}

LoopFigures FiguresOf(const LoopSample& s, const std::vector<double>& gains, bool with_time) {
  LoopFigures f;
  f.margins = BrokenLoopMargins(BrokenLoopOn(s, gains), 0.0);
  const LoopMargins& m = f.margins;
  f.stable = std::isfinite(m.crossover_hz) && m.phase_margin_deg > 0 && !(m.gain_margin_db <= 0);
  const ClosedLoopCurves c = ClosedLoopOn(s, gains);
  // Squared magnitudes (no square root per point): the peaks, the -3 dB crossing, the noise gain.
  double ms2 = 0, ks2 = 0, mt2 = 0;
  bool drb_found = false;
  for (std::size_t k = 0; k < c.freq_hz.size(); ++k) {
    const double s2 = std::norm(c.S[k]);
    mt2 = std::max(mt2, std::norm(c.T[k]));
    if (s2 > ms2) ms2 = s2, f.sensitivity_peak_hz = c.freq_hz[k];
    if (!drb_found && s2 >= 0.5) {
      drb_found = true;
      if (k == 0) {
        f.disturbance_bandwidth_hz = c.freq_hz[0];
      } else {  // linear in log frequency and dB between the grid's points
        const double a = 10 * std::log10(std::norm(c.S[k - 1])), b = 10 * std::log10(s2),
                     x = -10 * std::log10(2.0);
        const double u = (x - a) / (b - a);
        f.disturbance_bandwidth_hz = c.freq_hz[k - 1] * std::pow(c.freq_hz[k] / c.freq_hz[k - 1], u);
      }
    }
    if (std::isfinite(m.crossover_hz) && c.freq_hz[k] >= m.crossover_hz && std::norm(c.D[k]) > 0)
      ks2 = std::max(ks2, std::norm(c.L[k] * c.S[k] * c.S[k] / c.D[k]));  // (L / P) S, P = D / S
  }
  const double ms = std::sqrt(ms2), ks = std::sqrt(ks2), mt = std::sqrt(mt2);
  f.max_sensitivity_db = 20 * std::log10(ms);
  f.max_complementary_db = 20 * std::log10(mt);
  // The command's noise: each sensor's white noise (variance rms^2, flat to the Nyquist frequency)
  // through the controller's parts on it and the sensitivity, integrated over the grid (trapezoids).
  const LoopSensors& sn = s.sensors();
  if (!sn.rms.empty()) {
    double var = 0;
    for (std::size_t j = 0; j < sn.rms.size(); ++j) {
      double integral = 0, prev = 0;
      for (std::size_t k = 0; k < c.freq_hz.size(); ++k) {
        std::complex<double> cj = 0;
        for (std::size_t i = 0; i < gains.size(); ++i)
          if (sn.of_gain[i] == static_cast<int>(j)) cj += gains[i] * s.shape()[k].C[i];
        const double p2 = std::norm(cj * c.S[k]);
        if (k) integral += 0.5 * (p2 + prev) * (c.freq_hz[k] - c.freq_hz[k - 1]);
        prev = p2;
      }
      var += sn.rms[j] * sn.rms[j] * integral * 2 * s.interval();
    }
    f.command_noise_rms = std::sqrt(var);
  }
  f.noise_gain_db = ks > 0 ? 20 * std::log10(ks) : NAN;
  if (with_time && f.stable) {
    f.with_time = true;
    const LoopTimeResponses t = TimeResponses(s, gains, 0.75 * LoopSample::kCirclePoints * s.time_step());
    f.step = CharacteriseStep(t.step, 1.0 / s.time_step());
    double peak = 0;
    for (double v : t.disturbance) peak = std::max(peak, std::abs(v));
    f.disturbance_peak = peak;
    const double fin = t.disturbance.back();
    std::size_t last = 0;
    for (std::size_t i = 0; i < t.disturbance.size(); ++i)
      if (std::abs(t.disturbance[i] - fin) > 0.1 * peak) last = i;
    f.disturbance_recovery_s = static_cast<double>(last + 1) * s.time_step();
  }
  return f;
}

}  // namespace crossid
