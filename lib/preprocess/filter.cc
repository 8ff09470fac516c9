#include "preprocess/filter.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <numbers>

#include "common/error.h"
#include "common/memory.h"

namespace crossid {
namespace {

using cd = std::complex<double>;

// Coefficients of prod (x - r_i), highest power first (numpy.poly).
std::vector<cd> Poly(const std::vector<cd>& roots) {
  std::vector<cd> c{1.0};
  for (const cd& r : roots) {
    c.push_back(0.0);
    for (std::size_t i = c.size() - 1; i > 0; --i) c[i] -= r * c[i - 1];
  }
  return c;
}

}  // namespace

FilterCoefficients ButterworthLowPass(int order, double cutoff_hz, double sample_rate_hz) {
  if (order < 1 || order > 20) {
    throw Error(fmt::format("filter order must be 1..20, found {}", order));
  }
  if (!(sample_rate_hz > 0) || !std::isfinite(sample_rate_hz)) {
    throw Error(fmt::format("sample rate must be a positive number, found {}", sample_rate_hz));
  }
  if (!(cutoff_hz > 0) || !(cutoff_hz < sample_rate_hz / 2)) {
    throw Error(
        fmt::format("low-pass cut-off must lie between 0 and the Nyquist frequency {} Hz, found {} Hz",
                    sample_rate_hz / 2, cutoff_hz));
  }
  const double pi = std::numbers::pi;
  const int n = order;
  // Analog prototype (scipy buttap): no zeros, poles on the left half unit circle, gain 1.
  std::vector<cd> poles;
  for (int m = -n + 1; m < n; m += 2) {
    poles.push_back(-std::exp(cd(0.0, pi * m / (2.0 * n))));
  }
  // Pre-warp (scipy: Wn normalised to Nyquist, then fs = 2).
  const double wn = 2.0 * cutoff_hz / sample_rate_hz;
  const double fs = 2.0;
  const double warped = 2.0 * fs * std::tan(pi * wn / fs);
  // lp2lp_zpk: scale poles, gain warped^n (relative degree n).
  double k = std::pow(warped, n);
  for (cd& p : poles) p *= warped;
  // bilinear_zpk with fs = 2.
  const double fs2 = 2.0 * fs;
  std::vector<cd> zd(static_cast<std::size_t>(n), cd(-1.0, 0.0));
  std::vector<cd> pd;
  cd den = 1.0;
  for (const cd& p : poles) {
    pd.push_back((fs2 + p) / (fs2 - p));
    den *= (fs2 - p);
  }
  k = k * std::real(cd(1.0) / den);
  const std::vector<cd> bz = Poly(zd);
  const std::vector<cd> az = Poly(pd);
  FilterCoefficients f;
  for (const cd& c : bz) f.b.push_back(k * c.real());
  for (const cd& c : az) f.a.push_back(c.real());
  return f;
}

std::string FilterProblem(const FilterCoefficients& f) {
  if (f.a.empty() || f.b.empty() || f.a[0] == 0) return "the filter has no coefficients";
  for (double v : f.a) {
    if (!std::isfinite(v)) return "its coefficients are not finite";
  }
  for (double v : f.b) {
    if (!std::isfinite(v)) return "its coefficients are not finite";
  }
  const auto n = static_cast<Eigen::Index>(f.a.size()) - 1;
  if (n > 0) {
    // Poles: eigenvalues of the companion matrix of a(z) = z^n + a1 z^(n-1) + ... + an.
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n, n);
    for (Eigen::Index j = 0; j < n; ++j) c(0, j) = -f.a[static_cast<std::size_t>(j) + 1] / f.a[0];
    for (Eigen::Index i = 1; i < n; ++i) c(i, i - 1) = 1;
    const Eigen::VectorXcd poles = c.eigenvalues();
    const double r = poles.cwiseAbs().maxCoeff();
    if (!(r < 1)) return fmt::format("its largest pole has modulus {:.12g}: unstable", r);
  }
  double sb = 0, sa = 0;
  for (double v : f.b) sb += v;
  for (double v : f.a) sa += v;
  const double dc = sb / sa;
  if (!(std::abs(dc - 1) < 1e-6))
    return fmt::format("its DC gain is {:.6g}, not 1: the coefficients lost their precision", dc);
  return "";
}

