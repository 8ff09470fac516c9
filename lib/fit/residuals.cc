#include "fit/residuals.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <cstring>
#include <future>
#include <limits>
#include <optional>

#include "common/dot.h"
#include "common/error.h"

namespace crossid {
namespace {

double Mean(std::span<const double> v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

// out[lag - lo] += sum_k x[k] y[k - lag] for lag = lo..hi (lo <= 0 <= hi allowed, k and k - lag
// inside both), in blocks of samples so that every lag of a block is summed while it is in cache
// (a dot product per lag would stream both series from memory once per lag).
void AddLaggedProducts(const double* x, const double* y, std::size_t n, int lo, int hi, double* out) {
  constexpr std::size_t kBlock = 2048;
  const long nl = static_cast<long>(n);
  for (std::size_t c0 = 0; c0 < n; c0 += kBlock) {
    const long b0 = static_cast<long>(c0), b1 = std::min<long>(nl, b0 + static_cast<long>(kBlock));
    for (int lag = lo; lag <= hi; ++lag) {
      const long k0 = std::max(b0, static_cast<long>(lag)), k1 = std::min(b1, nl + std::min(0, lag));
      if (k1 > k0) out[lag - lo] += Dot(x + k0, y + (k0 - lag), static_cast<std::size_t>(k1 - k0));
    }
  }
}

// sum_k x[k] x[k - lag] for lag = 0..max_lag, added to `out`.
void AddAutocovariance(const std::vector<double>& x, int max_lag, std::vector<double>* out) {
  AddLaggedProducts(x.data(), x.data(), x.size(), 0, max_lag, out->data());
}

struct Levinson {
  std::vector<std::vector<double>> a;  // a[p]: the order-p coefficients a1..ap
  std::vector<double> error;           // error[p]: the order-p prediction error variance
};

// Levinson-Durbin on autocovariances r[0..P]: every order's coefficients (a stable A(q) for a
// positive definite r, which a biased estimate is).
Levinson Recursion(const std::vector<double>& r, int max_order) {
  Levinson l;
  l.a.push_back({});
  l.error.push_back(r[0]);
  std::vector<double> a;
  double err = r[0];
  for (int p = 1; p <= max_order; ++p) {
    if (!(err > 1e-300 * r[0])) break;
    double acc = r[static_cast<std::size_t>(p)];
    for (int i = 1; i < p; ++i)
      acc += a[static_cast<std::size_t>(i - 1)] * r[static_cast<std::size_t>(p - i)];
    const double k = -acc / err;
    std::vector<double> next(static_cast<std::size_t>(p));
    for (int i = 1; i < p; ++i)
      next[static_cast<std::size_t>(i - 1)] =
          a[static_cast<std::size_t>(i - 1)] + k * a[static_cast<std::size_t>(p - i - 1)];
    next[static_cast<std::size_t>(p - 1)] = k;
    a = std::move(next);
    err *= (1 - k * k);
    l.a.push_back(a);
    l.error.push_back(err);
  }
  return l;
}

NoiseModel ChooseOrder(const std::vector<double>& r, double n, int max_order) {
  NoiseModel m;
  m.variance = r[0];
  m.innovation_variance = r[0];
  if (!(r[0] > 0)) return m;
  const Levinson l = Recursion(r, max_order);
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t p = 0; p < l.a.size(); ++p) {
    const double bic = n * std::log(std::max(l.error[p], 1e-300)) + static_cast<double>(p) * std::log(n);
    if (bic < best) {
      best = bic;
      m.a = l.a[p];
      m.innovation_variance = l.error[p];
    }
  }
  return m;
}

// A series streamed in blocks, with the `halo` samples before the block kept in front of it (zeros
// before the series' start): lagged products and filters read back into the halo, and no buffer
// is ever as long as the record (a 10-minute 2 kHz log would fault in 10 MB per series).
class Blocked {
 public:
  Blocked(std::size_t halo, std::size_t block) : halo_(halo), v_(halo + block, 0.0) {}
  double* cur() { return v_.data() + halo_; }
  /// After a block of `filled` samples: its last `halo` samples (and the halo's older ones when
  /// the block is shorter) become the next halo.
  void Shift(std::size_t filled) { std::memmove(v_.data(), v_.data() + filled, halo_ * sizeof(double)); }
  void Reset() { std::fill(v_.begin(), v_.end(), 0.0); }

