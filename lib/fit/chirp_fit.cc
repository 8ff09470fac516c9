// Fitting a flown sweep with Ceres (the excitation stage itself needs no Ceres).
#include "fit/chirp_fit.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/error.h"
#include "fit/estimator.h"
#include "fit/solver.h"

namespace crossid {
namespace {

constexpr int kMaxCoef = 8;

// Residual of one sample: u_i - (offset + A sin(sum_j c_j s^j)), s = tau_i / T.
// Parameters: [offset, A, c_0 .. c_degree].
struct SweepResidual {
  SweepResidual(const std::vector<double>& s, std::span<const double> u, int degree)
      : s_(s), u_(u), degree_(degree) {}
  template <typename T>
  bool operator()(T const* const* params, T* r) const {
    const T* p = params[0];
    for (std::size_t i = 0; i < s_.size(); ++i) {
      T ph = p[2 + degree_];
      for (int j = degree_ - 1; j >= 0; --j) ph = ph * s_[i] + p[2 + j];  // Horner
      r[i] = T(u_[i]) - (p[0] + p[1] * sin(ph));
    }
    return true;
  }
  const std::vector<double>& s_;
  std::span<const double> u_;
  int degree_;
};

struct Crossings {
  std::vector<double> tau;
  bool first_up = true;
};

// Zero crossings of u - level with hysteresis (the signal must leave a band of +-h between
// crossings), each placed by linear interpolation.
Crossings FindCrossings(const std::vector<double>& tau, std::span<const double> u, double level, double h) {
  Crossings c;
  int state = 0;  // -1 below -h, +1 above +h
  std::size_t last_i = 0;
  for (std::size_t i = 0; i < u.size(); ++i) {
    const double x = u[i] - level;
    const int s = x > h ? 1 : x < -h ? -1 : 0;
    if (s == 0) continue;
    if (state != 0 && s != state) {
      // Find the actual sign change between last_i and i.
      std::size_t j = last_i;
      while (j + 1 < i && (u[j + 1] - level) * state > 0) ++j;
      const double a = u[j] - level, b = u[j + 1] - level;
      const double w = (a == b) ? 0.5 : a / (a - b);
      if (c.tau.empty()) c.first_up = s > 0;
      c.tau.push_back(tau[j] + w * (tau[j + 1] - tau[j]));
    }
    state = s;
    last_i = i;
  }
  return c;
}

ChirpModelFit FitModel(const std::vector<double>& s, std::span<const double> u, double T, int degree,
                       const Crossings& cr, double level, double amp0) {
  // Initial phase polynomial: least squares of phase(s_i) = i pi (+ pi when the first
  // crossing goes down) over the crossings.
  const int n = static_cast<int>(cr.tau.size());
  Eigen::MatrixXd A(n, degree + 1);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const double si = cr.tau[static_cast<std::size_t>(i)] / T;
    double pw = 1;
    for (int j = 0; j <= degree; ++j) {
      A(i, j) = pw;
      pw *= si;
    }
    b(i) = std::numbers::pi * i + (cr.first_up ? 0.0 : std::numbers::pi);
  }
  const Eigen::VectorXd c0 = A.colPivHouseholderQr().solve(b);
  std::vector<double> p(static_cast<std::size_t>(3 + degree), 0.0);
  p[0] = level;
  p[1] = amp0;
  for (int j = 0; j <= degree; ++j) p[static_cast<std::size_t>(2 + j)] = c0(j);

  ceres::Problem problem;
  auto* cost = new ceres::DynamicAutoDiffCostFunction<SweepResidual, 4>(new SweepResidual(s, u, degree));
  cost->AddParameterBlock(3 + degree);
  cost->SetNumResiduals(static_cast<int>(s.size()));
  problem.AddResidualBlock(cost, nullptr, p.data());
  ceres::Solver::Options so = QuietSolverOptions();
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) throw Error("the sweep fit did not converge: " + summary.message);
  ChirpModelFit f;
  f.offset = p[0];
  f.amplitude = p[1];
  f.phase_coefficients.assign(p.begin() + 2, p.end());
  if (f.amplitude < 0) {  // A sin(x) = -A sin(x + pi)
    f.amplitude = -f.amplitude;
    f.phase_coefficients[0] += std::numbers::pi;
  }
  f.phase_coefficients[0] = std::remainder(f.phase_coefficients[0], 2 * std::numbers::pi);
  std::vector<double> model(s.size()), res(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    double ph = 0, pw = 1;
    for (double c : f.phase_coefficients) {
      ph += c * pw;
      pw *= s[i];
    }
    model[i] = f.offset + f.amplitude * std::sin(ph);
    res[i] = u[i] - model[i];
  }
  f.rms_residual = Rms(res);
  f.fit_percent = FitPercent(u, model);
  return f;
}

double InstFreq(const std::vector<double>& c, double tau, double T) {
  // f = (1 / 2 pi) d phase / d tau, phase = sum c_j (tau/T)^j.
  double d = 0, pw = 1;
  const double s = tau / T;
  for (std::size_t j = 1; j < c.size(); ++j) {
    d += static_cast<double>(j) * c[j] * pw;
    pw *= s;
  }
  return d / (2 * std::numbers::pi * T);
}

}  // namespace