FilterCoefficients UsableButterworthLowPass(int order, double cutoff_hz, double sample_rate_hz) {
  FilterCoefficients f = ButterworthLowPass(order, cutoff_hz, sample_rate_hz);
  const std::string problem = FilterProblem(f);
  if (problem.empty()) return f;
  auto works = [&](int n, double fc) {
    return FilterProblem(ButterworthLowPass(n, fc, sample_rate_hz)).empty();
  };
  // The cut-offs that work at this order: scan a log grid between 1e-6 and 0.9999 of Nyquist.
  const double nyq = sample_rate_hz / 2;
  double lo = NAN, hi = NAN;
  for (int i = 0; i <= 240; ++i) {
    const double fc = nyq * std::pow(10.0, -6.0 + 6.0 * i / 240.0) * (i == 240 ? 0.9999 : 1.0);
    if (works(order, fc)) {
      if (std::isnan(lo)) lo = fc;
      hi = fc;
    }
  }
  int best = 0;
  for (int n = order - 1; n >= 1 && best == 0; --n) {
    if (works(n, cutoff_hz)) best = n;
  }
  std::string alt;
  if (!std::isnan(lo)) alt = fmt::format("at order {} a cut-off of {:.4g} to {:.6g} Hz works", order, lo, hi);
  if (best > 0)
    alt += fmt::format("{}at {:g} Hz an order of at most {} works", alt.empty() ? "" : "; ", cutoff_hz, best);
  if (alt.empty()) alt = "no Butterworth design near it works: resample the log first";
  throw Error(fmt::format(
      "a Butterworth low-pass of order {} at {:g} Hz (sample rate {:g} Hz) cannot be used: {}; {}", order,
      cutoff_hz, sample_rate_hz, problem, alt));
}

std::vector<double> LFilter(const FilterCoefficients& f, std::span<const double> x,
                            std::span<const double> zi) {
  const std::size_t n = std::max(f.a.size(), f.b.size());
  std::vector<double> b(n, 0.0), a(n, 0.0);
  const double a0 = f.a[0];
  for (std::size_t i = 0; i < f.b.size(); ++i) b[i] = f.b[i] / a0;
  for (std::size_t i = 0; i < f.a.size(); ++i) a[i] = f.a[i] / a0;
  std::vector<double> z(n - 1, 0.0);
  if (!zi.empty()) std::copy(zi.begin(), zi.end(), z.begin());
  std::vector<double> y(x.size());
  const std::size_t m = n - 1;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double xi = x[i];
    const double yi = (m ? z[0] : 0.0) + b[0] * xi;
    for (std::size_t j = 0; j + 1 < m; ++j) z[j] = z[j + 1] + b[j + 1] * xi - a[j + 1] * yi;
    if (m) z[m - 1] = b[m] * xi - a[m] * yi;
    y[i] = yi;
  }
  return y;
}

std::vector<double> LFilterZi(const FilterCoefficients& f) {
  const std::size_t n = std::max(f.a.size(), f.b.size());
  if (n < 2) return {};
  std::vector<double> b(n, 0.0), a(n, 0.0);
  for (std::size_t i = 0; i < f.b.size(); ++i) b[i] = f.b[i] / f.a[0];
  for (std::size_t i = 0; i < f.a.size(); ++i) a[i] = f.a[i] / f.a[0];
  const int m = static_cast<int>(n - 1);
  // (I - A^T) zi = B with A the companion matrix of a (scipy.signal.lfilter_zi).
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j < m; ++j) companion(0, j) = -a[static_cast<std::size_t>(j) + 1];
  for (int i = 1; i < m; ++i) companion(i, i - 1) = 1.0;
  const Eigen::MatrixXd lhs = Eigen::MatrixXd::Identity(m, m) - companion.transpose();
  Eigen::VectorXd rhs(m);
  for (int i = 0; i < m; ++i)
    rhs(i) = b[static_cast<std::size_t>(i) + 1] - a[static_cast<std::size_t>(i) + 1] * b[0];
  const Eigen::VectorXd zi = lhs.partialPivLu().solve(rhs);
  return std::vector<double>(zi.data(), zi.data() + m);
}

namespace {

// Direct-form II transposed recursion over y[i] = step(in(i)) with the state held in
// registers: M = filter length - 1 fixed at compile time, so the loop unrolls and the
// sample-to-sample dependency is one multiply-add chain (the filter is latency-bound).
//
// The first state is folded into the output: y[i+1] = (z1 + b1 x[i] + b0 x[i+1]) - a1 y[i], so
// the chain from one output to the next is one product and one difference; the sum in brackets
// depends on y[i-1] only, and runs alongside (the transposed form's z0 = z1 + b1 x - a1 y, then
// y = z0 + b0 x, made the chain a product and two sums: 1.4x slower). Same filter, other
// rounding (within 1e-15 of it).
template <int M, typename In, typename Out>
void RunIir(const double* b, const double* a, double* z_io, std::size_t n, In in, Out out) {
  if (n == 0) return;
  double z[M + 1];  // z[1..M-1] the transposed form's later states; z[M] = 0
  for (int j = 1; j < M; ++j) z[j] = z_io[j];
  z[M] = 0;
  double xi = in(0), y = z_io[0] + b[0] * xi;
  for (std::size_t i = 0; i < n; ++i) {
    out(i, y);
    const double xn = i + 1 < n ? in(i + 1) : 0.0;
    const double next = ((z[1] + b[1] * xi) + b[0] * xn) - a[1] * y;
    for (int j = 1; j < M; ++j) z[j] = z[j + 1] + b[j + 1] * xi - a[j + 1] * y;
    y = next;
    xi = xn;
  }
  z_io[0] = y;  // the state after the last sample: z0 = z1 + b1 x - a1 y (x[n] taken as 0)
  for (int j = 1; j < M; ++j) z_io[j] = z[j];
}

template <typename In, typename Out>
void RunIirAny(const std::vector<double>& b, const std::vector<double>& a, std::vector<double>& z,
               std::size_t n, In in, Out out) {
  switch (z.size()) {
    case 1:
      return RunIir<1>(b.data(), a.data(), z.data(), n, in, out);
    case 2:
      return RunIir<2>(b.data(), a.data(), z.data(), n, in, out);
    case 3:
      return RunIir<3>(b.data(), a.data(), z.data(), n, in, out);
    case 4:
      return RunIir<4>(b.data(), a.data(), z.data(), n, in, out);
    case 5:
      return RunIir<5>(b.data(), a.data(), z.data(), n, in, out);
    case 6:
      return RunIir<6>(b.data(), a.data(), z.data(), n, in, out);
    case 7:
      return RunIir<7>(b.data(), a.data(), z.data(), n, in, out);
    case 8:
      return RunIir<8>(b.data(), a.data(), z.data(), n, in, out);
    case 9:
      return RunIir<9>(b.data(), a.data(), z.data(), n, in, out);
    case 10:
      return RunIir<10>(b.data(), a.data(), z.data(), n, in, out);
    default: {
      const std::size_t m = z.size();
      for (std::size_t i = 0; i < n; ++i) {
        const double xi = in(i);
        const double yi = z[0] + b[0] * xi;
        for (std::size_t j = 0; j + 1 < m; ++j) z[j] = z[j + 1] + b[j + 1] * xi - a[j + 1] * yi;
        z[m - 1] = b[m] * xi - a[m] * yi;
        out(i, yi);
      }
    }
  }
}

}  // namespace

