#include "preprocess/signal.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <unsupported/Eigen/FFT>

#include "common/error.h"

namespace crossid {

DetrendKind ParseDetrendKind(const std::string& text) {
  if (text == "none") return DetrendKind::kNone;
  if (text == "mean") return DetrendKind::kMean;
  if (text == "linear") return DetrendKind::kLinear;
  if (text == "trim") return DetrendKind::kTrim;
  throw Error(fmt::format("a detrend must be none, mean, linear or trim, found \"{}\"", text));
}

std::vector<double> DetrendMean(std::span<const double> x) {
  double sum = 0;
  std::size_t n = 0;
  for (double v : x) {
    if (!std::isnan(v)) {
      sum += v;
      ++n;
    }
  }
  const double mean = n ? sum / static_cast<double>(n) : 0.0;
  std::vector<double> y(x.begin(), x.end());
  for (double& v : y) v -= mean;
  return y;
}

std::vector<double> DetrendLinear(std::span<const double> t, std::span<const double> x) {
  double st = 0, sx = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i])) continue;
    st += t[i];
    sx += x[i];
    ++n;
  }
  std::vector<double> y(x.begin(), x.end());
  if (n == 0) return y;
  const double tm = st / static_cast<double>(n), xm = sx / static_cast<double>(n);
  double stt = 0, stx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i])) continue;
    stt += (t[i] - tm) * (t[i] - tm);
    stx += (t[i] - tm) * (x[i] - xm);
  }
  const double slope = stt > 0 ? stx / stt : 0.0;
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = x[i] - (xm + slope * (t[i] - tm));
  return y;
}

std::vector<double> InterpolateLinear(std::span<const double> t, std::span<const double> x,
                                      std::span<const double> tq) {
  std::vector<double> y(tq.size());
  std::size_t j = 0;
  for (std::size_t i = 0; i < tq.size(); ++i) {
    const double q = tq[i];
    while (j + 2 < t.size() && t[j + 1] < q) ++j;
    if (j + 1 >= t.size()) {
      y[i] = x[j];
      continue;
    }
    const double w = (q - t[j]) / (t[j + 1] - t[j]);
    y[i] = w <= 0 ? x[j] : w >= 1 ? x[j + 1] : x[j] + w * (x[j + 1] - x[j]);
  }
  return y;
}

std::vector<double> InterpolatePrevious(std::span<const double> t, std::span<const double> x,
                                        std::span<const double> tq) {
  std::vector<double> y(tq.size());
  std::size_t j = 0;
  for (std::size_t i = 0; i < tq.size(); ++i) {
    while (j + 1 < t.size() && t[j + 1] <= tq[i]) ++j;
    y[i] = x[j];
  }
  return y;
}

void PowerBand(const std::vector<double>& freq_hz, const std::vector<double>& psd, double fraction,
               double* lo, double* hi) {
  double total = 0;
  for (double p : psd) total += p;
  *lo = freq_hz.empty() ? 0 : freq_hz.front();
  *hi = freq_hz.empty() ? 0 : freq_hz.back();
  if (total <= 0) return;
  const double tail = (1.0 - fraction) / 2.0 * total;
  double c = 0;
  bool lo_set = false;
  for (std::size_t i = 0; i < psd.size(); ++i) {
    c += psd[i];
    if (!lo_set && c > tail) {
      *lo = freq_hz[i];
      lo_set = true;
    }
    if (c >= total - tail) {
      *hi = freq_hz[i];
      break;
    }
  }
}

std::vector<double> TaperWindow(std::size_t n, Taper taper) {
  std::vector<double> w(n, 1.0);
  if (taper == Taper::kHann) {
    for (std::size_t i = 0; i < n; ++i)
      w[i] = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n));
  }
  return w;
}

Spectrum WelchSpectrum(std::span<const double> x, double fs, std::size_t segment) {
  for (double v : x) {
    if (std::isnan(v)) throw Error("cannot compute a spectrum of a signal with missing (nan) samples");
  }
  if (x.size() < 8) throw Error(fmt::format("{} samples are too few for a spectrum", x.size()));
  if (segment < 8)
    throw Error(fmt::format("a Welch segment of {} samples is too short: at least 8", segment));
  const std::size_t nper = std::min(segment, x.size());
  const std::size_t step = nper - nper / 2;
  const std::vector<double> w = TaperWindow(nper, Taper::kHann);
  double wss = 0;
  for (double v : w) wss += v * v;
  const std::size_t nfreq = nper / 2 + 1;
  Spectrum s;
  s.psd.assign(nfreq, 0.0);
  Eigen::FFT<double> fft;
  std::vector<double> seg(nper);
  std::vector<std::complex<double>> spec;
  std::size_t count = 0;
  for (std::size_t start = 0; start + nper <= x.size(); start += step) {
    double mean = 0;
    for (std::size_t i = 0; i < nper; ++i) mean += x[start + i];
    mean /= static_cast<double>(nper);
    for (std::size_t i = 0; i < nper; ++i) seg[i] = (x[start + i] - mean) * w[i];
    fft.fwd(spec, seg);
    for (std::size_t k = 0; k < nfreq; ++k) s.psd[k] += std::norm(spec[k]);
    ++count;
  }
  const double scale = 1.0 / (fs * wss * static_cast<double>(count));
  for (std::size_t k = 0; k < nfreq; ++k) {
    s.psd[k] *= scale;
    // One-sided: double every bin but DC and (for even nper) Nyquist.
    if (k != 0 && !(nper % 2 == 0 && k == nfreq - 1)) s.psd[k] *= 2.0;
  }
  s.freq_hz.resize(nfreq);
  for (std::size_t k = 0; k < nfreq; ++k)
    s.freq_hz[k] = static_cast<double>(k) * fs / static_cast<double>(nper);
  const double df = fs / static_cast<double>(nper);
  std::size_t peak = 1;
  for (std::size_t k = 0; k < nfreq; ++k) {
    s.total_power += s.psd[k] * df;
    if (k > 0 && s.psd[k] > s.psd[peak]) peak = k;
  }
  s.peak_hz = nfreq > 1 ? s.freq_hz[peak] : 0.0;
  PowerBand(s.freq_hz, s.psd, 0.95, &s.band_lo_hz, &s.band_hi_hz);
  return s;
}

void UnwrapInPlace(std::span<double> x, double period) {
  double offset = 0, last = std::nan("");
  for (double& v : x) {
    if (std::isfinite(v) && std::isfinite(last)) {
      // The whole turns at once (a sample of 1e12 rad is 1.6e11 turns: one at a time never ends), then
      // at most a turn either way for the rounding.
      const double d = v + offset - last;
      if (d > period / 2) offset -= std::ceil((d - period / 2) / period) * period;
      if (d < -period / 2) offset += std::ceil((-period / 2 - d) / period) * period;
      for (int i = 0; i < 2 && v + offset - last > period / 2; ++i) offset -= period;
      for (int i = 0; i < 2 && v + offset - last < -period / 2; ++i) offset += period;
    }
    v += offset;
    if (std::isfinite(v)) last = v;
  }
}

}  // namespace crossid
