#include "frequency/response.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <thread>
#include <tuple>
#if CROSSID_HAVE_POCKETFFT
#include <cstdlib>
// pocketfft asks aligned_alloc(64, n) for sizes n that are not multiples of 64, which C11 leaves
// undefined (glibc takes them, AddressSanitizer refuses them): its calls are sent here, the size
// rounded up (its buffers are freed with free(), as aligned_alloc's may be).
namespace crossid::pocketfft_alloc {
inline void* Aligned(std::size_t alignment, std::size_t size) {
  return std::aligned_alloc(alignment, (size + alignment - 1) / alignment * alignment);
}
}  // namespace crossid::pocketfft_alloc
#define POCKETFFT_NO_MULTITHREADING
#define aligned_alloc(alignment, size) crossid::pocketfft_alloc::Aligned(alignment, size)
#include <pythran/pythonic/numpy/fft/pocketfft.hpp>
#undef aligned_alloc
#else
#include <unsupported/Eigen/FFT>
#endif

#include "common/error.h"

namespace crossid {
namespace {

using cd = std::complex<double>;

double EquivalentAveragesOf(std::size_t segments, const std::vector<double>& w, std::size_t step,
                            bool amplitude = false) {
  if (segments == 0) return 0;
  double ww = 0;
  for (double v : w) ww += v * v;
  double sum = 0;
  const auto k = static_cast<double>(segments);
  for (std::size_t j = 1; j < segments && j * step < w.size(); ++j) {
    double c = 0;
    for (std::size_t i = 0; i + j * step < w.size(); ++i) c += w[i] * w[i + j * step];
    const double rho = amplitude ? c / ww : (c / ww) * (c / ww);
    sum += (1.0 - static_cast<double>(j) / k) * rho;
  }
  return k / (1.0 + 2.0 * sum);
}

// One record's signals, of equal lengths.
using SignalSet = std::vector<std::span<const double>>;

// Sums over every segment of every record of conj(F_a) F_b for each pair a <= b of the records'
// signals (the bins 0 .. n / 2), each segment's means removed and tapered: the spectral matrix
// every estimate here is made of. Two real signals share one complex FFT (x_a + j x_b, separated
// by the transform's conjugate symmetry); the segments are split into a number of contiguous
// chunks fixed by the amount of work alone (so the sums do not depend on the machine), summed on
// their own threads and added in order.
struct SpectralSums {
  std::size_t m = 0;               // signals
  std::vector<std::vector<cd>> g;  // pair (a, b), a <= b, row-major over the upper triangle
  std::size_t segments = 0;
  double equivalent = 0;  // independent averages: the records' EquivalentAverages summed
  // The same for a deterministic input (a sweep): the output noise of overlapping segments is
  // weighted by the same input there, so it adds with the window's amplitude overlap, not its square
  // (a random input's): fewer averages (30 against 42 in 100 Hann segments at 80 % overlap).
  double coherent = 0;
  double window_power = 0;  // sum of the window's squares (the density scaling's)

  static std::size_t Pair(std::size_t m, std::size_t a, std::size_t b) { return a * m - a * (a + 1) / 2 + b; }
  const std::vector<cd>& G(std::size_t a, std::size_t b) const { return g[Pair(m, a, b)]; }
};

// The mean of x[0 .. n), in four interleaved sums (one sum is bound by the latency of its adds:
// this loop took a quarter of the estimate's time).
double Mean(const double* x, std::size_t n) {
  double s[4] = {0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    s[0] += x[i];
    s[1] += x[i + 1];
    s[2] += x[i + 2];
    s[3] += x[i + 3];
  }
  for (; i < n; ++i) s[0] += x[i];
  return ((s[0] + s[1]) + (s[2] + s[3])) / static_cast<double>(n);
}

// One segment's transforms of the m signals into f[a][0 .. n / 2].
// Forward transforms of one length: pocketfft's (the FFT of NumPy and SciPy, from Debian's
// python3-pythran, which ships it as a C++ header) when the build found it, about 2.5 times as
// fast here as Eigen's kissfft and O(n log n) for any length (Bluestein's algorithm for large
// prime factors); otherwise Eigen's.
class Fft {
 public:
  explicit Fft(std::size_t n) : n_(n) {
#if CROSSID_HAVE_POCKETFFT
    complex_ = std::make_unique<pocketfft::detail::pocketfft_c<double>>(n);
#else
    fft_.SetFlag(Eigen::FFT<double>::HalfSpectrum);
#endif
  }
  // z <- FFT(z), all n bins.
  void Complex(std::vector<cd>& z, std::vector<cd>& scratch) {
#if CROSSID_HAVE_POCKETFFT
    (void)scratch;
    complex_->exec(reinterpret_cast<pocketfft::detail::cmplx<double>*>(z.data()), 1.0, true);
#else
    fft_.fwd(scratch, z);
    z.swap(scratch);
#endif
  }
  // out[0 .. n / 2] <- FFT(x) (x is overwritten).
  void Real(std::vector<double>& x, std::vector<cd>& out) {
#if CROSSID_HAVE_POCKETFFT
    if (!real_) real_ = std::make_unique<pocketfft::detail::pocketfft_r<double>>(n_);
    real_->exec(x.data(), 1.0, true);  // FFTPACK's order: r0, r1, i1, r2, i2, ... (r_n/2)
    out.resize(n_ / 2 + 1);
    out[0] = cd(x[0], 0.0);
    for (std::size_t k = 1; 2 * k < n_; ++k) out[k] = cd(x[2 * k - 1], x[2 * k]);
    if (n_ % 2 == 0) out[n_ / 2] = cd(x[n_ - 1], 0.0);
#else
    fft_.fwd(out, x);
#endif
  }