 private:
  std::size_t halo_;
  std::vector<double> v_;
};

// The regression on the basis of an input, a block of rows at a time: the input itself, then its
// discrete Laguerre functions of pole a, L1 = sqrt(1 - a^2) q^-1 / (1 - a q^-1),
// L(i+1) = Li (q^-1 - a) / (1 - a q^-1) (orthonormal for a white input, so the regression is well
// conditioned), and the target; the lower triangle of the block's Gram matrix added by dot
// products of its columns. The stages are filled column by column: each is the recursion
// y[k] = a y[k-1] + c[k] with c from the stage before (computed ahead), so the chain a sample
// waits on is one multiply-add per stage, not the whole cascade (and that chain is split in four).
class BasisRegression {
 public:
  static constexpr int kBlock = 256;
  BasisRegression(int nl, double pole)
      : nl_(nl),
        a_(pole),
        gain_(std::sqrt(1 - pole * pole)),
        cols_(kBlock, nl + 2),
        gram_(Eigen::MatrixXd::Zero(nl + 2, nl + 2)),
        last_(static_cast<std::size_t>(nl) + 1, 0.0),
        c_(kBlock) {}
  void Reset() { std::fill(last_.begin(), last_.end(), 0.0); }
  /// The block's input column (m <= kBlock values) and target column, to be filled by the caller.
  double* Input() { return cols_.col(0).data(); }
  double* Target() { return cols_.col(nl_ + 1).data(); }
  /// Fills the Laguerre columns of the block of m rows from its input and adds the block.
  void Add(int m) {
    Stages(m);
    Flush(m);
  }
  Eigen::MatrixXd Gram() const { return gram_.selfadjointView<Eigen::Lower>(); }

 private:
  // The stages, column by column: each the recursion y[k] = a y[k-1] + c[k], c from the stage
  // before, computed four samples ahead as y[k] = a^4 y[k-4] + (c[k] + a c[k-1] + a^2 c[k-2] +
  // a^3 c[k-3]) so that four independent chains share the multiply-add's latency.
  void Stages(int m) {
    const double a2 = a_ * a_, a3 = a2 * a_, a4 = a2 * a2;
    for (int i = 1; i <= nl_; ++i) {
      const double* x = cols_.col(i - 1).data();
      double* y = cols_.col(i).data();
      const auto u = static_cast<std::size_t>(i);
      double b = last_[u - 1];
      for (int k = 0; k < m; ++k) {
        c_[static_cast<std::size_t>(k)] = i == 1 ? gain_ * b : b - a_ * x[k];
        b = x[k];
      }
      const double* c = c_.data();
      double st = last_[u];
      const int head = std::min(m, 4);
      for (int k = 0; k < head; ++k) y[k] = st = a_ * st + c[k];
      for (int k = 4; k < m; ++k)
        y[k] = a4 * y[k - 4] + ((c[k] + a_ * c[k - 1]) + (a2 * c[k - 2] + a3 * c[k - 3]));
    }
    Remember(m);
  }
  void Remember(int m) {
    for (int i = 0; i <= nl_; ++i) last_[static_cast<std::size_t>(i)] = cols_(m - 1, i);
  }
  void Flush(int m) {
    for (Eigen::Index a = 0; a < cols_.cols(); ++a)
      for (Eigen::Index b = 0; b <= a; ++b)
        gram_(a, b) += Dot(cols_.col(a).data(), cols_.col(b).data(), static_cast<std::size_t>(m));
  }
  int nl_;
  double a_, gain_;
  Eigen::MatrixXd cols_;  // column-major: input, nl Laguerre functions, target
  Eigen::MatrixXd gram_;
  std::vector<double> last_;  // each column's last value (input, stages) of the block before
  std::vector<double> c_;     // a stage's drive
};

// g^T G^-1 g of a Gram [G g; g^T tt]: the part of tt the regressors explain, and the solution.
double Explained(const Eigen::MatrixXd& gram, Eigen::VectorXd* b) {
  const Eigen::Index nb = gram.rows() - 1;
  const Eigen::MatrixXd G = gram.topLeftCorner(nb, nb);
  const Eigen::VectorXd g = gram.topRightCorner(nb, 1);
  // Pseudo-inverse by eigenvalues (a constant input leaves the basis rank deficient).
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);
  const double top = eig.eigenvalues().cwiseAbs().maxCoeff();
  Eigen::VectorXd inv = eig.eigenvalues();
  for (Eigen::Index i = 0; i < nb; ++i) inv(i) = top > 0 && inv(i) > 1e-12 * top ? 1.0 / inv(i) : 0.0;
  *b = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() * g;
  return std::max(0.0, g.dot(*b));
}

std::string PValue(double p) { return p < 1e-6 ? "p < 1e-6" : fmt::format("p = {:.2g}", p); }

}  // namespace

