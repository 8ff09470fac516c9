#include "ground/ground.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "fit/oscillation.h"
#include "log/log_writer.h"
#include "test_util.h"

namespace crossid {
namespace {

std::string ErrorOf(const std::string& yaml) {
  try {
    ComputeInertia(YAML::Load(yaml), "rig.yaml");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Trifilar, EqualSpacingIsTheClassicFormula) {
  TrifilarGeometry g;
  g.length = 1.5;
  g.radii[0] = g.radii[1] = g.radii[2] = 0.2;
  const double J = TrifilarInertia(1.37, 1.71, g);
  EXPECT_NEAR(J, 1.37 * 9.80665 * 0.04 * 1.71 * 1.71 / (4 * std::numbers::pi * std::numbers::pi * 1.5),
              1e-15);
}

TEST(Trifilar, UnequalRigByHand) {
  TrifilarGeometry g;
  g.length = 1.2;
  g.radii[0] = 0.18;
  g.radii[1] = 0.22;
  g.radii[2] = 0.20;
  g.angles_deg[0] = 115;
  g.angles_deg[1] = 125;
  g.angles_deg[2] = 120;
  const double s1 = std::sin(115 * std::numbers::pi / 180), s2 = std::sin(125 * std::numbers::pi / 180),
               s3 = std::sin(120 * std::numbers::pi / 180);
  const double num = 0.18 * s1 + 0.22 * s2 + 0.20 * s3;
  const double den =
      0.22 * 0.20 * s1 + 0.18 * 0.20 * s2 + 0.18 * 0.22 * s3;  // ERRATA's corrected denominator
  const double by_hand = 1.37 * 9.80665 * 0.18 * 0.22 * 0.20 * 1.56 * 1.56 /
                         (4 * std::numbers::pi * std::numbers::pi * 1.2) * num / den;
  EXPECT_NEAR(TrifilarInertia(1.37, 1.56, g), by_hand, 1e-15);
}

TEST(Trifilar, CyclesTimesPlatformAndStd) {
  const auto r =
      ComputeInertia(YAML::Load("mass: 1.5\nlength: 1.0\nradii: [0.2, 0.2, 0.2]\nangles: [120, 120, 120]\n"
                                "axes:\n  zz: {cycles: 10, times: [20.0, 20.2]}\n"),
                     "rig.yaml");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_DOUBLE_EQ(r[0].periods[0], 2.0);
  const double J2 = 1.5 * 9.80665 * 0.04 * 4.0 / (4 * std::numbers::pi * std::numbers::pi),
               J202 = 1.5 * 9.80665 * 0.04 * 2.02 * 2.02 / (4 * std::numbers::pi * std::numbers::pi);
  EXPECT_NEAR(r[0].J, (J2 + J202) / 2, 1e-12);
  EXPECT_NEAR(r[0].std_spread, std::abs(J202 - J2) / std::sqrt(2.0) / std::sqrt(2.0), 1e-12);
  const auto p =
      ComputeInertia(YAML::Load("mass: 1.5\nlength: 1.0\nradii: [0.2, 0.2, 0.2]\nangles: [120, 120, 120]\n"
                                "platform: {mass: 0.3, periods: [1.5]}\naxes:\n  zz: {periods: [2.0]}\n"),
                     "rig.yaml");
  EXPECT_NEAR(p[0].J, J2 - 0.3 * 9.80665 * 0.04 * 2.25 / (4 * std::numbers::pi * std::numbers::pi), 1e-12);
}

TEST(Trifilar, StdPropagationAgreesWithMonteCarlo) {
  const char* yaml =
      "mass: 1.37\nlength: 1.5\nradii: [0.2, 0.21, 0.19]\nangles: [120, 118, 122]\nlength_std: 0.003\n"
      "radius_std: 0.002\nperiod_std: 0.02\naxes:\n  zz: {periods: [2.44]}\n";
  const auto r = ComputeInertia(YAML::Load(yaml), "rig.yaml");
  std::mt19937_64 rng(77);
  std::normal_distribution<double> n(0, 1);
  double s = 0, s2 = 0;
  const int N = 20000;
  for (int i = 0; i < N; ++i) {
    TrifilarGeometry g;
    g.length = 1.5 + 0.003 * n(rng);
    g.radii[0] = 0.2 + 0.002 * n(rng);
    g.radii[1] = 0.21 + 0.002 * n(rng);
    g.radii[2] = 0.19 + 0.002 * n(rng);
    g.angles_deg[0] = 120;
    g.angles_deg[1] = 118;
    g.angles_deg[2] = 122;
    const double J = TrifilarInertia(1.37, 2.44 + 0.02 * n(rng), g);
    s += J;
    s2 += J * J;
  }
  const double mc = std::sqrt(s2 / N - (s / N) * (s / N));
  EXPECT_NEAR(r[0].std_measurement, mc, 0.05 * mc);
}

TEST(Trifilar, RefusesImpossibleRigs) {
  EXPECT_NE(
      ErrorOf("mass: 1\nlength: 1\nradii: [0.2,0.2,0.2]\nangles: [120,120,100]\naxes: {zz: {periods: [2]}}")
          .find("angles sum to 340 degrees, not 360"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf("mass: 1\nlength: 1\nradii: [0.2,0.2,0.2]\nangles: [200,80,80]\naxes: {zz: {periods: [2]}}")
          .find("not inside the strings' triangle"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf(
          "mass: 1\nlength: 1\nradii: [0.2,0.2,0.2]\nangles: [120,120,120]\naxes: {zz: {periods: [0.01]}}")
          .find("too short for this rig"),
      std::string::npos);
  EXPECT_NE(ErrorOf("mass: 1\nlength: 1\nradii: [0.2,0.2]\nangles: [120,120,120]\naxes: {zz: {periods: [2]}}")
                .find("three values each"),
            std::string::npos);
  EXPECT_NE(ErrorOf("mass: 1\nradii: [0.2,0.2,0.2]\nangles: [120,120,120]\naxes: {zz: {periods: [2]}}")
                .find("length"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf("mass: 1\nlength: 1\nradii: [0.2,0.2,0.2]\nangles: [120,120,120]\naxes: {zz: {times: [20]}}")
          .find("times need cycles"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf("mass: 1\nlength: 1\nradii: [0.2,0.2,0.2]\nangles: [120,120,120]\naxes: {ab: {periods: [2]}}")
          .find("an axis is xx, yy or zz"),
      std::string::npos);
}

TEST(Trifilar, ARecordedOscillationGivesTheUndampedPeriod) {
  test::TempDir dir;
  const double Tn = 2.0, zeta = 0.05;
  const double wn = 2 * std::numbers::pi / Tn, wd = wn * std::sqrt(1 - zeta * zeta);
  Dataset d("osc.log");
  std::vector<double> psi;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 0.001);
  for (int k = 0; k < 1500; ++k) {
    const double t = k * 0.02;
    d.mutable_t().push_back(t);
    psi.push_back(0.1 * std::exp(-zeta * wn * t) * std::sin(wd * t + 0.4) + n(rng));
  }
  d.AddChannel("psi", psi);
  WriteLogFile(d, dir.File("osc.log"));
  test::WriteText(dir.File("rig.yaml"),
                  "mass: 1.5\nlength: 1.0\nradii: [0.2,0.2,0.2]\nangles: [120,120,120]\n"
                  "axes: {zz: {record: osc.log}}\n");
  const auto r = ComputeInertia(YAML::Load(test::ReadText(dir.File("rig.yaml"))), dir.File("rig.yaml"));
  EXPECT_NEAR(r[0].periods[0], Tn, 1e-3);
  EXPECT_NEAR(r[0].damping_ratio, zeta, 2e-3);
}

TEST(Cg, LinesMeetingAtAKnownPoint) {
  // Plumb lines through (0.01, -0.02) m from three suspension points; scale 1 mm per pixel.
  const char* yaml =
      "scale: 0.001\ncentre: [1000, 1000]\nphotos:\n"
      "  - {suspension: [1200, 1000], plumb: [820, 960]}\n"
      "  - {suspension: [1000, 1200], plumb: [1020, 760]}\n"
      "  - {suspension: [800, 800], plumb: [1220, 1160]}\n";
  const CgResult r = ComputeCg(YAML::Load(yaml), "photos.yaml");
  EXPECT_NEAR(r.u, 0.01, 1e-9);
  EXPECT_NEAR(r.v, -0.02, 1e-9);
  EXPECT_NEAR(r.distance, std::hypot(0.01, 0.02), 1e-9);
  EXPECT_LT(r.rms_line_distance, 1e-9);
  EXPECT_THROW(
      ComputeCg(YAML::Load("scale: 0.001\ncentre: [0, 0]\nphotos:\n  - {suspension: [0, 0], plumb: [1, 1]}\n"
                           "  - {suspension: [5, 0], plumb: [6, 1]}\n"),
                "p.yaml"),
      Error);  // two photos are not enough
  EXPECT_THROW(
      ComputeCg(
          YAML::Load("scale: 0.001\ncentre: [0, 0]\nphotos:\n  - {suspension: [0, 0], plumb: [1, 1]}\n"
                     "  - {suspension: [5, 0], plumb: [6, 1]}\n  - {suspension: [9, 0], plumb: [10, 1]}\n"),
          "p.yaml"),
      Error);  // parallel lines
}

TEST(Stand, PolynomialFitsRecoverExactData) {
  std::vector<double> x, y1, y2;
  for (int i = 0; i < 20; ++i) {
    const double v = -0.5 + 0.07 * i;
    x.push_back(v);
    y1.push_back(4.4861 * v + 2.55);
    y2.push_back(1.5 * v * v - 0.25 * v + 3);
  }
  const PolyFit a = FitPolynomial(x, y1, 1);
  EXPECT_NEAR(a.coefficients[0], 4.4861, 1e-12);
  EXPECT_NEAR(a.coefficients[1], 2.55, 1e-12);
  EXPECT_NEAR(a.r2, 1.0, 1e-12);
  const PolyFit b = FitPolynomial(x, y2, 2);
  EXPECT_NEAR(b.coefficients[0], 1.5, 1e-10);
  EXPECT_NEAR(b.coefficients[1], -0.25, 1e-10);
  EXPECT_NEAR(b.coefficients[2], 3, 1e-10);
  EXPECT_NEAR(b.mu1, -0.5 + 0.07 * 9.5, 1e-12);  // eq. 3.20's centring
}

TEST(Stand, KfKomegaKvAndTheNonLinearityNote) {
  std::string csv = "input,thrust,omega\n";
  for (int i = 0; i < 30; ++i) {
    const double v = -0.5 + 0.05 * i, f = 4.4861 * (v + 0.6);
    csv += std::to_string(v) + "," + std::to_string(f) + "," + std::to_string(std::sqrt(f / 0.059)) + "\n";
  }
  const StandResult r = FitThrustStand(ParseCsv(csv, "stand.csv"), "stand.csv");
  EXPECT_NEAR(r.K_f, 4.4861, 1e-4);
  EXPECT_NEAR(r.K_omega, 0.059, 1e-5);
  ASSERT_FALSE(r.notes.empty());
  EXPECT_NE(r.notes[0].find("omega is not linear"), std::string::npos);
  try {
    ParseCsv("input,thrust\n0.1,2\n0.2,abc\n", "stand.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "stand.csv:3: field 2 (thrust) is not a number: \"abc\"");
  }
  EXPECT_THROW(FitThrustStand(ParseCsv("input,force\n0,1\n1,2\n2,3\n", "s.csv"), "s.csv"), Error);
}

}  // namespace
}  // namespace crossid