 private:
  std::size_t n_;
#if CROSSID_HAVE_POCKETFFT
  std::unique_ptr<pocketfft::detail::pocketfft_c<double>> complex_;
  std::unique_ptr<pocketfft::detail::pocketfft_r<double>> real_;
#else
  Eigen::FFT<double> fft_;
#endif
};

// One segment's transforms of the m signals into f[a][0 .. n / 2].
class SegmentTransform {
 public:
  // For n samples of m signals; the buffers keep their storage from an earlier, longer use (a
  // fresh big allocation costs a page fault per 4 KiB on these machines).
  void Reset(std::size_t n, std::size_t m) {
    if (!fft_ || n != n_) fft_ = std::make_unique<Fft>(n);
    n_ = n;
    z_.resize(n);
    re_.resize(n);
    mean_.resize(m);
    f_.resize(m);
    for (auto& v : f_) v.resize(n / 2 + 1);
  }
  const std::vector<std::vector<cd>>& operator()(const SignalSet& sig, std::size_t start,
                                                 const std::vector<double>& w) {
    const std::size_t m = sig.size(), bins = n_ / 2 + 1;
    for (std::size_t a = 0; a < m; ++a) mean_[a] = Mean(sig[a].data() + start, n_);
    for (std::size_t a = 0; a < m; a += 2) {
      if (a + 1 < m) {  // Z = FFT(x_a + j x_b): A_k = (Z_k + conj Z_-k) / 2, B_k = (Z_k - conj Z_-k) / 2j
        const double ma = mean_[a], mb = mean_[a + 1];
        const double *xa = sig[a].data() + start, *xb = sig[a + 1].data() + start;
        z_.resize(n_);
        for (std::size_t i = 0; i < n_; ++i) z_[i] = cd((xa[i] - ma) * w[i], (xb[i] - mb) * w[i]);
        fft_->Complex(z_, scratch_);
        // In doubles: as std::complex values GCC stored each part and loaded them back as a pair,
        // stalling store forwarding (a fifth of the estimate's time).
        const double* zv = reinterpret_cast<const double*>(z_.data());
        double* fa = reinterpret_cast<double*>(f_[a].data());
        double* fb = reinterpret_cast<double*>(f_[a + 1].data());
        fa[0] = zv[0], fa[1] = 0, fb[0] = zv[1], fb[1] = 0;
        for (std::size_t k = 1; k < bins; ++k) {
          const double zr = zv[2 * k], zi = zv[2 * k + 1], cr = zv[2 * (n_ - k)], ci = zv[2 * (n_ - k) + 1];
          fa[2 * k] = 0.5 * (zr + cr);
          fa[2 * k + 1] = 0.5 * (zi - ci);
          fb[2 * k] = 0.5 * (zi + ci);
          fb[2 * k + 1] = -0.5 * (zr - cr);
        }
      } else {
        const double* x = sig[a].data() + start;
        for (std::size_t i = 0; i < n_; ++i) re_[i] = (x[i] - mean_[a]) * w[i];
        fft_->Real(re_, f_[a]);
      }
    }
    return f_;
  }

