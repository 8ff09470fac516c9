#include "frequency/step_response.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include "common/error.h"
#include "common/limits.h"
#include "preprocess/filter.h"
#include "preprocess/signal.h"

namespace crossid {

bool StepOptions::IsValid(double fs, std::string* why) const {
  const auto fail = [&](std::string m) {
    *why = std::move(m);
    return false;
  };
  if (!(fs > 0) || !std::isfinite(fs)) return fail("the sample rate must be positive");
  if (!(window_s > 0) || !std::isfinite(window_s)) return fail("the window must be a positive time");
  const double n = window_s * fs;
  if (n < 16)
    return fail(fmt::format("a window of {} s holds {:.0f} samples: at least 16 are needed", window_s, n));
  if (n > static_cast<double>(kMaxGridSamples) / 4)
    return fail(
        fmt::format("a window of {} s holds {:.0f} samples: at most {}", window_s, n, kMaxGridSamples / 4));
  if (!(overlap >= 0 && overlap < 1)) return fail("the overlap must be in [0, 1)");
  if (!(length_s > 0) || length_s > window_s / 2)
    return fail(
        fmt::format("the response length must be positive and at most half the window ({} s)", window_s / 2));
  if (!(regularisation > 0) || !std::isfinite(regularisation))
    return fail("the regularisation must be positive");
  if (!(min_activity >= 0 && min_activity < 1)) return fail("the activity fraction must be in [0, 1)");
  if (!band_signal.empty() && !(band_lo < band_hi)) return fail("the band must be lo < hi");
  if (max_taps < 16 || max_taps > 4096) return fail(fmt::format("{} taps: give 16 to 4096", max_taps));
  return true;
}

namespace {

// The windows' input RMS (after removing their means) and the bar below which a window's input does
// not move: min_activity of their median.
struct Windows {
  std::vector<std::size_t> starts;
  std::vector<double> rms;
  double bar = 0;
};

Windows ActiveWindows(std::span<const double> x, std::size_t n, std::size_t step, const StepOptions& o) {
  Windows w;
  for (std::size_t s = 0; s + n <= x.size(); s += step) {
    double m = 0, q = 0;
    for (std::size_t i = 0; i < n; ++i) m += x[s + i];
    m /= static_cast<double>(n);
    for (std::size_t i = 0; i < n; ++i) q += (x[s + i] - m) * (x[s + i] - m);
    w.starts.push_back(s);
    w.rms.push_back(std::sqrt(q / static_cast<double>(n)));
  }
  std::vector<double> sorted = w.rms;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  w.bar = o.min_activity * sorted[sorted.size() / 2];
  return w;
}

// The Wiener-Hopf equations of the impulse response h[0..len) in the window of n samples from s0:
// R the input's lagged products, r the output's with them, u[k - i] taken from before the window
// where the record has it (no edge effects). uc and yc are the caller's buffers.
void WindowEquations(std::span<const double> x, std::span<const double> y, std::size_t s0, std::size_t n,
                     std::size_t len, std::vector<double>& uc, std::vector<double>& yc, Eigen::MatrixXd& R,
                     Eigen::VectorXd& r) {
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mx += x[s0 + i];
    my += y[s0 + i];
  }
  mx /= static_cast<double>(n);
  my /= static_cast<double>(n);
  // uc[j] = u[s0 - len + j] - mean (held at the record's first sample before it), yc the output.
  for (std::size_t j = 0; j < n + len; ++j) {
    const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(s0 + j) - static_cast<std::ptrdiff_t>(len);
    uc[j] = x[static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, at))] - mx;
  }
  for (std::size_t i = 0; i < n; ++i) yc[i] = y[s0 + i] - my;
  // R_ab = sum_k u[k - a] u[k - b], r_a = sum_k y[k] u[k - a], k over the window: the first
  // column and r by dot products, the rest down each diagonal (R_{a+1,b+1} is R_ab with one
  // product entering at the window's start and one leaving at its end).
  const auto at = [&](std::size_t lag, std::size_t i) { return uc[len - lag + i]; };
  for (std::size_t a = 0; a < len; ++a) {
    double ra = 0, c0 = 0;
    for (std::size_t i = 0; i < n; ++i) {
      ra += yc[i] * at(a, i);
      c0 += at(a, i) * at(0, i);
    }
    r(static_cast<Eigen::Index>(a)) = ra;
    R(static_cast<Eigen::Index>(a), 0) = c0;
  }
  for (std::size_t a = 1; a < len; ++a) {
    for (std::size_t b = 1; b <= a; ++b) {
      // lags (a, b) from (a - 1, b - 1): index i of lag a is index i - 1 of lag a - 1
      R(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) =
          R(static_cast<Eigen::Index>(a - 1), static_cast<Eigen::Index>(b - 1)) + at(a, 0) * at(b, 0) -
          at(a, n) * at(b, n);
    }
  }
}