bool ChirpFitOptions::IsValid(std::string* why) const {
  if (phase_degree < 2 || phase_degree > kMaxCoef - 1) {
    if (why) *why = fmt::format("the phase polynomial degree must be 2..{}", kMaxCoef - 1);
    return false;
  }
  return true;
}

double ChirpFitResult::FrequencyAt(double tau) const {
  return InstFreq(polynomial.phase_coefficients, tau, t1 - t0);
}

ChirpFitResult FitChirp(const Dataset& w, const std::string& channel, const ChirpFitOptions& opt,
                        const std::optional<ChirpOptions>& profile) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  const std::string where = w.source().empty() ? "dataset" : w.source();
  const auto& u = w.Get(channel);
  for (double v : u) {
    if (std::isnan(v))
      throw Error(where, fmt::format("channel {} has missing (nan) samples in the window", channel));
  }
  ChirpFitResult r;
  r.channel = channel;
  r.t0 = w.t().front();
  r.t1 = w.t().back();
  const double T = r.t1 - r.t0;
  std::vector<double> tau(w.size()), s(w.size());
  for (std::size_t i = 0; i < w.size(); ++i) {
    tau[i] = w.t()[i] - r.t0;
    s[i] = tau[i] / T;
  }
  std::vector<double> sorted(u.begin(), u.end());
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  const double level = sorted[sorted.size() / 2];
  std::vector<double> dev(u.size());
  for (std::size_t i = 0; i < u.size(); ++i) dev[i] = u[i] - level;
  const double rms = Rms(dev);
  const Crossings cr = FindCrossings(tau, u, level, 0.3 * rms);
  r.zero_crossings = cr.tau.size();
  if (cr.tau.size() < 6) {
    throw Error(where,
                fmt::format("{}: {} zero crossings in {:.1f}-{:.1f} s: not a sweep (a sweep needs several "
                            "cycles; check the channel and the range)",
                            channel, cr.tau.size(), r.t0, r.t1));
  }
  const double amp0 = std::sqrt(2.0) * rms;
  r.linear = FitModel(s, u, T, 2, cr, level, amp0);
  r.polynomial = FitModel(s, u, T, opt.phase_degree, cr, level, amp0);
  r.linear.f0_hz = InstFreq(r.linear.phase_coefficients, 0, T);
  r.linear.k_hz_per_s = (InstFreq(r.linear.phase_coefficients, T, T) - r.linear.f0_hz) / T;
  r.polynomial.f0_hz = InstFreq(r.polynomial.phase_coefficients, 0, T);
  r.polynomial.k_hz_per_s = (InstFreq(r.polynomial.phase_coefficients, T, T) - r.polynomial.f0_hz) / T;
  // Instantaneous frequency over the window (and its range, on a fine grid).
  r.band_lo_hz = 1e300;
  r.band_hi_hz = -1e300;
  for (int i = 0; i <= 400; ++i) {
    const double ti = T * i / 400.0;
    const double fp = InstFreq(r.polynomial.phase_coefficients, ti, T);
    const double fl = InstFreq(r.linear.phase_coefficients, ti, T);
    r.band_lo_hz = std::min(r.band_lo_hz, fp);
    r.band_hi_hz = std::max(r.band_hi_hz, fp);
    r.max_nonlinearity_hz = std::max(r.max_nonlinearity_hz, std::abs(fp - fl));
  }
  const int steps = std::max(1, static_cast<int>(std::round(T)));
  for (int i = 0; i <= steps; ++i) {
    const double ti = T * i / steps;
    r.tau.push_back(ti);
    r.freq_hz.push_back(InstFreq(r.polynomial.phase_coefficients, ti, T));
    r.freq_linear_hz.push_back(InstFreq(r.linear.phase_coefficients, ti, T));
  }
  if (profile) {
    r.has_profile = true;
    double sq = 0;
    for (std::size_t i = 0; i < r.tau.size(); ++i) {
      double ph, fprof;
      ChirpPhase(*profile, std::min(r.tau[i], profile->duration_s), &ph, &fprof);
      r.freq_profile_hz.push_back(fprof);
      const double e = r.freq_hz[i] - fprof;
      sq += e * e;
      r.profile_freq_max_hz = std::max(r.profile_freq_max_hz, std::abs(e));
    }
    r.profile_freq_rms_hz = std::sqrt(sq / static_cast<double>(r.tau.size()));
    r.amplitude_ratio = r.polynomial.amplitude / profile->amplitude;
    const double k_prof = (profile->f1_hz - profile->f0_hz) / profile->duration_s;
    r.rise_ratio = r.polynomial.k_hz_per_s / k_prof;
    r.profile_band_lo_hz = profile->f0_hz;
    r.profile_band_hi_hz = profile->f1_hz;
  }
  return r;
}

}  // namespace crossid