double NoiseModel::LowFrequencyGain() const {
  double a1 = 1;
  for (double x : a) a1 += x;
  return variance > 0 && a1 != 0 ? innovation_variance / (variance * a1 * a1) : 1.0;
}

std::string ResidualAnalysis::DependenceReason() const {
  return fmt::format(
      "the residuals depend on the input ({} at {:g} % confidence): the model misses {:.1f} % of the "
      "output's "
      "spread that the input explains (bar {:g} %); fit {:.1f} % of an attainable {:.1f} %",
      PValue(dependence_p), 100 * confidence, model_error_percent, max_model_error, fit, attainable_fit);
}

double NormalQuantile(double confidence) {
  const boost::math::normal n;
  return boost::math::quantile(n, 0.5 + 0.5 * confidence);
}

bool ResidualTestOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* w) {
    *why = w;
    return false;
  };
  if (!(lags >= 1 && lags <= 10000)) return fail("the residual lags must be 1..10000");
  if (!(confidence > 0.5 && confidence < 1)) return fail("the confidence must lie in (0.5, 1), e.g. 0.99");
  if (!(max_model_error >= 0 && max_model_error <= 100))
    return fail("the largest model error must be 0..100 % of the output");
  if (!(h > 0 && std::isfinite(h))) return fail("the sample interval must be positive");
  if (!(time_scale_s >= 0 && std::isfinite(time_scale_s))) return fail("the time scale must be finite");
  if (!(delay_s >= 0 && std::isfinite(delay_s))) return fail("the delay must be finite and not negative");
  if (!(max_noise_order >= 0 && max_noise_order <= 200)) return fail("the noise order must be 0..200");
  return true;
}

NoiseModel FitNoiseModel(const std::vector<const std::vector<double>*>& residuals, int max_order) {
  std::vector<double> r(static_cast<std::size_t>(max_order) + 1, 0.0);
  double n = 0;
  for (const std::vector<double>* e : residuals) {
    const double m = Mean(*e);
    std::vector<double> x(e->size());
    for (std::size_t k = 0; k < x.size(); ++k) x[k] = (*e)[k] - m;
    AddAutocovariance(x, max_order, &r);
    n += static_cast<double>(x.size());
  }
  if (n < 1) return {};
  for (double& v : r) v /= n;
  return ChooseOrder(r, n, std::min<int>(max_order, static_cast<int>(n / 10)));
}

