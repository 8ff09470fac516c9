// The models of lib/model/models.h: packing, frequency responses against hand-computed values,
// and the one-model property: the gyro-in-the-loop plant (lib/flight) and the estimator
// (lib/fit) give the same response of the same model.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <random>

#include "fit/estimator.h"
#include "flight/full_model.h"
#include "flight/gyro_plant.h"
#include "model/lti.h"
#include "model/models.h"
#include "model/simulate.h"

namespace crossid {
namespace {

TEST(Models, PackAndUnpackRoundTrip) {
  const GyroHover<> h{-0.8628, 0.09, 0.06, 0.1};
  double p[3];
  h.Pack(p);
  const GyroHover<> back = GyroHover<>::Unpack(p, 0.1);
  EXPECT_EQ(back.K, h.K);
  EXPECT_EQ(back.tau1, h.tau1);
  EXPECT_EQ(back.tau2, h.tau2);
  EXPECT_EQ(back.delay, h.delay);
  // The tied packing puts one time constant in both poles.
  const double tied[2] = {-0.8, 0.07};
  const GyroHover<> t = GyroHoverTied<>::Unpack(tied, 0.02);
  EXPECT_EQ(t.tau1, 0.07);
  EXPECT_EQ(t.tau2, 0.07);
  // The flat view of any model: names and values in one order, the delay last.
  const ProcessModel models[] = {FirstOrderRate<>{-2.3, 0.034, 0.01}, h, RotorThrust<>{3.87, 0.095, 0.0},
                                 YawTorque<>{0.013, {0.054, 9.3, 0.095, 0.04}}};
  for (const ProcessModel& m : models) {
    const auto names = ParameterNames(m);
    const auto values = ParameterValues(m);
    ASSERT_EQ(names.size(), values.size());
    const ProcessModel again = WithParameterValues(m, values);
    EXPECT_EQ(ParameterValues(again), values);
    EXPECT_EQ(again.index(), m.index());
    EXPECT_THROW(WithParameterValues(m, {1.0, 2.0, 3.0, 4.0, 5.0}), std::invalid_argument);
  }
  EXPECT_EQ(ParameterNames(models[1]), (std::vector<std::string>{"K", "tau1", "tau2", "delay"}));
  EXPECT_EQ(ParameterNames(models[2]), (std::vector<std::string>{"K_f", "tau_f", "delay_f"}));
  EXPECT_EQ(ParameterNames(models[3]), (std::vector<std::string>{"d"}));
  // The yaw model keeps its known constants through the flat view.
  EXPECT_EQ(std::get<YawTorque<>>(WithParameterValues(models[3], {0.02})).known.K_v, 9.3);
}

// The 6-DOF model writes its rotors' lag and the yaw torque out in full (eqs. 3.5, 3.10, 3.13,
// 3.19); they must be the identified models' own equations (RotorThrust, eqs. 3.19, 3.22, for
// each rotor's thrust and so their sum; YawTorque, eq. 3.23, for the yaw rate and the alternating
// sum of the rotor speeds), at any state and input: seeded random ones, saturation included.
TEST(Models, FullModelsRotorsAndYawAreTheIdentifiedModels) {
  const FullModelConstants c;
  const RotorThrust<> thrust{c.K_f, c.tau_f, 0.0};
  const YawTorque<> yaw{c.d, {c.Jzz, c.K_v, c.tau_f, (c.Jxx - c.Jyy) / c.Jzz}};
  std::mt19937_64 rng(27);
  std::uniform_real_distribution<double> state(-3, 3), motor(-1.3, 1.3);
  for (int trial = 0; trial < 200; ++trial) {
    FullState<double> x;
    for (int i = 0; i < kFullStateSize; ++i) x(i) = state(rng);
    x(FullIndex::kEul + 1) = 0.3 * x(FullIndex::kEul + 1);  // away from the Euler singularity
    Eigen::Matrix<double, 4, 1> m;
    for (int i = 0; i < 4; ++i) m(i) = motor(rng);
    const FullState<double> dx = FullDerivative<double>(x, m, Eigen::Vector3d::Zero(), c);
    double u_d = 0, omega = 0, domega = 0;
    for (int i = 0; i < 4; ++i) {
      const double v = SaturateMotor(m(i)) - c.motor_trim, sign = i % 2 == 0 ? 1.0 : -1.0;
      const Eigen::Matrix<double, 1, 1> f = Derivative(
          thrust, Eigen::Matrix<double, 1, 1>(x(FullIndex::kThrust + i)), Eigen::Matrix<double, 1, 1>(v));
      EXPECT_NEAR(dx(FullIndex::kThrust + i), f(0), 1e-12 * (1 + std::abs(f(0)))) << "rotor " << i;
      u_d += sign * v;
      omega += sign * x(FullIndex::kSpeed + i);
      domega += sign * dx(FullIndex::kSpeed + i);
    }
    const Eigen::Vector2d y = Derivative(yaw, Eigen::Vector2d(x(FullIndex::kRate + 2), omega),
                                         Eigen::Vector2d(u_d, x(FullIndex::kRate) * x(FullIndex::kRate + 1)));
    EXPECT_NEAR(dx(FullIndex::kRate + 2), y(0), 1e-12 * (1 + std::abs(y(0))));
    EXPECT_NEAR(domega, y(1), 1e-12 * (1 + std::abs(y(1))));
  }
}

TEST(Models, FrequencyResponsesAreTheTransferFunctions) {
  using C = std::complex<double>;
  const double w = 7.3;
  const C s(0, w);
  // Eq. 3.27: K / (1 + tau s) e^(-delay s).
  const FirstOrderRate<> f{-2.3167, 0.033855, 0.02};
  const C hf = f.K / (1.0 + f.tau * s) * std::exp(-s * f.delay);
  EXPECT_LT(std::abs(FrequencyResponse(f, w) - hf), 1e-12 * std::abs(hf));
  // Eq. 3.24: K / ((1 + tau1 s)(1 + tau2 s)) e^(-delay s).
  const GyroHover<> g{-0.8628, 0.09, 0.06, 0.1};
  const C hg = g.K / ((1.0 + g.tau1 * s) * (1.0 + g.tau2 * s)) * std::exp(-s * g.delay);
  EXPECT_LT(std::abs(FrequencyResponse(g, w) - hg), 1e-12 * std::abs(hg));
  // At the corner of a first-order lag: -3 dB and -45 degrees (no delay).
  const FirstOrderRate<> corner{1.0, 0.1, 0.0};
  const C hc = FrequencyResponse(corner, 10.0);
  EXPECT_NEAR(std::abs(hc), 1 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(std::arg(hc), -std::numbers::pi / 4, 1e-12);
  // Eq. 3.23 from u_d to r: (d / Jzz) K_v / (tau_f s + 1) / s.
  const YawTorque<> y{0.013, {0.05423, 9.2994, 0.095583, 0.04}};
  const C hy = y.d / y.known.Jzz * y.known.K_v / (1.0 + y.known.tau_f * s) / s;
  EXPECT_LT(std::abs(FrequencyResponse(y, w) - hy), 1e-12 * std::abs(hy));
}

// The plant's hover roll after a step of the stick, against the estimator's simulation of the
// same model on the same held input: one model, one response.
TEST(Models, GyroPlantStepEqualsTheEstimatorsDiscretisedResponse) {
  GyroPlantParams p;
  p.hover_roll = {-0.8628, 0.09, 0.06, 0.1};
  p.hover_pitch = {-0.8, 0.08, 0.08, 0.1};
  p.ua0 = 0.066;
  p.phi0 = 0.0;
  GyroPlant plant(p, GyroMode::kHover);
  const double h = 0.02;
  Experiment e;
  e.source = "plant";
  e.h = h;
  const int n = 150;
  for (int k = 0; k < n; ++k) {
    const double ua = p.ua0 + (k >= 10 ? 0.05 : 0.0);  // a step at 0.2 s
    e.u.Mutable().push_back(ua - p.ua0);
    e.y.Mutable().push_back(plant.state().eul(0));
    plant.Step(GyroInputs{ua, p.ue0, p.uth0, p.ur0}, h, {0, 0, 0}, 0.001);
  }
  ModelStructure s;
  s.kind = ModelKind::kSecondOrder;
  s.zero_order_hold = true;  // the plant holds its inputs between ticks
  s.estimate_offsets = false;
  const std::vector<double> yhat = SimulateWithEstimatedInitialState(e, s, p.hover_roll);
  double peak = 0, worst = 0;
  for (int k = 0; k < n; ++k) {
    peak = std::max(peak, std::abs(e.y[static_cast<std::size_t>(k)]));
    worst = std::max(worst, std::abs(e.y[static_cast<std::size_t>(k)] - yhat[static_cast<std::size_t>(k)]));
  }
  EXPECT_GT(peak, 0.03);                   // the step moved the vehicle: K 0.05 = 0.043 rad
  EXPECT_LT(worst, 1e-6 * peak) << worst;  // RK4 at 1 ms against the exact discretisation
}

// SimulateFromRest against hand-computed responses: a first-order lag's step response K (1 - e^(-t/tau))
// (exact at the samples for an input linear between them), its delayed copy (a 1.5-sample delay
// interpolated), a second-order model's step response for two distinct poles, and the yaw model's
// second input.
TEST(SimulateFromRest, StepResponsesEqualTheirClosedForms) {
  const double h = 0.01;
  const std::vector<double> u(300, 1.0);
  const std::vector<double> y = SimulateFromRest(FirstOrderRate<>{2.0, 0.1, 0.0}, u, h);
  for (std::size_t k = 0; k < u.size(); k += 37)
    EXPECT_NEAR(y[k], 2.0 * (1 - std::exp(-static_cast<double>(k) * h / 0.1)), 1e-12) << k;
  // A delay of 1.5 samples: the input reaches the lag as 0, 0, 0.5, 1, 1, ...: after it, the response
  // is the undelayed one shifted, within the half-sample ramp's difference.
  const std::vector<double> yd = SimulateFromRest(FirstOrderRate<>{2.0, 0.1, 0.015}, u, h);
  EXPECT_EQ(yd[0], 0.0);
  EXPECT_EQ(yd[1], 0.0);
  EXPECT_NEAR(yd[200], 2.0 * (1 - std::exp(-(2.0 - 0.015) / 0.1)), 2e-3);
  GyroHover<> g;
  g.K = 1.5;
  g.tau1 = 0.2;
  g.tau2 = 0.05;
  const std::vector<double> y2 = SimulateFromRest(g, u, h);
  for (std::size_t k = 0; k < u.size(); k += 41) {
    const double t = static_cast<double>(k) * h;
    const double want = 1.5 * (1 - (0.2 * std::exp(-t / 0.2) - 0.05 * std::exp(-t / 0.05)) / (0.2 - 0.05));
    EXPECT_NEAR(y2[k], want, 1e-9) << k;
  }
  EXPECT_THROW(SimulateFromRest(g, u, 0.0), std::invalid_argument);
  EXPECT_THROW(SimulateFromRest(g, u, h, u), std::invalid_argument);
  EXPECT_TRUE(SimulateFromRest(g, {}, h).empty());
}

}  // namespace
}  // namespace crossid
