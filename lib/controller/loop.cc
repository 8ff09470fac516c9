#include "controller/loop.h"

#include <cmath>

#include "common/error.h"

namespace crossid {
namespace {

// u and the next state from (x, r, y), the step run on copies.
double Probe(const LoopStep& step, const Eigen::VectorXd& x, double r, double y, Eigen::VectorXd* next) {
  *next = x;
  return step.Step(next->data(), r, y);
}

}  // namespace

LinearLoopController Linearised(const LoopStep& step, double h, std::string description, double scale) {
  const int n = step.states(), nf = step.free_states();
  LinearLoopController c;
  c.h = h;
  c.description = std::move(description);
  c.free_names = step.free_state_names();
  c.A.resize(n, n);
  c.B.resize(n, 2);
  c.C.resize(1, n);
  c.D.resize(1, 2);
  c.X0.resize(n, 2 + nf);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd next;
  // A linear step of zero gives zero: anything else is an offset the form cannot hold.
  const double u0 = Probe(step, zero, 0, 0, &next);
  if (std::abs(u0) > 0 || next.cwiseAbs().maxCoeff() > 0)
    throw Error("internal: the controller's step is not linear (a zero state and input give a command)");
  double worst = 0;
  const auto column = [&](const Eigen::VectorXd& x, double r, double y, Eigen::VectorXd* dx, double* du) {
    Eigen::VectorXd n1, n2;
    const double a = Probe(step, x * scale, r * scale, y * scale, &n1);
    const double b = Probe(step, x * 2 * scale, r * 2 * scale, y * 2 * scale, &n2);
    worst = std::max({worst, std::abs(b - 2 * a) / std::max(1.0, std::abs(b)),
                      (n2 - 2 * n1).cwiseAbs().maxCoeff() / std::max(1.0, n2.cwiseAbs().maxCoeff())});
    *dx = n1 / scale;
    *du = a / scale;
  };
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd e = zero, dx;
    e(i) = 1;
    column(e, 0, 0, &dx, &c.C(0, i));
    c.A.col(i) = dx;
  }
  for (int j = 0; j < 2; ++j) {
    Eigen::VectorXd dx;
    column(zero, j == 0 ? 1 : 0, j == 1 ? 1 : 0, &dx, &c.D(0, j));
    c.B.col(j) = dx;
  }
  if (worst > 1e-9) throw Error("internal: the controller's step is not linear at the probe's amplitude");
  std::vector<double> free(nf, 0.0);
  for (int j = 0; j < 2 + nf; ++j) {
    std::fill(free.begin(), free.end(), 0.0);
    double r0 = 0, y0 = 0;
    if (j == 0) r0 = 1;
    if (j == 1) y0 = 1;
    if (j >= 2) free[j - 2] = 1;
    Eigen::VectorXd x(n);
    step.Start(r0, y0, free.data(), x.data());
    c.X0.col(j) = x;
  }
  return c;
}

namespace {
// u = C (zI - A)^-1 B_j + D_j at z = e^{jwh}.
std::complex<double> Response(const LinearLoopController& c, double w, int j) {
  using Cx = std::complex<double>;
  const int n = c.states();
  const Cx z = std::exp(Cx(0, w * c.h));
  if (n == 0) return Cx(c.D(0, j));
  const Eigen::MatrixXcd zI = z * Eigen::MatrixXcd::Identity(n, n) - c.A.cast<Cx>();
  const Eigen::VectorXcd s = zI.partialPivLu().solve(c.B.col(j).cast<Cx>());
  return (c.C.cast<Cx>() * s)(0) + c.D(0, j);
}
}  // namespace

std::complex<double> LinearLoopController::FromOutput(double w) const { return Response(*this, w, 1); }
std::complex<double> LinearLoopController::FromReference(double w) const { return Response(*this, w, 0); }

}  // namespace crossid