namespace {

// The residual's autocovariance at lags 0..top over every segment (each segment's mean removed),
// divided by the sample count n.
template <typename ResidualAt>
std::vector<double> ResidualAutocovariance(const std::vector<ResidualSegment>& segs, int top, double n,
                                           const ResidualAt& residual_at) {
  constexpr std::size_t kBlock = 4096;
  std::vector<double> acov(static_cast<std::size_t>(top) + 1, 0.0);
  Blocked eb(static_cast<std::size_t>(top), kBlock);
  for (std::size_t j = 0; j < segs.size(); ++j) {
    eb.Reset();
    const std::size_t len = segs[j].y.size();
    for (std::size_t c0 = 0; c0 < len; c0 += kBlock) {
      const std::size_t m = std::min(kBlock, len - c0);
      double* e = eb.cur();
      for (std::size_t i = 0; i < m; ++i) e[i] = residual_at(j, c0 + i);
      for (int lag = 0; lag <= top; ++lag) acov[static_cast<std::size_t>(lag)] += Dot(e, e - lag, m);
      eb.Shift(m);
    }
  }
  for (double& v : acov) v /= n;
  return acov;
}

// Whiteness from the autocovariance: the correlations, their band, Ljung-Box Q, the noise's colour.
void Whiteness(const std::vector<double>& acov, double n, int max_order, const ResidualTestOptions& o,
               ResidualAnalysis* out) {
  ResidualAnalysis& r = *out;
  r.autocorr.assign(static_cast<std::size_t>(o.lags) + 1, 0.0);
  const double z = NormalQuantile(o.confidence);
  for (int k = 0; k <= o.lags; ++k)
    r.autocorr[static_cast<std::size_t>(k)] = acov[0] > 0 ? acov[static_cast<std::size_t>(k)] / acov[0] : 0;
  r.band = z / std::sqrt(n);
  double q = 0;
  for (int k = 1; k <= o.lags; ++k) {
    const double rho = r.autocorr[static_cast<std::size_t>(k)];
    q += rho * rho / (n - k);
    if (std::abs(rho) > r.band) ++r.auto_outside;
  }
  r.whiteness_q = n * (n + 2) * q;
  r.whiteness_p = boost::math::cdf(boost::math::complement(boost::math::chi_squared(o.lags), r.whiteness_q));
  r.white = r.whiteness_p >= 1 - o.confidence;
  std::vector<double> head(acov.begin(), acov.begin() + max_order + 1);
  r.noise = ChooseOrder(head, n, max_order);
}

// What the dependence test accumulates over the segments: the basis regressions of the prewhitened
// and the raw residual on the input, the prewhitened cross-covariance at lags -L..L, and the
// prewhitened series' sample count and energies.
// Records at least this long run their dependence pass beside the autocovariance (AnalyseResiduals).
constexpr double kSpeculateSamples = 100000;

struct DependenceSums {
  BasisRegression gw, graw;
  std::vector<double> cross;
  double nw = 0, ew2 = 0, vw2 = 0;
  DependenceSums(int nl, double pole, int lags) : gw(nl, pole), graw(nl, pole), cross(2 * lags + 1, 0.0) {}
};

// The residual prewhitened by the noise's A(q) and the input likewise, block by block: the
// residual regressed on the input's basis s0 samples back, and the cross-covariances.
template <typename ResidualAt>
void AccumulateDependence(const std::vector<ResidualSegment>& segs, const std::vector<double>& mu,
                          const std::vector<double>& a, std::size_t s0, const ResidualTestOptions& o,
                          const ResidualAt& residual_at, DependenceSums* sums) {
  constexpr std::size_t kBlock = 4096;
  const std::size_t na = a.size();
  const std::size_t halo = std::max({static_cast<std::size_t>(o.lags), na, s0}) + 1;
  BasisRegression &gw = sums->gw, &graw = sums->graw;
  std::vector<double>& cross = sums->cross;
  double &nw = sums->nw, &ew2 = sums->ew2, &vw2 = sums->vw2;
  Blocked eb(halo, kBlock), ub(halo, kBlock), ewb(halo, kBlock), vwb(halo, kBlock);
  for (std::size_t j = 0; j < segs.size(); ++j) {
    for (Blocked* b : {&eb, &ub, &ewb, &vwb}) b->Reset();
    gw.Reset();
    graw.Reset();
    const std::span<const double> u = segs[j].u;
    const std::size_t len = u.size();
    for (std::size_t c0 = 0; c0 < len; c0 += kBlock) {
      const std::size_t m = std::min(kBlock, len - c0);
      double *e = eb.cur(), *uu = ub.cur(), *ew = ewb.cur(), *vw = vwb.cur();
      for (std::size_t i = 0; i < m; ++i) {
        e[i] = residual_at(j, c0 + i);
        uu[i] = u[c0 + i] - mu[j];
      }
      // A(q) from the sample where its memory is full (zeros before: those rows add nothing).
      for (std::size_t i = 0; i < m; ++i) {
        if (c0 + i < na) {
          ew[i] = vw[i] = 0;
          continue;
        }
        double pe = e[i], pu = uu[i];
        const double *ep = e + i - 1, *up = uu + i - 1;  // the halo holds the samples before the block
        for (std::size_t t = 0; t < na; ++t) {
          pe += a[t] * *(ep - t);
          pu += a[t] * *(up - t);
        }
        ew[i] = pe;
        vw[i] = pu;
      }
      for (std::size_t b0 = 0; b0 < m; b0 += BasisRegression::kBlock) {
        const std::size_t mb = std::min<std::size_t>(BasisRegression::kBlock, m - b0);
        // The input s0 samples back (the halo holds it), and the target.
        std::copy(vw + b0 - s0, vw + b0 - s0 + mb, gw.Input());
        std::copy(ew + b0, ew + b0 + mb, gw.Target());
        gw.Add(static_cast<int>(mb));
        if (na == 0) continue;  // white: the prewhitened series are the raw ones, one regression is both
        std::copy(uu + b0 - s0, uu + b0 - s0 + mb, graw.Input());
        std::copy(e + b0, e + b0 + mb, graw.Target());
        graw.Add(static_cast<int>(mb));
      }
      const std::size_t start = c0 < na ? std::min(m, na - c0) : 0;  // whitened samples counted
      nw += static_cast<double>(m - start);
      ew2 += Dot(ew, ew, m);
      vw2 += Dot(vw, vw, m);
      // sum_k eps[k] v[k - lag]: past inputs from v's halo, and for negative lags
      // sum_k v[k] eps[k - lag'] (the input against past residuals) from eps's halo.
      for (int lag = 0; lag <= o.lags; ++lag)
        cross[static_cast<std::size_t>(lag + o.lags)] += Dot(ew, vw - lag, m);
      for (int lag = 1; lag <= o.lags; ++lag)
        cross[static_cast<std::size_t>(o.lags - lag)] += Dot(vw, ew - lag, m);
      for (Blocked* b : {&eb, &ub, &ewb, &vwb}) b->Shift(m);
    }
  }
}

// The prewhitened cross-correlation, its band and peak, and whether the input reacts to the output.
void CrossCorrelation(const DependenceSums& sums, const ResidualTestOptions& o, ResidualAnalysis* out) {
  ResidualAnalysis& r = *out;
  const std::vector<double>& cross = sums.cross;
  const double z = NormalQuantile(o.confidence);
  r.crosscorr.assign(cross.size(), 0.0);
  const double norm = std::sqrt(sums.ew2 * sums.vw2);
  double peak = 0, future_peak = 0, future_sq = 0;
  const double wband = z / std::sqrt(std::max(1.0, sums.nw));
  for (int lag = -o.lags; lag <= o.lags; ++lag) {
    const double c = norm > 0 ? cross[static_cast<std::size_t>(lag + o.lags)] / norm : 0;
    r.crosscorr[static_cast<std::size_t>(lag + o.lags)] = c;
    if (std::abs(c) > wband) (lag >= 0 ? r.cross_past_outside : r.cross_future_outside)++;
    if (lag < 0 && std::abs(c) > wband) future_sq += c * c;
    if (lag < 0) future_peak = std::max(future_peak, std::abs(c));
    if (lag >= 0 && std::abs(c) > peak) {
      peak = std::abs(c);
      r.cross_peak_lag = lag;
    }
  }
  r.feedback_percent = 100 * std::sqrt(future_sq);
  r.feedback = (r.cross_future_outside > 1 || future_peak > 1.5 * wband) &&
               r.feedback_percent > ResidualAnalysis::kFeedbackBar;
}

// The F test of the dependence, the noise's and the model error's size, the attainable fit.
void DependenceStatistics(const DependenceSums& sums, double n, std::size_t segments, std::size_t na,
                          const ResidualTestOptions& o, ResidualAnalysis* out) {
  ResidualAnalysis& r = *out;
  const int nb = r.basis;
  const double nw = sums.nw;
  const BasisRegression &gw = sums.gw, &graw = sums.graw;
  Eigen::VectorXd b;
  const Eigen::MatrixXd gram_w = gw.Gram(), gram_raw = na == 0 ? gram_w : graw.Gram();
  const double rss0 = gram_w(nb, nb), explained_w = std::min(rss0, Explained(gram_w, &b));
  const double dof = nw - nb * static_cast<double>(segments);
  if (rss0 > 0 && dof > 1) {
    const double rss1 = std::max(rss0 - explained_w, 1e-300 * rss0);
    r.dependence_f = (explained_w / nb) / (rss1 / dof);
    r.dependence_p =
        boost::math::cdf(boost::math::complement(boost::math::fisher_f(nb, dof), r.dependence_f));
  }
  r.dependence_significant = r.dependence_p < 1 - o.confidence;
  const double ee = gram_raw(nb, nb), explained = std::min(ee, Explained(gram_raw, &b));
  const double dof_raw = std::max(1.0, n - nb * static_cast<double>(segments));
  const double noise_var = std::max(0.0, ee - explained) / dof_raw;
  r.noise_std = std::sqrt(noise_var);
  // The model's error: what the basis explains, less what it explains of white noise by chance.
  r.model_error_std = std::sqrt(std::max(0.0, explained - nb * noise_var) / n);
  r.model_error_percent = r.output_std > 0 ? 100 * r.model_error_std / r.output_std : 0;
  r.attainable_fit = r.output_std > 0 ? 100.0 * (1.0 - r.noise_std / r.output_std)
                                      : -std::numeric_limits<double>::infinity();
  r.independent = !r.dependence_significant || r.model_error_percent <= o.max_model_error;
}

// The residual tests' reading, in words.
void Read(const ResidualTestOptions& o, ResidualAnalysis* out) {
  ResidualAnalysis& r = *out;
  std::vector<std::string> said;
  const int pct = static_cast<int>(std::lround(100 * o.confidence));
  if (!r.independent) {
    std::string where =
        r.cross_peak_lag >= 1 && r.cross_peak_lag <= 3
            ? fmt::format("the residuals follow the input {} samples earlier: the delay is probably wrong",
                          r.cross_peak_lag)
            : fmt::format(
                  "a gain, a pole or the delay is wrong (the correlation with past inputs peaks "
                  "at lag {})",
                  r.cross_peak_lag);
    said.push_back(fmt::format(
        "the residuals depend on the input (F = {:.3g}, {}): the model misses {:.1f} % of the output's "
        "spread that the input explains, above the {:g} % bar; {}",
        r.dependence_f, PValue(r.dependence_p), r.model_error_percent, o.max_model_error, where));
  } else if (r.dependence_significant) {
    said.push_back(fmt::format(
        "the residuals depend on the input (F = {:.3g}, {}) by {:.1f} % of the output's spread, within "
        "the {:g} % bar",
        r.dependence_f, PValue(r.dependence_p), r.model_error_percent, o.max_model_error));
  }
  if (!r.white) {
    said.push_back(fmt::format(
        "the residuals are coloured (Ljung-Box Q = {:.3g} over {} lags, {}; {} of them outside the {} % "
        "band): coloured sensor noise or dynamics the input does not drive; {}",
        r.whiteness_q, o.lags, PValue(r.whiteness_p), r.auto_outside, pct,
        r.noise.order() > 0
            ? fmt::format("the standard deviations allow for it (an AR({}) noise model)", r.noise.order())
            : std::string("too weakly for a noise model to pay (BIC), so the standard "
                          "deviations take them as white")));
  }
  if (r.feedback) {
    said.push_back(
        fmt::format("the input correlates with later residuals ({} negative lags, {:.1f} % of its spread): "
                    "the input reacts to the output, i.e. feedback (a pilot or controller correcting); "
                    "expect some bias",
                    r.cross_future_outside, r.feedback_percent));
  }
  if (said.empty()) said.push_back("white and independent of the input: nothing left to explain");
  for (const auto& s : said) r.reading += (r.reading.empty() ? "" : "; ") + s;
}

}  // namespace