 private:
  std::size_t n_ = 0;
  std::unique_ptr<Fft> fft_;
  std::vector<cd> z_, scratch_;
  std::vector<double> re_, mean_;
  std::vector<std::vector<cd>> f_;
};

// What each chunk of SumSpectra works in, kept across calls of one estimate (the composite's
// windows, longest first, reuse the first's storage).
struct ChunkSpace {
  SegmentTransform transform;
  std::vector<std::vector<cd>> acc;
};
using SpectralWorkspace = std::vector<std::unique_ptr<ChunkSpace>>;

SpectralSums SumSpectra(const std::vector<SignalSet>& records, std::size_t n, std::size_t step, Taper taper,
                        SpectralWorkspace* workspace = nullptr) {
  const std::vector<double> w = TaperWindow(n, taper);
  const std::size_t bins = n / 2 + 1;
  SpectralSums s;
  s.m = records.empty() ? 0 : records.front().size();
  const std::size_t m = s.m, pairs = m * (m + 1) / 2;
  for (double v : w) s.window_power += v * v;
  struct Segment {
    std::size_t record, start;
  };
  std::vector<Segment> segs;
  for (std::size_t r = 0; r < records.size(); ++r) {
    const std::size_t len = records[r].front().size();
    if (len < n) continue;
    std::size_t here = 0;
    for (std::size_t start = 0; start + n <= len; start += step, ++here) segs.push_back({r, start});
    s.segments += here;
    s.equivalent += EquivalentAveragesOf(here, w, step);
    s.coherent += EquivalentAveragesOf(here, w, step, true);
  }
  // A chunk per 2^21 transformed samples (a few milliseconds of work), at most 4.
  const std::size_t work = segs.size() * n * m;
  const std::size_t chunks =
      std::clamp<std::size_t>(work >> 21, 1, std::clamp<std::size_t>(segs.size(), 1, 2));
  SpectralWorkspace local;
  SpectralWorkspace& space = workspace ? *workspace : local;
  while (space.size() < chunks) space.push_back(std::make_unique<ChunkSpace>());
  const auto run = [&](std::size_t c) {
    std::vector<std::vector<cd>>& acc = space[c]->acc;
    acc.resize(pairs);
    for (auto& v : acc) v.assign(bins, cd(0.0, 0.0));
    SegmentTransform& transform = space[c]->transform;
    transform.Reset(n, m);
    const std::size_t lo = segs.size() * c / chunks, hi = segs.size() * (c + 1) / chunks;
    for (std::size_t q = lo; q < hi; ++q) {
      const std::vector<std::vector<cd>>& f = transform(records[segs[q].record], segs[q].start, w);
      for (std::size_t a = 0; a < m; ++a) {
        for (std::size_t b = a; b < m; ++b) {
          std::vector<cd>& g = acc[SpectralSums::Pair(m, a, b)];
          // In doubles: std::complex's product tests every result for NaN.
          const double* __restrict fa = reinterpret_cast<const double*>(f[a].data());
          const double* __restrict fb = reinterpret_cast<const double*>(f[b].data());
          double* __restrict gk = reinterpret_cast<double*>(g.data());
          if (a == b) {
            for (std::size_t k = 0; k < 2 * bins; k += 2) gk[k] += fa[k] * fa[k] + fa[k + 1] * fa[k + 1];
          } else {
            for (std::size_t k = 0; k < 2 * bins; k += 2) {
              gk[k] += fa[k] * fb[k] + fa[k + 1] * fb[k + 1];
              gk[k + 1] += fa[k] * fb[k + 1] - fa[k + 1] * fb[k];
            }
          }
        }
      }
    }
  };
  if (chunks == 1) {
    run(0);
  } else {
    std::vector<std::thread> threads;
    for (std::size_t c = 1; c < chunks; ++c) threads.emplace_back(run, c);
    run(0);
    for (std::thread& t : threads) t.join();
  }
  s.g = space[0]->acc;
  for (std::size_t c = 1; c < chunks; ++c)
    for (std::size_t p = 0; p < pairs; ++p)
      for (std::size_t k = 0; k < bins; ++k) s.g[p][k] += space[c]->acc[p][k];
  return s;
}

// The largest 2^a 3^b 5^c <= n (n >= 1): the composite's window lengths, whose transforms are
// then of the fastest kind (a fifth of a record can be a large prime).
std::size_t SmoothAtMost(std::size_t n) {
  std::size_t best = 1;
  for (std::size_t p5 = 1; p5 <= n; p5 *= 5)
    for (std::size_t p3 = p5; p3 <= n; p3 *= 3) {
      std::size_t v = p3;
      while (v * 2 <= n) v *= 2;
      best = std::max(best, v);
    }
  return best;
}

// The composite's window lengths for records of at most `longest` samples (longest first).
std::vector<std::size_t> CompositeWindowLengths(std::size_t longest, int windows) {
  const std::size_t wmax = longest / 5;
  if (wmax < 32) {
    throw Error(
        fmt::format("the longest record holds {} samples: a composite response needs at least 160 "
                    "(five of its longest window); give --window for one plain estimate",
                    longest));
  }
  const std::size_t wmin = std::max<std::size_t>(32, wmax / 16);
  std::vector<std::size_t> sizes;
  for (int i = 0; i < windows; ++i) {
    const double f = windows == 1 ? 0.0 : static_cast<double>(i) / (windows - 1);
    const std::size_t n = SmoothAtMost(static_cast<std::size_t>(
        std::lround(static_cast<double>(wmax) * std::pow(static_cast<double>(wmin) / wmax, f))));
    if (sizes.empty() || n < sizes.back()) sizes.push_back(n);
  }
  return sizes;
}

// Whether a composite window of n samples resolves the response at f (CompositeOptions::time_scale).
bool Resolves(const CompositeOptions& o, std::size_t n, double fs, double f) {
  if (!o.time_scale) return true;
  const double tau = o.time_scale(f);
  return !(tau > 0) || static_cast<double>(n) / fs >= o.window_time_scales * tau;
}

std::size_t CompositeStep(std::size_t n, double overlap) {
  return std::max<std::size_t>(1, n - static_cast<std::size_t>(std::floor(overlap * static_cast<double>(n))));
}

// The composite's band: from two bins of the longest window to --fmax (half the Nyquist frequency).
std::pair<double, double> CompositeBand(double fs, std::size_t longest_window, const CompositeOptions& o) {
  const double nyquist = fs / 2;
  const double f_hi = o.f_max_hz > 0 ? std::min(o.f_max_hz, nyquist) : nyquist / 2;
  const double f_lo = 2.0 * fs / static_cast<double>(longest_window);
  if (!(f_hi > f_lo)) {
    throw Error(fmt::format(
        "the band {:.4g}-{:.4g} Hz is empty: the records are too short for the top frequency", f_lo, f_hi));
  }
  return {f_lo, f_hi};
}

// A taper's equivalent noise bandwidth, in bins: Hann's 1.5, the rectangle's 1.
double NoiseBandwidthBins(Taper taper) { return taper == Taper::kHann ? 1.5 : 1.0; }

double RandomError(double coherence, double averages) {
  if (!(coherence > 0) || !(averages > 0)) return std::numeric_limits<double>::infinity();
  return std::sqrt(std::max(0.0, 1.0 - coherence)) / (std::sqrt(coherence) * std::sqrt(2.0 * averages));
}

void CheckRecords(const std::vector<Record>& records, double fs) {
  if (records.empty())
    throw Error("no records: give an input and an output to estimate a frequency response");
  if (!(fs > 0) || !std::isfinite(fs))
    throw Error(fmt::format("the sample rate must be positive, not {}", fs));
  for (std::size_t r = 0; r < records.size(); ++r) {
    if (records[r].x.size() != records[r].y.size())
      throw Error(fmt::format("record {}: input and output differ in length ({} and {} samples)", r + 1,
                              records[r].x.size(), records[r].y.size()));
    for (std::size_t i = 0; i < records[r].x.size(); ++i) {
      if (!std::isfinite(records[r].x[i]) || !std::isfinite(records[r].y[i]))
        throw Error(
            fmt::format("record {}: sample {} is missing (nan) or infinite: cut it out first", r + 1, i + 1));
    }
  }
}

// The response of summed spectra (scaled alike, so the density scaling cancels in H and gamma^2;
// Gxx and Gyy get it for the caller).
void FillFromSums(const SpectralSums& s, std::size_t k, FrequencyResponseEstimate* out) {
  const double sxx = s.G(0, 0)[k].real(), syy = s.G(1, 1)[k].real();
  const cd sxy = s.G(0, 1)[k];
  out->h.push_back(sxx > 0 ? sxy / sxx : cd(std::nan(""), std::nan("")));
  out->coherence.push_back(sxx > 0 && syy > 0 ? std::min(1.0, std::norm(sxy) / (sxx * syy)) : 0.0);
}

// A window's input power at a frequency beyond this many times the longest window's is leakage.
constexpr double kOwnPower = 4.0;
// An input density below this share of its largest in the band (30 dB down) does not excite.
constexpr double kFloor = 1e-3;

// The excited band of a window's spectral matrix `g` (bins df apart): from the lowest to the highest
// frequency from f_lo up where every input's density (its auto-spectrum, at `input_auto` in the
// packed matrix) is at least kFloor of its largest there (a multisine's gaps between its tones are
// inside). The whole spectrum the window resolves, whatever the band asked for.
std::pair<double, double> ExcitedBand(const std::vector<std::vector<cd>>& g, double df, double f_lo,
                                      const std::vector<std::size_t>& input_auto) {
  std::vector<double> peak(input_auto.size(), 0.0);
  for (std::size_t k = 0; k < g[0].size(); ++k) {
    if (static_cast<double>(k) * df < f_lo) continue;
    for (std::size_t a = 0; a < peak.size(); ++a) peak[a] = std::max(peak[a], g[input_auto[a]][k].real());
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t k = 0; k < g[0].size(); ++k) {
    const double f = static_cast<double>(k) * df;
    if (f < f_lo) continue;
    bool all = true;
    for (std::size_t a = 0; a < peak.size(); ++a) all = all && g[input_auto[a]][k].real() >= kFloor * peak[a];
    if (!all) continue;
    lo = std::min(lo, f);
    hi = std::max(hi, f);
  }
  return {lo, hi};
}

// One frequency of a composite: its windows' density-scaled spectral matrices (the upper
// triangle, SpectralSums' order) interpolated between two bins and weighted by 1 / eps^2, with the
// best window's error and averages behind it (the windows share their data: taking the composite's
// error as that of independent estimates would be optimistic). `g` is empty where no window counts.
struct CompositePoint {
  double f = 0;
  bool excited = true;
  double bias = 0;  ///< the longest window's resolution bias, relative (single input)
  std::vector<cd> g;
  double eps = std::numeric_limits<double>::infinity(), averages = 0;
  double bandwidth_hz = 0;  ///< the windows' noise bandwidths, averaged by their weights
};

// A single-input composite's own time scale at each of its points: |d ln H / d omega| from the
// neighbouring points' ratio (no unwrapping), the median of seven, 0 where a point or a neighbour is
// not coherent (gamma^2 < 0.6: no restriction there). As a function of f, the nearest point's.
std::function<double(double)> OwnTimeScale(const std::vector<CompositePoint>& pts, double f_lo, double f_hi) {
  const std::size_t n = pts.size();
  const auto h = [&](std::size_t i, cd* v) {
    const CompositePoint& p = pts[i];
    if (p.g.size() < 3 || !(p.g[0].real() > 0) || !(p.g[2].real() > 0)) return false;
    if (std::norm(p.g[1]) / (p.g[0].real() * p.g[2].real()) < 0.6) return false;
    *v = p.g[1] / p.g[0].real();
    return std::abs(*v) > 0;
  };
  std::vector<double> raw(n, 0.0);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    cd a, b;
    if (!h(i - 1, &a) || !h(i + 1, &b)) continue;
    const double dw = 2 * std::numbers::pi * (pts[i + 1].f - pts[i - 1].f);
    const double tau = std::abs(std::log(b / a)) / dw;
    if (std::isfinite(tau)) raw[i] = tau;
  }
  std::vector<double> tau(n, 0.0), w;
  for (std::size_t i = 0; i < n; ++i) {
    w.clear();
    for (std::size_t j = i >= 3 ? i - 3 : 0; j <= std::min(n - 1, i + 3); ++j) w.push_back(raw[j]);
    std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(w.size() / 2), w.end());
    tau[i] = w[w.size() / 2];
  }
  const double step = n > 1 ? std::log(f_hi / f_lo) / static_cast<double>(n - 1) : 1.0;
  return [tau, f_lo, step](double f) {
    if (tau.empty() || !(f > 0)) return 0.0;
    const double k = std::round(std::log(f / f_lo) / step);
    return tau[static_cast<std::size_t>(std::clamp(k, 0.0, static_cast<double>(tau.size() - 1)))];
  };
}