std::vector<double> FiltFilt(const FilterCoefficients& f, std::span<const double> x) {
  const std::size_t edge = 3 * std::max(f.a.size(), f.b.size());
  if (x.size() <= edge) {
    throw Error(
        fmt::format("{} samples are too few to filter: filtfilt needs more than {} (3 x the filter length)",
                    x.size(), edge));
  }
  for (double v : x) {
    if (std::isnan(v)) throw Error("cannot filter a signal with missing (nan) samples: cut them out first");
  }
  const std::size_t n = x.size();
  const std::size_t len = std::max(f.a.size(), f.b.size());
  std::vector<double> b(len, 0.0), a(len, 0.0);
  for (std::size_t i = 0; i < f.b.size(); ++i) b[i] = f.b[i] / f.a[0];
  for (std::size_t i = 0; i < f.a.size(); ++i) a[i] = f.a[i] / f.a[0];
  const std::size_t total = n + 2 * edge;
  const std::vector<double> zi = LFilterZi(f);
  if (zi.empty()) {  // a pure gain (no designed filter is one): lfilter twice
    std::vector<double> out(x.begin(), x.end());
    for (double& v : out) v *= b[0] * b[0];
    return out;
  }
  // One working buffer, reused from call to call (a fresh big allocation costs its page faults on
  // these machines, and is zero-filled for nothing): the odd extension (scipy's default padding)
  //   2 x[0] - x[edge..1], x[0..n-1], 2 x[n-1] - x[n-2..n-1-edge]
  // is written into it, filtered forward in place, then backward in place, and the original
  // range is copied out.
  thread_local std::vector<double> scratch;
  if (scratch.size() < total) {
    scratch.clear();
    ReserveLarge(scratch, total);
    scratch.resize(total);
  }
  double* y = scratch.data();
  const double x0 = x[0], xn = x[n - 1];
  for (std::size_t i = 0; i < edge; ++i) y[i] = 2.0 * x0 - x[edge - i];
  std::copy(x.begin(), x.end(), y + edge);
  for (std::size_t i = 0; i < edge; ++i) y[edge + n + i] = 2.0 * xn - x[n - 2 - i];
  std::vector<double> z(zi.size());
  for (std::size_t i = 0; i < zi.size(); ++i) z[i] = zi[i] * y[0];
  RunIirAny(
      b, a, z, total, [y](std::size_t i) { return y[i]; }, [y](std::size_t i, double v) { y[i] = v; });
  // Backward over the reversed forward output, started from its steady state; the front padding
  // is not needed.
  const double y_end = y[total - 1];
  for (std::size_t i = 0; i < zi.size(); ++i) z[i] = zi[i] * y_end;
  double* back = y + total - 1;
  RunIirAny(
      b, a, z, total - edge, [back](std::size_t i) { return *(back - i); },
      [back](std::size_t i, double v) { *(back - i) = v; });
  std::vector<double> out;
  ReserveLarge(out, n);  // a fresh buffer: huge pages, one fault per 2 MiB instead of per 4 KiB
  out.assign(y + edge, y + edge + n);
  return out;
}

double FilterGain(const FilterCoefficients& f, double freq_hz, double sample_rate_hz) {
  const cd zinv = std::exp(cd(0.0, -2.0 * std::numbers::pi * freq_hz / sample_rate_hz));
  cd num = 0.0, den = 0.0, p = 1.0;
  const std::size_t n = std::max(f.a.size(), f.b.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (i < f.b.size()) num += f.b[i] * p;
    if (i < f.a.size()) den += f.a[i] * p;
    p *= zinv;
  }
  return std::abs(num / den);
}

}  // namespace crossid
