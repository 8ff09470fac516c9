#include "ground/ground.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <numbers>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "fit/estimator.h"
#include "fit/oscillation.h"
#include "log/log_reader.h"

namespace crossid {
namespace {

double Num(const YAML::Node& n, const std::string& name, const std::string& key) {
  if (!n || !n.IsScalar()) throw Error(name, fmt::format("{} must be a number", key));
  const auto v = ParseDouble(n.Scalar());
  if (!v || !std::isfinite(*v))
    throw Error(name, fmt::format("{} must be a number, found \"{}\"", key, n.Scalar()));
  return *v;
}

std::vector<double> List(const YAML::Node& n, const std::string& name, const std::string& key) {
  if (!n || !n.IsSequence()) throw Error(name, fmt::format("{} must be a list of numbers", key));
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(Num(n[i], name, fmt::format("{}[{}]", key, i)));
  return out;
}

std::string Str(const YAML::Node& n, const std::string& name, const std::string& key) {
  if (!n || !n.IsScalar()) throw Error(name, fmt::format("{} must be a name", key));
  return n.Scalar();
}

void RequireMap(const YAML::Node& n, const std::string& name, const std::string& key, const char* what) {
  if (!n.IsMap()) throw Error(name, fmt::format("{} must be a map ({})", key, what));
}

// A result computed from the file's numbers must be finite: extreme inputs are the file's fault.
double Finite(double v, const std::string& name, const std::string& what) {
  if (!std::isfinite(v))
    throw Error(name, fmt::format("{} is not a finite number: check the values it comes from", what));
  return v;
}

YAML::Node Pick(const YAML::Node& axis, const YAML::Node& top, const char* key) {
  if (axis && axis[key]) return axis[key];
  if (top && top[key]) return top[key];
  return YAML::Node(YAML::NodeType::Undefined);  // a default Node is a (defined) null
}

TrifilarGeometry ReadGeometry(const YAML::Node& axis, const YAML::Node& top, const std::string& name,
                              const std::string& where) {
  TrifilarGeometry g;
  const YAML::Node L = Pick(axis, top, "length");
  if (!L) throw Error(name, where + ".length (the string length) is missing");
  g.length = Num(L, name, where + ".length");
  const auto r = List(Pick(axis, top, "radii"), name, where + ".radii");
  const auto a = List(Pick(axis, top, "angles"), name, where + ".angles");
  if (r.size() != 3 || a.size() != 3) throw Error(name, where + ": radii and angles need three values each");
  double sum = 0;
  for (int i = 0; i < 3; ++i) {
    g.radii[i] = r[static_cast<std::size_t>(i)];
    g.angles_deg[i] = a[static_cast<std::size_t>(i)];
    sum += g.angles_deg[i];
    if (!(g.radii[i] > 0)) throw Error(name, fmt::format("{}.radii[{}] must be positive", where, i));
  }
  if (!(g.length > 0)) throw Error(name, where + ".length must be positive");
  if (std::abs(sum - 360) > 0.5) {
    throw Error(name,
                fmt::format("{}.angles sum to {:g} degrees, not 360: each is the angle at the axis between "
                            "the two other strings",
                            where, sum));
  }
  for (int i = 0; i < 3; ++i) {
    if (!(g.angles_deg[i] > 0 && g.angles_deg[i] < 180)) {
      throw Error(
          name, fmt::format("{}.angles[{}] = {:g} degrees: the rotation axis (through the CG) is not inside "
                            "the strings' triangle; a trifilar rig needs every angle below 180",
                            where, i, g.angles_deg[i]));
    }
  }
  if (const YAML::Node s = Pick(axis, top, "length_std")) g.length_std = Num(s, name, where + ".length_std");
  if (const YAML::Node s = Pick(axis, top, "radius_std")) g.radius_std = Num(s, name, where + ".radius_std");
  return g;
}

std::vector<double> ReadPeriods(const YAML::Node& n, const std::string& name, const std::string& where) {
  if (n["periods"]) return List(n["periods"], name, where + ".periods");
  if (n["times"]) {
    if (!n["cycles"])
      throw Error(name, where + ": times need cycles (how many whole oscillations each time holds)");
    const double c = Num(n["cycles"], name, where + ".cycles");
    if (!(c >= 1)) throw Error(name, where + ".cycles must be at least 1");
    std::vector<double> p = List(n["times"], name, where + ".times");
    for (double& v : p) v /= c;
    return p;
  }
  return {};
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double SampleStd(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  const double m = Mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

std::string DirOf(const std::string& path) {
  const auto s = path.find_last_of('/');
  return s == std::string::npos ? "." : path.substr(0, s);
}

}  // namespace

double TrifilarInertia(double m, double T, const TrifilarGeometry& g, double gravity) {
  const double l1 = g.radii[0], l2 = g.radii[1], l3 = g.radii[2];
  const double s1 = std::sin(g.angles_deg[0] * std::numbers::pi / 180),
               s2 = std::sin(g.angles_deg[1] * std::numbers::pi / 180),
               s3 = std::sin(g.angles_deg[2] * std::numbers::pi / 180);
  const double num = l1 * s1 + l2 * s2 + l3 * s3;
  const double den = l2 * l3 * s1 + l1 * l3 * s2 + l1 * l2 * s3;  // ERRATA: l1 l3 in the middle term
  return m * gravity * l1 * l2 * l3 * T * T / (4 * std::numbers::pi * std::numbers::pi * g.length) * num /
         den;
}

std::vector<AxisResult> ComputeInertia(const YAML::Node& rig, const std::string& name) {
  if (!rig || !rig.IsMap()) throw Error(name, "a rig file is a YAML map (mass, axes, ...)");
  const double mass = Num(rig["mass"], name, "mass");
  if (!(mass > 0)) throw Error(name, "mass must be positive");
  const YAML::Node axes = rig["axes"];
  if (!axes || !axes.IsMap() || axes.size() == 0) throw Error(name, "axes: give at least one of xx, yy, zz");
  const double period_std_default = rig["period_std"] ? Num(rig["period_std"], name, "period_std") : 0.0;
  std::vector<AxisResult> out;
  for (const auto& kv : axes) {
    const std::string axis = Str(kv.first, name, "an axis of axes");
    if (axis != "xx" && axis != "yy" && axis != "zz") {
      throw Error(name, fmt::format("axes.{}: an axis is xx, yy or zz", QuoteForMessage(axis)));
    }
    const YAML::Node a = kv.second;
    const std::string where = "axes." + axis;
    RequireMap(a, name, where, "periods or times with cycles, or a record; length, radii, angles");
    const TrifilarGeometry g = ReadGeometry(a, rig, name, where);
    AxisResult r;
    r.axis = axis;
    r.periods = ReadPeriods(a, name, where);
    if (r.periods.empty() && a["record"]) {
      // The on-board IMU logged the oscillation: fit a damped sinusoid to the angle.
      const std::string log = DirOf(name) + "/" + Str(a["record"], name, where + ".record");
      const std::string chan = a["channel"] ? Str(a["channel"], name, where + ".channel")
                                            : (axis == "zz"   ? "psi"
                                               : axis == "xx" ? "phi"
                                                              : "theta");
      const LogReadResult lr = ReadLog(log);
      const DampedSine ds = FitDampedSine(lr.data.t(), lr.data.Get(chan));
      r.damping_ratio = ds.zeta;
      r.periods = {ds.period_undamped};  // the damping correction: T_n = T_d sqrt(1 - zeta^2)
    }
    if (r.periods.empty()) throw Error(name, where + ": give periods, cycles with times, or a record");
    const double period_std =
        a["period_std"] ? Num(a["period_std"], name, where + ".period_std") : period_std_default;
    for (double T : r.periods) {
      if (!(T > 0)) throw Error(name, where + ": periods must be positive");
      const double J = Finite(TrifilarInertia(mass, T, g), name,
                              fmt::format("{}: the inertia from a period of {:g} s", where, T));
      // The radius of gyration this implies; a rigid vehicle on the rig cannot be a point on the axis.
      const double k = std::sqrt(J / mass);
      const double rmin = std::min({g.radii[0], g.radii[1], g.radii[2]});
      if (k < 0.02 * rmin) {
        throw Error(
            name, fmt::format("{}: a period of {:g} s is too short for this rig (radius of gyration {:.2g} m "
                              "with strings {:.2g} m from the axis): check the period and the lengths",
                              where, T, k, rmin));
      }
      r.J_trials.push_back(J);
    }
    // The platform, measured empty, is subtracted.
    const YAML::Node pf = a["platform"] ? a["platform"] : rig["platform"];
    if (pf) {
      RequireMap(pf, name, "platform", "mass, periods or times with cycles");
      const double pm = Num(pf["mass"], name, "platform.mass");
      const std::vector<double> pp = ReadPeriods(pf, name, "platform");
      if (pp.empty()) throw Error(name, "platform: give its periods (or cycles with times)");
      if (!(pm > 0 && pm < mass))
        throw Error(name, "platform.mass must be positive and below the mass hung with it");
      std::vector<double> pj;
      for (double T : pp) pj.push_back(TrifilarInertia(pm, T, g));
      r.platform_J = Mean(pj);
    }
    const double n = static_cast<double>(r.J_trials.size());
    r.J = Mean(r.J_trials) - r.platform_J;
    if (!(r.J > 0))
      throw Error(name, where + ": the platform's inertia exceeds the total: check its mass and periods");
    r.std_spread = SampleStd(r.J_trials) / std::sqrt(n);
    // First-order propagation of the stated uncertainties through eq. 3.18 (mean of n trials).
    const double Tm = Mean(r.periods);
    const double dJ_dT = 2 * (r.J + r.platform_J) / Tm;
    const double dJ_dL = -(r.J + r.platform_J) / g.length;
    double var = std::pow(dJ_dT * period_std, 2) / n + std::pow(dJ_dL * g.length_std, 2);
    for (int i = 0; i < 3; ++i) {
      TrifilarGeometry up = g, dn = g;
      const double h = 1e-6 * g.radii[i];
      up.radii[i] += h;
      dn.radii[i] -= h;
      const double d = (TrifilarInertia(mass, Tm, up) - TrifilarInertia(mass, Tm, dn)) / (2 * h);
      var += std::pow(d * g.radius_std, 2);
    }
    r.std_measurement = std::sqrt(var);
    r.std = std::hypot(r.std_spread, r.std_measurement);
    Finite(r.J, name, where + ": the inertia");
    Finite(r.std, name, where + ": the inertia's standard deviation");
    out.push_back(r);
  }
  return out;
}

CgResult ComputeCg(const YAML::Node& ph, const std::string& name) {
  if (!ph || !ph.IsMap()) throw Error(name, "a photo file is a YAML map (scale, centre, photos)");
  const double scale = Num(ph["scale"], name, "scale");
  if (!(scale > 0)) throw Error(name, "scale (metres per pixel) must be positive");
  const std::vector<double> c = List(ph["centre"], name, "centre");
  if (c.size() != 2) throw Error(name, "centre is [u, v], the geometric centre's pixel");
  CgResult r;
  r.axis_u = "x";
  r.axis_v = "y";
  if (const YAML::Node ax = ph["axes"]) {
    if (!ax.IsSequence() || ax.size() != 2)
      throw Error(name, "axes must be a list of two body axes, e.g. [x, y]");
    r.axis_u = Str(ax[0], name, "axes[0]");
    r.axis_v = Str(ax[1], name, "axes[1]");
    for (const std::string* a : {&r.axis_u, &r.axis_v}) {
      if (*a != "x" && *a != "y" && *a != "z")
        throw Error(name, fmt::format("axes: {} is not x, y or z", QuoteForMessage(*a)));
    }
    if (r.axis_u == r.axis_v) throw Error(name, "axes: the two axes must differ");
  }
  const YAML::Node photos = ph["photos"];
  if (!photos || !photos.IsSequence() || photos.size() < 3) {
    throw Error(name, "photos: at least three suspension photos are needed (two lines always meet)");
  }
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> lines;
  for (std::size_t i = 0; i < photos.size(); ++i) {
    const std::string w = fmt::format("photos[{}]", i);
    RequireMap(photos[i], name, w, "suspension and plumb pixels");
    const std::vector<double> s = List(photos[i]["suspension"], name, w + ".suspension");
    const std::vector<double> p = List(photos[i]["plumb"], name, w + ".plumb");
    if (s.size() != 2 || p.size() != 2) throw Error(name, w + ": suspension and plumb are [u, v] pixels");
    const Eigen::Vector2d a((s[0] - c[0]) * scale, (s[1] - c[1]) * scale),
        q((p[0] - c[0]) * scale, (p[1] - c[1]) * scale);
    Eigen::Vector2d d = q - a;
    if (d.norm() < 1e-12) throw Error(name, w + ": the two points of a plumb line coincide");
    d.normalize();
    const Eigen::Matrix2d P = Eigen::Matrix2d::Identity() - d * d.transpose();  // projector off the line
    A += P;
    b += P * a;
    lines.push_back({a, d});
  }
  // Nearly parallel lines leave the intersection undetermined.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(A);
  if (es.eigenvalues()(0) < 1e-3 * es.eigenvalues()(1)) {
    throw Error(name, "the plumb lines are nearly parallel: suspend the vehicle from points further apart");
  }
  const Eigen::Vector2d x = A.ldlt().solve(b);
  double sq = 0;
  for (const auto& [a, d] : lines) {
    const Eigen::Vector2d e = (x - a) - d * d.dot(x - a);
    sq += e.squaredNorm();
  }
  r.u = Finite(x(0), name, "the CG's " + r.axis_u);
  r.v = Finite(x(1), name, "the CG's " + r.axis_v);
  r.distance = x.norm();
  r.rms_line_distance = std::sqrt(sq / static_cast<double>(lines.size()));
  r.lines = lines.size();
  return r;
}

double PolyFit::Eval(double x) const {
  double y = 0;
  for (double c : coefficients) y = y * x + c;
  return y;
}

PolyFit FitPolynomial(const std::vector<double>& x, const std::vector<double>& y, int degree) {
  const std::size_t n = x.size();
  if (n != y.size() || n < static_cast<std::size_t>(degree) + 2)
    throw Error("too few points for the polynomial fit");
  PolyFit f;
  f.mu1 = 0;
  for (double v : x) f.mu1 += v;
  f.mu1 /= static_cast<double>(n);
  double s = 0;
  for (double v : x) s += (v - f.mu1) * (v - f.mu1);
  f.mu2 = std::sqrt(s / static_cast<double>(n - 1));
  if (!(f.mu2 > 0)) throw Error("the abscissa does not vary: nothing to fit");
  // Eq. 3.20: fit on x^ = (x - mu1) / mu2, well conditioned.
  Eigen::MatrixXd V(static_cast<Eigen::Index>(n), degree + 1);
  Eigen::VectorXd Y(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const double xh = (x[i] - f.mu1) / f.mu2;
    double p = 1;
    for (int j = degree; j >= 0; --j) {
      V(static_cast<Eigen::Index>(i), j) = p;
      p *= xh;
    }
    Y(static_cast<Eigen::Index>(i)) = y[i];
  }
  const Eigen::VectorXd ch = V.colPivHouseholderQr().solve(Y);
  // Back to the original abscissa: sum c_j ((x - mu1)/mu2)^(deg - j), expanded.
  std::vector<double> poly(static_cast<std::size_t>(degree) + 1, 0.0);  // highest power first
  for (int j = 0; j <= degree; ++j) {
    const int k = degree - j;  // power of x^
    // ((x - mu1)/mu2)^k = sum_m C(k, m) x^m (-mu1)^(k-m) / mu2^k
    for (int m = 0; m <= k; ++m) {
      double binom = 1;
      for (int q = 1; q <= m; ++q) binom = binom * (k - m + q) / q;
      poly[static_cast<std::size_t>(degree - m)] +=
          ch(j) * binom * std::pow(-f.mu1, k - m) / std::pow(f.mu2, k);
    }
  }
  f.coefficients = poly;
  double ss_res = 0, ss_tot = 0, my = 0;
  for (double v : y) my += v;
  my /= static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double e = y[i] - f.Eval(x[i]);
    ss_res += e * e;
    ss_tot += (y[i] - my) * (y[i] - my);
  }
  f.r2 = ss_tot > 0 ? 1 - ss_res / ss_tot : 1;
  f.rms_residual = std::sqrt(ss_res / static_cast<double>(n));
  return f;
}

namespace {

StandResult FitThrustStandChecked(const CsvTable& t, const std::string& name) {
  const auto* input = t.Find("input");
  const auto* thrust = t.Find("thrust");
  if (!input || !thrust) throw Error(name, "the thrust-stand CSV needs columns input and thrust");
  StandResult r;
  r.samples = input->size();
  r.thrust_vs_input = FitPolynomial(*input, *thrust, 1);
  r.K_f = r.thrust_vs_input.coefficients[0];
  std::vector<double> omega;
  if (const auto* w = t.Find("omega"))
    omega = *w;
  else if (const auto* rpm = t.Find("rpm"))
    for (double v : *rpm) omega.push_back(v * 2 * std::numbers::pi / 60);
  if (!omega.empty()) {
    std::vector<double> w2;
    for (double w : omega) w2.push_back(w * w);
    r.thrust_vs_omega2 = FitPolynomial(w2, *thrust, 1);
    r.K_omega = r.thrust_vs_omega2->coefficients[0];
    r.omega_vs_input = FitPolynomial(*input, omega, 1);
    r.K_v = r.omega_vs_input->coefficients[0];
    r.omega_vs_input_quadratic = FitPolynomial(*input, omega, 2);
    const double lin = r.omega_vs_input->rms_residual, quad = r.omega_vs_input_quadratic->rms_residual;
    if (r.omega_vs_input->r2 < 0.999 && quad < 0.7 * lin) {
      r.notes.push_back(
          fmt::format("omega is not linear in the input (R^2 {:.4f}; a quadratic halves the residual "
                      "to {:.3g} rad/s): as the thesis found, eq. 3.5's K_v is a local slope only",
                      r.omega_vs_input->r2, quad));
    }
  }
  const auto* v = t.Find("voltage");
  const auto* i = t.Find("current");
  if (v && i) {
    std::vector<double> p;
    for (std::size_t k = 0; k < v->size(); ++k) p.push_back((*v)[k] * (*i)[k]);
    r.power_vs_thrust = FitPolynomial(*thrust, p, 2);
  }
  if (r.thrust_vs_input.r2 < 0.99) {
    r.notes.push_back(fmt::format("thrust is not linear in the input (R^2 {:.4f}): K_f is a mean slope",
                                  r.thrust_vs_input.r2));
  }
  return r;
}

}  // namespace

StandResult FitThrustStand(const CsvTable& t, const std::string& name) {
  try {
    return FitThrustStandChecked(t, name);
  } catch (const Error& e) {
    if (!e.file().empty()) throw;
    throw Error(name, e.what());  // the polynomial fits know no file: name the stand's
  }
}

bool IsStepRecord(const CsvTable& t) { return t.Find("t") != nullptr; }

StepRecordFit FitStepRecord(const CsvTable& t, const std::string& f) {
  const auto* in = t.Find("input");
  const auto* out = t.Find("thrust") ? t.Find("thrust") : t.Find("voltage");
  const auto* tt = t.Find("t");
  if (!tt || !in || !out) throw Error(f, "a step record needs columns t, input and thrust (or voltage)");
  if (tt->size() < 10)
    throw Error(f, fmt::format("a step record needs at least 10 rows, found {}", tt->size()));
  for (std::size_t k = 1; k < tt->size(); ++k) {
    if (!((*tt)[k] > (*tt)[k - 1])) {
      throw Error(
          f,
          fmt::format("data row {} (t = {}) does not come after the row before it (t = {}): t must increase",
                      k + 1, (*tt)[k], (*tt)[k - 1]));
    }
  }
  Experiment e;
  e.source = f;
  e.u = *in;
  e.y = *out;
  e.h = (tt->back() - tt->front()) / static_cast<double>(tt->size() - 1);
  e.t0 = tt->front();
  e.t1 = tt->back();
  e.input_name = "input";
  e.excitation = "step";
  ModelStructure s;
  s.kind = ModelKind::kThrust;
  s.zero_order_hold = true;  // the ESC holds each command
  FitOptions o;
  o.min_fit_percent = 50;
  const FitResult r = FitProcessModel({e}, s, o);
  if (!r.IsUsable()) throw Error(f, r.problems.front().message);
  StepRecordFit out_fit;
  out_fit.tau_f = r.Model<RotorThrust<>>().tau_f;
  out_fit.tau_f_std = r.ModelStd<RotorThrust<>>().tau_f;
  out_fit.fit_percent = r.fit_percent;
  out_fit.output = t.Find("thrust") ? "thrust" : "voltage";
  return out_fit;
}

}  // namespace crossid