// The composite's frequencies from its windows (CompositeOptions), for the signal sets' spectral
// matrices; eps_of(g, averages) is one window's random error from its interpolated matrix (the
// single input's coherence, the two inputs' multiple coherence).
template <typename ErrorOf>
std::vector<CompositePoint> CombineWindows(const std::vector<SignalSet>& sets, std::size_t longest, double fs,
                                           const CompositeOptions& o, const ErrorOf& eps_of) {
  const std::vector<std::size_t> sizes = CompositeWindowLengths(longest, o.windows);
  struct Est {
    std::size_t n;
    std::vector<std::vector<cd>> g;
    double averages;
  };
  std::vector<Est> est;
  SpectralWorkspace workspace;
  for (std::size_t n : sizes) {
    SpectralSums sums = SumSpectra(sets, n, CompositeStep(n, o.overlap), o.taper, &workspace);
    if (sums.segments == 0) continue;
    // Density-scaled (one-sided), so that the windows' matrices weigh by their errors alone.
    const double scale = 2.0 / (fs * sums.window_power * static_cast<double>(sums.segments));
    for (auto& v : sums.g)
      for (cd& x : v) x *= scale;
    est.push_back({n, std::move(sums.g), sums.coherent});  // flights' inputs are sweeps and sticks
  }
  const auto [f_lo, f_hi] = CompositeBand(fs, sizes.front(), o);
  const std::size_t m = sets.front().size(), pairs = m * (m + 1) / 2;
  double band_lo = std::numeric_limits<double>::infinity(), band_hi = -band_lo;
  std::vector<cd> g(pairs), sum(pairs), finest(pairs);
  // The inputs' auto-spectra in the packed matrix (row-major upper triangle; the output is last).
  std::vector<std::size_t> input_auto;
  for (std::size_t a = 0; a + 1 < m; ++a) input_auto.push_back(SpectralSums::Pair(m, a, a));
  // One window's matrix at f, linearly interpolated between its bins; false where it has none.
  const auto at = [&](const Est& e, double f, std::vector<cd>* into) {
    const double df = fs / static_cast<double>(e.n);
    if (f < 2 * df) return false;
    const double pos = f / df;
    const auto k0 = static_cast<std::size_t>(std::floor(pos));
    if (k0 + 1 >= e.g[0].size()) return false;
    const double t = pos - static_cast<double>(k0);
    for (std::size_t p = 0; p < pairs; ++p) (*into)[p] = (1 - t) * e.g[p][k0] + t * e.g[p][k0 + 1];
    return true;
  };
  if (!est.empty()) {
    std::tie(band_lo, band_hi) =
        ExcitedBand(est.front().g, fs / static_cast<double>(est.front().n), f_lo, input_auto);
  }
  const auto combine = [&](const CompositeOptions& oo) {
    std::vector<CompositePoint> out(static_cast<std::size_t>(oo.points));
    for (int i = 0; i < oo.points; ++i) {
      CompositePoint& pt = out[static_cast<std::size_t>(i)];
      pt.f = f_lo * std::pow(f_hi / f_lo, static_cast<double>(i) / (oo.points - 1));
      std::fill(sum.begin(), sum.end(), cd(0.0, 0.0));
      double wsum = 0;
      const bool have_finest = !est.empty() && at(est.front(), pt.f, &finest);
      // Excited: inside the excited band (outside, below a sweep's start or beyond its end, what the
      // estimate holds is a start-up, a lead's transient or the band's edge seen through a window's
      // lobe: coherent, and not the response at f). Outside it, the longest window resolves the input
      // best: a shorter window whose input power at f is kOwnPower times the longest's gathers it from
      // the band through its wider lobe, and is left out.
      pt.excited = !have_finest || (pt.f >= band_lo && pt.f <= band_hi);
      // A single input's response by window, to size the longest window's own bias.
      const double eps_finest = have_finest ? eps_of(finest.data(), est.front().averages) : NAN;
      const auto response = [](const std::vector<cd>& v) { return v[1] / v[0].real(); };
      const bool single = m == 2 && have_finest && std::isfinite(eps_finest) && std::abs(finest[0]) > 0;
      // Its bias, as the next window's estimate shows it (Richardson: a window's resolution bias falls
      // as its length grows, about as 1 / T; the next window is about half as long, so the longest's
      // bias is about their difference, beyond what their random errors explain). Unknown (0) where
      // the next window has no estimate.
      pt.bias = 0;
      if (single && est.size() > 1 && at(est[1], pt.f, &g)) {
        const double eps_next = eps_of(g.data(), est[1].averages);
        const cd hl = response(finest);
        const double d = std::abs(response(g) - hl) / std::abs(hl);
        if (std::isfinite(eps_next) && std::isfinite(d))
          pt.bias = std::sqrt(std::max(0.0, d * d - eps_next * eps_next - eps_finest * eps_finest));
      }
      for (const Est& e : est) {
        const bool longest = e.n == est.front().n;
        if (!longest && !Resolves(oo, e.n, fs, pt.f)) continue;
        if (!at(e, pt.f, &g)) continue;
        if (!longest && !pt.excited && std::any_of(input_auto.begin(), input_auto.end(), [&](std::size_t d) {
              return g[d].real() > kOwnPower * finest[d].real();
            }))
          continue;
        const double eps = eps_of(g.data(), e.averages);
        if (!std::isfinite(eps) || eps <= 0) continue;
        const double weight = 1.0 / (eps * eps);
        wsum += weight;
        pt.bandwidth_hz += weight * NoiseBandwidthBins(oo.taper) * fs / static_cast<double>(e.n);
        for (std::size_t p = 0; p < pairs; ++p) sum[p] += weight * g[p];
        if (eps < pt.eps) pt.eps = eps, pt.averages = e.averages;
      }
      if (wsum > 0) {
        pt.g = sum;
        for (cd& x : pt.g) x /= wsum;
        pt.bandwidth_hz /= wsum;
      }
    }
    return out;
  };
  std::vector<CompositePoint> out = combine(o);
  // Without a model's time scale (crossid frf), the response's own: where it changes fast, a short
  // window's lobe averages it (a first order's magnitude, convex in f, comes out high), so the
  // windows too short for the first pass's |d ln H / d omega| are left out, as a fit's start model
  // would leave them out.
  if (!o.time_scale && m == 2) {
    CompositeOptions own = o;
    own.time_scale = OwnTimeScale(out, f_lo, f_hi);
    out = combine(own);
  }
  return out;
}

}  // namespace