// The mean response's figures: its final value, 10 / 50 / 90 % crossings, overshoot, 2 % settling,
// and what it does not reach.
void Characterise(std::size_t len, double fs, StepResponse* o) {
  StepResponse& out = *o;
  // The figures of the mean response.
  const std::size_t tail = std::max<std::size_t>(1, len / 5);
  double fin = 0;
  for (std::size_t i = len - tail; i < len; ++i) fin += out.mean[i];
  fin /= static_cast<double>(tail);
  out.final_value = fin;
  std::vector<std::string> missing;
  // In units of the final value; before lag 0 the response is 0 (causal), so a loop that answers
  // within a sample still has its crossings (between -1 and 0 samples).
  const auto first_reaching = [&](double fraction) {
    for (std::size_t i = 0; i < len; ++i) {
      const double a = i ? out.mean[i - 1] / fin : 0.0, b = out.mean[i] / fin;
      if (a < fraction && b >= fraction) return (static_cast<double>(i) - 1 + (fraction - a) / (b - a)) / fs;
    }
    return std::numeric_limits<double>::quiet_NaN();
  };
  if (!(std::abs(fin) > 0)) {
    out.note = "the response settles at 0: no rise, overshoot or settling";
    out.delay_s = out.t10_s = out.t90_s = out.rise_time_s = out.settling_time_s = NAN;
    return;
  }
  out.t10_s = first_reaching(0.1);
  out.t90_s = first_reaching(0.9);
  out.delay_s = first_reaching(0.5);
  out.rise_time_s = out.t90_s - out.t10_s;
  double peak = 0;
  for (double v : out.mean) peak = std::max(peak, v / fin);
  out.overshoot_percent = std::max(0.0, 100 * (peak - 1));
  std::size_t last_out = 0;
  bool ever = false;
  for (std::size_t i = 0; i < len; ++i) {
    if (std::abs(out.mean[i] / fin - 1) > 0.02) {
      last_out = i;
      ever = true;
    }
  }
  out.settling_time_s = ever ? static_cast<double>(last_out + 1) / fs : 0.0;
  if (ever && last_out + 1 >= len - tail) {
    missing.push_back("it does not settle within 2 % inside the response's length: lengthen --length");
    out.settling_time_s = NAN;
  }
  if (std::isnan(out.t90_s)) missing.push_back("it never reaches 90 % of its final value");
  for (const auto& m : missing) out.note += (out.note.empty() ? "" : "; ") + m;
}