ResidualAnalysis AnalyseResiduals(const std::vector<ResidualSegment>& segs, const ResidualTestOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw Error("residual analysis: " + why);
  ResidualAnalysis r;
  r.lags = o.lags;
  r.confidence = o.confidence;
  r.max_model_error = o.max_model_error;
  const int nl = 8, nb = 1 + nl;
  // The output's spread and the fit, each segment's residual and input means.
  double n = 0, ysum = 0, sq = 0;
  std::vector<double> me, mu;
  for (const ResidualSegment& s : segs) {
    if (s.y.size() != s.yhat.size() || s.y.size() != s.u.size())
      throw Error("residual analysis: the output, model output and input differ in length");
    double es = 0;
    for (std::size_t k = 0; k < s.y.size(); ++k) {
      const double e = s.y[k] - s.yhat[k];
      sq += e * e;
      es += e;
      ysum += s.y[k];
    }
    n += static_cast<double>(s.y.size());
    me.push_back(s.y.empty() ? 0 : es / static_cast<double>(s.y.size()));
    mu.push_back(Mean(s.u));
  }
  const int max_order = std::min<int>(o.max_noise_order, static_cast<int>(n / 20));
  if (n < 4.0 * (nb + o.lags) || n < 50)
    throw Error(fmt::format("residual analysis: {} samples are too few for {} lags", n, o.lags));
  const double ymean = ysum / n;
  double yy = 0;
  for (const ResidualSegment& s : segs)
    for (double v : s.y) yy += (v - ymean) * (v - ymean);
  r.output_std = std::sqrt(yy / n);
  r.fit = yy > 0 ? 100.0 * (1.0 - std::sqrt(sq / yy)) : -std::numeric_limits<double>::infinity();
  const auto residual_at = [&](std::size_t j, std::size_t k) {
    return segs[j].y[k] - segs[j].yhat[k] - me[j];
  };

  // Dependence on the input: prewhitened by the noise's A(q), the residual regressed on the
  // basis of the input; on the raw series, the same regression gives the model's own error.
  r.basis = nb;
  const double tau = o.time_scale_s > 0 ? o.time_scale_s : 2 * o.h;
  r.basis_pole = std::clamp(std::exp(-o.h / tau), 0.0, 0.995);
  const long delay_samples = std::lround(o.delay_s / o.h);
  // Lag 0 is left out: a controller (or a simulated pilot) acting on the same sample's
  // measurement puts that sample's noise into the input (feedback, not a model error).
  const auto s0 = static_cast<std::size_t>(std::max(1L, delay_samples - 2));
  // The dependence pass needs the noise's A(q), which the autocovariance gives; for a fit's own long
  // record (likely_white) it is run meanwhile on another thread as for a white residual (A = 1)
  // and kept when the residual is white: the same sums, in about half the time.
  const double pole = r.basis_pole;  // (r is written meanwhile: the thread reads none of it)
  const auto dependence = [&](const std::vector<double>& a) {
    DependenceSums d(nl, pole, o.lags);
    AccumulateDependence(segs, mu, a, s0, o, residual_at, &d);
    return d;
  };
  std::future<DependenceSums> as_white;
  if (o.likely_white && n >= kSpeculateSamples)
    as_white = std::async(std::launch::async, [&] { return dependence(std::vector<double>{}); });

  // The residual's autocovariance: its correlations, its whiteness, its colour.
  Whiteness(ResidualAutocovariance(segs, std::max(o.lags, max_order), n, residual_at), n, max_order, o, &r);

  std::optional<DependenceSums> white_sums;
  if (as_white.valid()) white_sums.emplace(as_white.get());
  const DependenceSums sums =
      r.noise.a.empty() && white_sums ? std::move(*white_sums) : dependence(r.noise.a);
  CrossCorrelation(sums, o, &r);
  DependenceStatistics(sums, n, segs.size(), r.noise.a.size(), o, &r);
  Read(o, &r);
  return r;
}

ResidualAnalysis AnalyseResiduals(std::span<const double> residual, std::span<const double> input, int lags,
                                  double confidence) {
  const std::vector<double> zero(residual.size(), 0.0);
  ResidualTestOptions o;
  o.lags = lags;
  o.confidence = confidence;
  o.h = 1;
  return AnalyseResiduals({{residual, zero, input}}, o);
}

}  // namespace crossid