Taper ParseTaper(const std::string& text) {
  if (text == "hann" || text == "hanning") return Taper::kHann;
  if (text == "rect" || text == "boxcar" || text == "rectangular") return Taper::kRectangular;
  throw Error(fmt::format("unknown taper \"{}\": use hann or rect", text));
}

bool WelchOptions::IsValid(std::string* why, std::string* field) const {
  const auto fail = [&](const std::string& m, const char* f) {
    if (why) *why = m;
    if (field) *field = f;
    return false;
  };
  if (window < 8)
    return fail(fmt::format("the window of {} samples is too short: at least 8", window), "window");
  if (window > kMaxWindow)
    return fail(fmt::format("the window of {} samples is too long: at most {}", window, kMaxWindow),
                "window");
  if (!(overlap >= 0 && overlap < 1))
    return fail(fmt::format("the overlap {} must be in [0, 1)", overlap), "overlap");
  if (window - static_cast<std::size_t>(std::floor(overlap * static_cast<double>(window))) < 1)
    return fail("the overlap leaves no step between segments", "overlap");
  return true;
}

bool CompositeOptions::IsValid(std::string* why, std::string* field) const {
  const auto fail = [&](const std::string& m, const char* f) {
    if (why) *why = m;
    if (field) *field = f;
    return false;
  };
  if (windows < 1 || windows > 12) return fail(fmt::format("{} windows: give 1 to 12", windows), "windows");
  if (!(overlap >= 0 && overlap <= 0.95))
    return fail(fmt::format("the overlap {} must be in [0, 0.95]", overlap), "overlap");
  if (!(window_time_scales > 0 && window_time_scales <= 1e6))
    return fail(fmt::format("{} time scales per window: give a number in (0, 1e6]", window_time_scales),
                "window_time_scales");
  if (points < 2 || points > 100000)
    return fail(fmt::format("{} frequencies: give 2 to 100000", points), "points");
  if (!(f_max_hz >= 0) || !std::isfinite(f_max_hz))
    return fail(
        fmt::format("the top frequency {} Hz must be positive (0: half the Nyquist frequency)", f_max_hz),
        "f_max_hz");
  return true;
}