// What the data support: a band from at least three windows, a final value above its band, a
// rise time of at least two samples (else NaN), an overshoot above the band at its peak (else said).
void Judge(std::size_t len, double fs, StepResponse* o) {
  StepResponse& out = *o;
  std::vector<std::string> notes;
  if (!out.note.empty()) notes.push_back(out.note);
  if (out.windows_used < 3) {
    out.reasons.push_back(
        fmt::format("only {} window{} where the input moves: too few for a confidence band "
                    "(3 at least; a longer record or shorter --window)",
                    out.windows_used, out.windows_used == 1 ? "" : "s"));
  }
  const std::size_t tail = std::max<std::size_t>(1, len / 5);
  double band = 0;
  for (std::size_t i = len - tail; i < len; ++i) band += out.hi[i] - out.mean[i];
  band /= static_cast<double>(tail);
  const double fin = out.final_value;
  if (!(std::abs(fin) > 2 * band)) {
    out.reasons.push_back(fmt::format(
        "the final value {:.3g} is not determined: its 95 % band is +-{:.3g} ({}): the input does not move "
        "the loop enough to tell its response from noise",
        fin, band, std::abs(fin) > 0 ? fmt::format("{:.0f} % of it", 100 * band / std::abs(fin)) : "wider"));
  }
  // A rise within two samples is the sampling's (and the regularisation's), not the loop's: a pure
  // gain, which answers within the sample, comes out rising over about two.
  if (std::isfinite(out.rise_time_s) && out.rise_time_s < 2 / fs) {
    notes.push_back(fmt::format("the rise time ({:.2g} ms) is under two samples at {:.4g} Hz: not resolved",
                                1000 * out.rise_time_s, fs));
    out.rise_time_s = NAN;
  }
  if (out.overshoot_percent > 0 && std::abs(fin) > 0) {
    std::size_t peak = 0;
    for (std::size_t i = 0; i < len; ++i)
      if (out.mean[i] / fin > out.mean[peak] / fin) peak = i;
    const double above = std::abs(out.mean[peak] - fin), half = out.hi[peak] - out.mean[peak];
    if (!(above > half)) {
      notes.push_back("the overshoot is within the 95 % band: not told from none");
    }
  }
  out.note.clear();
  for (const std::string& n : notes) out.note += (out.note.empty() ? "" : "; ") + n;
}

}  // namespace

StepResponse CharacteriseStep(std::vector<double> response, double fs) {
  if (response.size() < 5 || !(fs > 0)) throw Error("a step response needs at least 5 samples and a rate");
  StepResponse o;
  o.t.resize(response.size());
  for (std::size_t i = 0; i < response.size(); ++i) o.t[i] = static_cast<double>(i) / fs;
  o.mean = std::move(response);
  o.lo = o.hi = o.mean;
  o.reference_rise_s = o.reference_overshoot_percent = NAN;
  Characterise(o.mean.size(), fs, &o);
  return o;
}

StepResponse EstimateStepResponse(std::span<const double> x_in, std::span<const double> y_in, double fs_in,
                                  const StepOptions& given) {
  StepOptions o = given;
  if (given.regularisation_from_data) o.regularisation = RegularisationFromData(x_in, y_in, fs_in, given);
  StepResponse out = EstimateStepResponseAlone(x_in, y_in, fs_in, o);
  out.regularisation_from_data = given.regularisation_from_data;
  const StepResponse perfect = EstimateStepResponseAlone(x_in, x_in, fs_in, o);
  out.reference_rise_s = perfect.rise_time_s;
  out.reference_overshoot_percent = perfect.overshoot_percent;
  if (std::isfinite(out.rise_time_s) && std::isfinite(perfect.rise_time_s) && out.rise_time_s > 0 &&
      out.rise_time_s < 1.5 * perfect.rise_time_s) {
    out.note += fmt::format(
        "{}the rise ({:.1f} ms) is within 1.5 times a perfect loop's with these settings on this input "
        "({:.1f} "
        "ms): the loop may be faster than they resolve (a lower --regularisation, a longer --window, or a "
        "wider-band input)",
        out.note.empty() ? "" : "; ", 1000 * out.rise_time_s, 1000 * perfect.rise_time_s);
  }
  return out;
}