double EquivalentAverages(std::size_t segments, std::size_t window, std::size_t step, Taper taper) {
  return segments == 0 ? 0.0 : EquivalentAveragesOf(segments, TaperWindow(window, taper), step);
}

FrequencyResponseEstimate WelchFrequencyResponse(const std::vector<Record>& records, double fs,
                                                 const WelchOptions& o) {
  CheckRecords(records, fs);
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  const std::size_t n = o.window;
  const std::size_t step = n - static_cast<std::size_t>(std::floor(o.overlap * static_cast<double>(n)));
  // Checked before anything of the window's size is allocated.
  std::size_t longest = 0;
  for (const Record& r : records) longest = std::max(longest, r.x.size());
  if (n > longest) {
    throw Error(fmt::format("the window of {} samples is longer than every record (the longest holds {})", n,
                            longest));
  }
  std::vector<SignalSet> sets;
  for (const Record& r : records) sets.push_back({r.x, r.y});
  const SpectralSums s = SumSpectra(sets, n, step, o.taper);
  const double scale = 1.0 / (fs * s.window_power * static_cast<double>(s.segments));
  FrequencyResponseEstimate out;
  out.segments = s.segments;
  out.window = n;
  const std::size_t bins = n / 2 + 1;
  out.bandwidth_hz.assign(bins, NoiseBandwidthBins(o.taper) * fs / static_cast<double>(n));
  for (std::size_t k = 0; k < bins; ++k) {
    out.freq_hz.push_back(static_cast<double>(k) * fs / static_cast<double>(n));
    FillFromSums(s, k, &out);
    const double one_sided = (k == 0 || (n % 2 == 0 && k == bins - 1)) ? 1.0 : 2.0;
    out.gxx.push_back(s.G(0, 0)[k].real() * scale * one_sided);
    out.gyy.push_back(s.G(1, 1)[k].real() * scale * one_sided);
    out.averages.push_back(s.equivalent);
    out.random_error.push_back(RandomError(out.coherence.back(), s.equivalent));
  }
  return out;
}

namespace {

// One frequency of the two-input estimate from the upper triangle of the 3 x 3 spectral matrix of
// (x1, x2, y) (SpectralSums' order: 11, 12, 1y, 22, 2y, yy) and its independent averages.
struct TwoInputSolution {
  cd h1, h2;
  double multiple_coherence;  // the output's part the two inputs explain
};
TwoInputSolution SolveTwoInput(const cd* u) {
  const cd g11 = u[0], g12 = u[1], g1y = u[2], g22 = u[3], g2y = u[4], gyy = u[5];
  const cd g21 = std::conj(g12);
  // [H1 H2]: the solution of G_xx H = G_xy (G_xx Hermitian: rows conj(X_a) X_b).
  const cd det = g11 * g22 - g12 * g21;
  const cd h1 = (g22 * g1y - g12 * g2y) / det, h2 = (g11 * g2y - g21 * g1y) / det;
  const cd explained = std::conj(h1) * g1y + std::conj(h2) * g2y;
  return {h1, h2, std::clamp(explained.real() / gyy.real(), 0.0, 1.0)};
}

void AppendTwoInput(double f, const cd* u, double equivalent, TwoInputResponse* out) {
  const cd g11 = u[0], g12 = u[1], g1y = u[2], g22 = u[3], g2y = u[4], gyy = u[5];
  const cd g21 = std::conj(g12), gy1 = std::conj(g1y), gy2 = std::conj(g2y);
  out->freq_hz.push_back(f);
  const TwoInputSolution sol = SolveTwoInput(u);
  out->h[0].push_back(sol.h1);
  out->h[1].push_back(sol.h2);
  out->input_coherence.push_back(std::norm(g12) / (g11.real() * g22.real()));
  // Conditioned on the other input.
  const auto partial = [&](const cd& gii, const cd& gij, const cd& gji, const cd& gjj, const cd& giy,
                           const cd& gjy, const cd& gyj) {
    const cd gii_j = gii - gij * gji / gjj, giy_j = giy - gij * gjy / gjj, gyy_j = gyy - gyj * gjy / gjj;
    return std::norm(giy_j) / (gii_j.real() * gyy_j.real());
  };
  const std::array<double, 2> pc = {partial(g11, g12, g21, g22, g1y, g2y, gy2),
                                    partial(g22, g21, g12, g11, g2y, g1y, gy1)};
  out->multiple_coherence.push_back(sol.multiple_coherence);
  for (std::size_t i = 0; i < 2; ++i) {
    const double c = std::clamp(pc[i], 0.0, 1.0);
    out->partial_coherence[i].push_back(c);
    // One input conditioned away: one average fewer (Bendat and Piersol, eq. 9.97).
    out->random_error[i].push_back(RandomError(c, std::max(0.0, equivalent - 1)));
  }
}

}  // namespace

namespace {

// The two-input records as signal sets (x1, x2, y), checked (equal lengths, finite samples, a
// positive rate); `longest` the longest record.
std::vector<SignalSet> TwoInputSets(const std::vector<TwoInputRecord>& records, double fs,
                                    std::size_t* longest) {
  std::vector<Record> check;
  std::vector<SignalSet> sets;
  *longest = 0;
  for (const TwoInputRecord& r : records) {
    if (r.x2.size() != r.x1.size()) throw Error("the two inputs' records differ in length");
    check.push_back({r.x1, r.y});
    check.push_back({r.x2, r.y});
    sets.push_back({r.x1, r.x2, r.y});
    *longest = std::max(*longest, r.x1.size());
  }
  CheckRecords(check, fs);
  return sets;
}

}  // namespace

TwoInputResponse WelchTwoInputResponse(const std::vector<TwoInputRecord>& records, double fs,
                                       const WelchOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  std::size_t longest = 0;
  const std::vector<SignalSet> sets = TwoInputSets(records, fs, &longest);
  const std::size_t n = o.window;
  const std::size_t step = n - static_cast<std::size_t>(std::floor(o.overlap * static_cast<double>(n)));
  if (n > longest) {
    throw Error(fmt::format("the window of {} samples is longer than every record (the longest holds {})", n,
                            longest));
  }
  const SpectralSums sums = SumSpectra(sets, n, step, o.taper);
  const std::size_t bins = n / 2 + 1, segments = sums.segments;
  const double equivalent = sums.equivalent;
  TwoInputResponse out;
  out.segments = segments;
  out.window = n;
  out.bandwidth_hz.assign(bins, NoiseBandwidthBins(o.taper) * fs / static_cast<double>(n));
  for (std::size_t k = 0; k < bins; ++k) {
    std::array<cd, 6> g;
    for (std::size_t p = 0; p < 6; ++p) g[p] = sums.g[p][k];
    AppendTwoInput(static_cast<double>(k) * fs / static_cast<double>(n), g.data(), equivalent, &out);
  }
  return out;
}