namespace {

// How Core uses the windows: all of them (fold -1), or one half of them (fold 0: the even ones, 1:
// the odd) for a cross-validation of the regularisation; with `evaluate`, it also sums, over the
// windows it uses, the output power that `evaluate` (an impulse response) leaves unexplained.
struct CoreMode {
  int fold = -1;
  const std::vector<double>* evaluate = nullptr;
  double* unexplained = nullptr;
};

StepResponse Core(std::span<const double> x_in, std::span<const double> y_in, double fs_in,
                  const StepOptions& o, const CoreMode& mode);

}  // namespace

StepResponse EstimateStepResponseAlone(std::span<const double> x_in, std::span<const double> y_in,
                                       double fs_in, const StepOptions& o) {
  return Core(x_in, y_in, fs_in, o, {});
}

double RegularisationFromData(std::span<const double> x, std::span<const double> y, double fs,
                              const StepOptions& o) {
  // Two-fold cross-validation over the windows: each half's mean impulse response at a lambda
  // predicts the other half's outputs; the lambda whose predictions miss least is the data's (the
  // noise decides: a noisy log needs more smoothing than a clean one). Candidates 1e-4 .. 0.3.
  double best = o.regularisation, best_err = std::numeric_limits<double>::infinity();
  for (double lambda : {1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1}) {
    StepOptions l = o;
    l.regularisation = lambda;
    double err = 0;
    bool ok = true;
    for (int fold = 0; fold < 2 && ok; ++fold) {
      try {
        const StepResponse a = Core(x, y, fs, l, {fold, nullptr, nullptr});
        std::vector<double> h(a.mean.size());
        for (std::size_t i = 0; i < h.size(); ++i) h[i] = a.mean[i] - (i ? a.mean[i - 1] : 0.0);
        double e = 0;
        Core(x, y, fs, l, {1 - fold, &h, &e});
        err += e;
      } catch (const Error&) {
        ok = false;  // a half without a moving window: no cross-validation
      }
    }
    if (ok && err < best_err) best_err = err, best = lambda;
  }
  return best;
}