TwoInputResponse CompositeTwoInputResponse(const std::vector<TwoInputRecord>& records, double fs,
                                           const CompositeOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  std::size_t longest = 0;
  const std::vector<SignalSet> sets = TwoInputSets(records, fs, &longest);
  // Each window weighted by the random error of the two inputs' joint estimate: the multiple
  // coherence's, one average fewer.
  const std::vector<CompositePoint> points =
      CombineWindows(sets, longest, fs, o, [](const cd* g, double averages) {
        return RandomError(SolveTwoInput(g).multiple_coherence, std::max(0.0, averages - 1));
      });
  TwoInputResponse out;
  out.window = CompositeWindowLengths(longest, o.windows).front();
  for (const CompositePoint& pt : points) {
    out.bandwidth_hz.push_back(pt.bandwidth_hz);
    if (!pt.g.empty()) {
      // As the single-input composite: the best window's averages behind the errors.
      AppendTwoInput(pt.f, pt.g.data(), pt.averages, &out);
      continue;
    }
    const cd nan(std::nan(""), std::nan(""));
    out.freq_hz.push_back(pt.f);
    out.excited.push_back(pt.excited);
    for (std::size_t k = 0; k < 2; ++k) {
      out.h[k].push_back(nan);
      out.partial_coherence[k].push_back(0.0);
      out.random_error[k].push_back(std::numeric_limits<double>::infinity());
    }
    out.multiple_coherence.push_back(0.0);
    out.input_coherence.push_back(0.0);
  }
  return out;
}

FrequencyResponseEstimate TwoInputResponse::Response(int i) const {
  FrequencyResponseEstimate r;
  r.freq_hz = freq_hz;
  r.h = h[static_cast<std::size_t>(i)];
  r.coherence = partial_coherence[static_cast<std::size_t>(i)];
  r.random_error = random_error[static_cast<std::size_t>(i)];
  r.excited = excited;
  r.segments = segments;
  r.window = window;
  r.bandwidth_hz = bandwidth_hz;
  return r;
}

FrequencyResponseEstimate CompositeFrequencyResponse(const std::vector<Record>& records, double fs,
                                                     const CompositeOptions& o) {
  CheckRecords(records, fs);
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  std::size_t longest = 0;
  std::vector<SignalSet> sets;
  for (const Record& r : records) {
    longest = std::max(longest, r.x.size());
    sets.push_back({r.x, r.y});
  }
  // Each window weighted by its own random error, from its coherence (matrix [xx, xy, yy]).
  const std::vector<CompositePoint> points =
      CombineWindows(sets, longest, fs, o, [](const cd* g, double averages) {
        const double ex = g[0].real(), ey = g[2].real();
        return RandomError(ex > 0 && ey > 0 ? std::min(1.0, std::norm(g[1]) / (ex * ey)) : 0.0, averages);
      });
  FrequencyResponseEstimate out;
  for (const CompositePoint& pt : points) {
    out.bandwidth_hz.push_back(pt.bandwidth_hz);
    out.freq_hz.push_back(pt.f);
    out.excited.push_back(pt.excited);
    if (!pt.g.empty()) {
      const double gxx = pt.g[0].real(), gyy = pt.g[2].real();
      out.h.push_back(pt.g[1] / gxx);
      out.coherence.push_back(std::min(1.0, std::norm(pt.g[1]) / (gxx * gyy)));
      out.gxx.push_back(gxx);
      out.gyy.push_back(gyy);
      out.random_error.push_back(std::hypot(pt.eps, pt.bias));
      out.averages.push_back(pt.averages);
    } else {
      out.h.push_back(cd(std::nan(""), std::nan("")));
      out.coherence.push_back(0.0);
      out.gxx.push_back(0.0);
      out.gyy.push_back(0.0);
      out.random_error.push_back(std::numeric_limits<double>::infinity());
      out.averages.push_back(0.0);
    }
  }
  return out;
}

FrequencyResponseEstimate ClosedLoopResponse(const FrequencyResponseEstimate& rx,
                                             const FrequencyResponseEstimate& ry) {
  if (rx.freq_hz != ry.freq_hz) throw Error("internal: the two closed-loop responses have other frequencies");
  FrequencyResponseEstimate h = ry;
  for (std::size_t k = 0; k < h.freq_hz.size(); ++k) {
    h.h[k] = ry.h[k] / rx.h[k];
    h.coherence[k] = std::min(rx.coherence[k], ry.coherence[k]);
    if (k < h.excited.size()) h.excited[k] = rx.Excited(k) && ry.Excited(k);
    h.random_error[k] = std::hypot(rx.random_error[k], ry.random_error[k]);
    if (k < h.gxx.size() && k < rx.gyy.size()) h.gxx[k] = rx.gyy[k];  // the input's spectrum
    if (k < h.averages.size() && k < rx.averages.size())
      h.averages[k] = std::min(rx.averages[k], ry.averages[k]);
    if (k < h.bandwidth_hz.size() && k < rx.bandwidth_hz.size())
      h.bandwidth_hz[k] = std::max(rx.bandwidth_hz[k], ry.bandwidth_hz[k]);
  }
  return h;
}

std::vector<double> FrequencyResponseEstimate::MagnitudeDb() const {
  std::vector<double> m;
  for (const cd& v : h) m.push_back(20.0 * std::log10(std::abs(v)));
  return m;
}

std::vector<double> FrequencyResponseEstimate::PhaseDegUnwrapped() const {
  std::vector<double> p;
  for (const cd& v : h) p.push_back(std::arg(v) * 180.0 / std::numbers::pi);
  UnwrapInPlace(p, 360);
  return p;
}

std::vector<double> FrequencyResponseEstimate::RandomErrorDb() const {
  std::vector<double> e;
  for (double v : random_error) e.push_back(20.0 * std::log10(1.0 + v));
  return e;
}

std::vector<double> FrequencyResponseEstimate::RandomErrorDeg() const {
  std::vector<double> e;
  for (double v : random_error) e.push_back(v * 180.0 / std::numbers::pi);
  return e;
}

}  // namespace crossid