namespace {

StepResponse Core(std::span<const double> x_in, std::span<const double> y_in, double fs_in,
                  const StepOptions& o, const CoreMode& mode) {
  std::string why;
  if (!o.IsValid(fs_in, &why)) throw Error(why);
  if (x_in.size() != y_in.size()) throw Error("internal: input and output lengths differ");
  if (!o.band_signal.empty() && o.band_signal.size() != x_in.size())
    throw Error("internal: the band signal is not as long as the input");
  for (std::size_t k = 0; k < x_in.size(); ++k) {
    if (!std::isfinite(x_in[k]) || !std::isfinite(y_in[k]))
      throw Error(fmt::format("sample {} is not finite: cut the record to its complete part", k + 1));
  }
  // A response longer than max_taps samples: on the record decimated by D (anti-aliased, zero phase).
  const auto taps_in = static_cast<std::size_t>(std::lround(o.length_s * fs_in));
  const std::size_t dec = std::max<std::size_t>(1, (taps_in + o.max_taps - 1) / o.max_taps);
  std::vector<double> xd, yd;
  std::span<const double> x = x_in, y = y_in;
  double fs = fs_in;
  if (dec > 1) {
    const FilterCoefficients lp =
        UsableButterworthLowPass(4, 0.8 * fs_in / (2.0 * static_cast<double>(dec)), fs_in);
    const std::vector<double> xf = FiltFilt(lp, x_in), yf = FiltFilt(lp, y_in);
    for (std::size_t k = 0; k < xf.size(); k += dec) {
      xd.push_back(xf[k]);
      yd.push_back(yf[k]);
    }
    x = xd;
    y = yd;
    fs = fs_in / static_cast<double>(dec);
  }
  const auto n = static_cast<std::size_t>(std::lround(o.window_s * fs));
  const auto len = std::max<std::size_t>(2, static_cast<std::size_t>(std::lround(o.length_s * fs)));
  if (x.size() < n) {
    throw Error(fmt::format("{} samples ({:.2f} s) are shorter than one {} s window", x.size(),
                            static_cast<double>(x.size()) / fs, o.window_s));
  }
  const std::size_t step =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::floor(n * (1 - o.overlap))));
  // The windows' input RMS (after removing their means), to leave out those where it does not move.
  const Windows w = ActiveWindows(x, n, step, o);
  const std::vector<std::size_t>& starts = w.starts;
  const std::vector<double>& rms = w.rms;
  const double bar = w.bar;
  StepResponse out;
  out.windows_total = starts.size();
  out.decimation = dec;
  // In each window, the impulse response h[0..len) that best explains the output from the input by
  // least squares, u[k - i] taken from before the window where the record has it (no edge effects),
  // Tikhonov-regularised: (R + lambda mean(diag R) I) h = r, R the input's lagged products, r the
  // output's with them (the Wiener-Hopf equations of a finite impulse response).
  std::vector<double> sum(len, 0.0), sum2(len, 0.0);
  Eigen::MatrixXd R(static_cast<Eigen::Index>(len), static_cast<Eigen::Index>(len));
  Eigen::VectorXd r(static_cast<Eigen::Index>(len));
  std::vector<double> uc(n + len), yc(n);
  std::size_t active = 0;
  // A window's mean of the band signal (on the record's own rate: the window's samples times D).
  const auto in_band = [&](std::size_t s0) {
    if (o.band_signal.empty()) return true;
    const std::size_t a = s0 * dec, b = std::min(o.band_signal.size(), (s0 + n) * dec);
    if (b <= a) return false;
    double m = 0;
    for (std::size_t i = a; i < b; ++i) m += o.band_signal[i];
    m /= static_cast<double>(b - a);
    return m >= o.band_lo && m < o.band_hi;
  };
  for (std::size_t k = 0; k < starts.size(); ++k) {
    if (!(rms[k] > bar) || !(rms[k] > 0)) continue;
    if (!in_band(starts[k])) continue;
    if (mode.fold >= 0 && static_cast<int>(active++ % 2) != mode.fold) continue;
    WindowEquations(x, y, starts[k], n, len, uc, yc, R, r);
    if (mode.evaluate) {
      // What the given impulse response leaves of this window's output: y'y - 2 h'r + h'R h.
      const Eigen::Map<const Eigen::VectorXd> g(mode.evaluate->data(), static_cast<Eigen::Index>(len));
      double yy = 0;
      for (double v : yc) yy += v * v;
      *mode.unexplained += yy - 2 * g.dot(r) + g.dot(R.selfadjointView<Eigen::Lower>() * g);
    }
    const double lambda = o.regularisation * R.diagonal().mean();
    R.diagonal().array() += lambda;
    const Eigen::VectorXd h = R.selfadjointView<Eigen::Lower>().llt().solve(r);
    if (!h.allFinite()) continue;
    double acc = 0;
    for (std::size_t i = 0; i < len; ++i) {
      acc += h(static_cast<Eigen::Index>(i));
      sum[i] += acc;
      sum2[i] += acc * acc;
    }
    ++out.windows_used;
  }
  if (out.windows_used == 0) {
    throw Error("no window where the input moves: the step response needs an input that is not constant");
  }
  const double nw = static_cast<double>(out.windows_used);
  for (std::size_t i = 0; i < len; ++i) {
    const double mean = sum[i] / nw;
    const double var = out.windows_used > 1 ? std::max(0.0, (sum2[i] - nw * mean * mean) / (nw - 1)) : 0.0;
    const double half = 1.96 * std::sqrt(var / nw);
    out.t.push_back(static_cast<double>(i) / fs);
    out.mean.push_back(mean);
    out.lo.push_back(mean - half);
    out.hi.push_back(mean + half);
  }
  out.regularisation = o.regularisation;
  Characterise(len, fs, &out);
  Judge(len, fs, &out);
  return out;
}

}  // namespace

}  // namespace crossid
