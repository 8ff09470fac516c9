// Betaflight 4.2's rate PID (lib/controller/betaflight_rate.h): the header read, the terms against
// hand-computed values on signals the interpolation reproduces exactly, TPA and the airmode reset,
// and the replay of a real log against the terms the firmware logged.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "blackbox/blackbox.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "controller/betaflight_rate.h"
#include "test_util.h"

namespace crossid {
namespace {

using Headers = std::vector<std::pair<std::string, std::string>>;

Headers Header429() {
  return {{"Firmware revision", "Betaflight 4.2.9 (e097f4ab7) STM32F7X2"},
          {"looptime", "125"},
          {"pid_process_denom", "2"},
          {"rollPID", "47,85,38"},
          {"pitchPID", "49,90,40"},
          {"yawPID", "32,90,0"},
          {"feedforward_weight", "90,95,90"},
          {"d_min", "23,25,0"},
          {"d_min_gain", "37"},
          {"d_min_advance", "20"},
          {"tpa_rate", "65"},
          {"tpa_breakpoint", "1350"},
          {"dterm_filter_type", "0"},
          {"dterm_lowpass_hz", "150"},
          {"dterm_lowpass_dyn_hz", "70,170"},
          {"dterm_filter2_type", "0"},
          {"dterm_lowpass2_hz", "150"},
          {"iterm_relax", "1"},
          {"iterm_relax_type", "1"},
          {"iterm_relax_cutoff", "15"},
          {"anti_gravity_mode", "0"},
          {"anti_gravity_gain", "3500"},
          {"features", "809829576"},
          {"airmode_activate_throttle", "25"},
          {"rc_smoothing_filter_type", "1, 1"},
          {"rc_smoothing_active_cutoffs", "23, 90"},
          {"ff_interpolate_sp", "2"}};
}

std::string ErrorOf(const Headers& h) {
  try {
    BetaflightRateConfigFromHeaders(h, "x.bbl log 1");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(BetaflightRate, ReadsTheHeaderWithItsUnitsAndRefusesWhatItDoesNotModel) {
  const BetaflightRateConfig c = BetaflightRateConfigFromHeaders(Header429(), "x.bbl log 1");
  EXPECT_DOUBLE_EQ(c.pid_hz, 4000);  // 1e6 / (125 us * 2)
  EXPECT_EQ(c.P[0], 47);
  EXPECT_EQ(c.I[1], 90);
  EXPECT_EQ(c.D[2], 0);
  EXPECT_EQ(c.F[1], 95);
  EXPECT_EQ(c.d_min[0], 23);
  EXPECT_EQ(c.dterm_dyn_min_hz, 70);
  EXPECT_EQ(c.dterm_dyn_max_hz, 170);
  EXPECT_TRUE(c.anti_gravity);  // 809829576 has bit 28
  EXPECT_TRUE(c.airmode);       // and bit 22
  EXPECT_EQ(c.derivative_hz, 90);
  EXPECT_EQ(c.iterm_limit, 400);  // not in a 4.2 header: its default
  EXPECT_EQ(c.dyn_curve_expo, 5);
  EXPECT_NEAR(BetaflightPBound(c, 0), 1 + 0.032029 * 47, 1e-12);
  Headers h = Header429();
  h[0].second = "Betaflight 4.4.2 (abc) STM32F405";
  EXPECT_EQ(
      ErrorOf(h),
      "x.bbl log 1: the rate controller is modelled for Betaflight 4.2 (src/main/flight/pid.c of the 4.2 "
      "releases); this log is \"Betaflight 4.4.2 (abc) STM32F405\"");
  h = Header429();
  h.erase(h.begin() + 3);
  EXPECT_EQ(ErrorOf(h), "x.bbl log 1: the header has no \"rollPID\": the rate controller needs it");
  h = Header429();
  h[3].second = "47,x,38";
  EXPECT_EQ(ErrorOf(h), "x.bbl log 1: header \"rollPID\" is \"47,x,38\": 3 numbers expected");
  h = Header429();
  h[12].second = "3";
  EXPECT_EQ(ErrorOf(h), "x.bbl log 1: D-term lowpass type 3: PT1 (0) and biquad (1) are modelled");
  h = Header429();
  h[1].second = "0";
  EXPECT_EQ(ErrorOf(h), "x.bbl log 1: looptime 0 and pid_process_denom 2 must be positive");
}

// No filters, no relax, no anti-gravity, airmode on: with setpoint and gyro ramps (what the
// replay's interpolation between frames reproduces exactly) every term is hand-computable.
BetaflightRateConfig Plain() {
  BetaflightRateConfig c;
  c.firmware = "Betaflight 4.2.9";
  c.pid_hz = 4000;
  c.P[0] = 50, c.I[0] = 80, c.D[0] = 30, c.F[0] = 100;
  c.airmode = true;
  return c;
}

BetaflightAxisSignals Ramps(std::size_t frames, double throttle) {
  BetaflightAxisSignals s;
  for (std::size_t r = 0; r < frames; ++r) {
    const double t = 0.004 * static_cast<double>(r);  // a frame every 16 loops at 4 kHz
    s.time_us.push_back(1e6 * t);
    s.setpoint.push_back(100 + 2000 * t);
    s.gyro.push_back(50 + 1000 * t);
    s.throttle.push_back(throttle);
    s.mixer.push_back(0.5);
  }
  return s;
}

TEST(BetaflightRate, TermsOfRampsAreTheHandComputedOnes) {
  const BetaflightRateConfig c = Plain();
  const BetaflightAxisSignals s = Ramps(200, 1500);  // above airmode's 25 %, no TPA (rate 0)
  const BetaflightTerms r = ReplayBetaflightRate(c, 0, s, {});
  const double kp = static_cast<float>(0.032029) * 50.0f, ki = 0.244381 * 80, kd = 0.000529 * 30,
               kf = 0.013754 * 100 / 100.0;
  double integral = 0;
  std::size_t loops = 0;
  for (std::size_t k = 0; k < s.time_us.size(); ++k) {
    const double t = s.time_us[k] * 1e-6, e = 50 + 1000 * t;
    EXPECT_EQ(r.P[k], std::trunc(static_cast<float>(kp) * static_cast<float>(e))) << k;
    // Each loop adds Ki dT e at its time; the first frame is one loop, then 16 a frame.
    for (; loops <= 16 * k; ++loops)
      integral += ki / 4000.0 * (50 + 1000 * static_cast<double>(loops) / 4000.0);
    EXPECT_NEAR(r.I[k], std::min(std::trunc(integral), 400.0), 1.0) << k;  // iterm_limit 400
    if (k == 0) continue;
    EXPECT_EQ(r.D[k], std::trunc(-kd * 1000)) << k;  // -Kd dgyro/dt: -15.87
    EXPECT_EQ(r.F[k], std::trunc(kf * 2000)) << k;   // Kf dsp/dt: 27.5
  }
  EXPECT_EQ(r.I.back(), 400);  // the integral has grown to its limit over 0.8 s
}

TEST(BetaflightRate, TpaAttenuatesPAndDAndTheIntegralWaitsForAirmode) {
  BetaflightRateConfig c = Plain();
  c.tpa_rate = 65, c.tpa_breakpoint = 1350;
  const BetaflightTerms r = ReplayBetaflightRate(c, 0, Ramps(50, 1675), {});
  // prop = 100 - 65 * 325 / 650 in integers = 68 (rc.c): P and D scaled by 0.68.
  const BetaflightTerms full = ReplayBetaflightRate(Plain(), 0, Ramps(50, 1675), {});
  for (std::size_t k = 1; k < 50; ++k) {
    const double e = 50 + 1000 * 0.004 * static_cast<double>(k);
    EXPECT_EQ(r.P[k], std::trunc(static_cast<float>(0.032029f * 50.0f) * static_cast<float>(e) * 0.68f)) << k;
    EXPECT_EQ(r.D[k], std::trunc(-0.000529 * 30 * 1000 * 0.68)) << k;
    EXPECT_EQ(r.I[k], full.I[k]) << k;  // TPA leaves I alone
  }
  // The throttle at its bottom before airmode was ever activated: the integral is held at 0.
  const BetaflightTerms low = ReplayBetaflightRate(c, 0, Ramps(50, 1000), {});
  for (double i : low.I) EXPECT_EQ(i, 0);
  c.airmode = false;
  const BetaflightTerms off = ReplayBetaflightRate(c, 0, Ramps(50, 1000), {});
  for (double i : off.I) EXPECT_EQ(i, 0);
}

// A frame the log lost (a gap of more than four frames) restarts the controller there, from the
// logged integral; the agreement's statistics are the hand-computed ones.
TEST(BetaflightRate, AGapRestartsFromTheLoggedIntegralAndAgreementIsCounted) {
  BetaflightAxisSignals s = Ramps(40, 1500);
  for (std::size_t k = 20; k < s.time_us.size(); ++k) s.time_us[k] += 1e5;  // 0.1 s lost
  std::vector<double> logged(40, 0.0);
  logged[20] = 77;
  const BetaflightTerms r = ReplayBetaflightRate(Plain(), 0, s, logged);
  // The frame after the gap is one loop from the logged 77 (e = 130 deg/s there), then 16 a frame.
  const double ki = 0.244381 * 80 / 4000;
  EXPECT_EQ(r.I[20], std::trunc(77 + ki * 130));
  EXPECT_NEAR(r.I[21], 77 + ki * 130 + ki * 16 * (130 + 1000 * 0.002), 1.0);
  const TermAgreement a = CompareTerm({1, 2, 3, 10}, {1, 2, 4, 0}, 1.5, {true, true, true, false});
  EXPECT_EQ(a.frames, 3u);
  EXPECT_NEAR(a.rms_error, std::sqrt(1.0 / 3), 1e-12);
  EXPECT_NEAR(a.within_bound, 1.0, 1e-12);
  EXPECT_EQ(a.max_error, 1);
}

// The real log (BF 4.2.9, 4 kHz PID logged at 250 Hz): the replayed P lies within the logged
// rounding on every frame below the TPA breakpoint, I one frame ahead within its bound on nearly
// every frame, D within a fifth of its rms on roll and a tenth on pitch.
// The linear form the closed-loop fit takes (BetaflightRateLoop): with the nonlinear parts at rest it
// is the PID's own arithmetic. Its response from the gyro against the hand-written discrete PID:
// -(Kp + Ki dT / (1 - z^-1) + Kd (1 - z^-1) f_pid PT1(z)) in PID sum / 1000 per rad/s; from the
// setpoint the same without D and with F's derivative.
TEST(BetaflightRate, TheLinearLoopIsThePidAtItsOperatingPoint) {
  Headers h = Header429();
  for (auto& [k, v] : h) {
    if (k == "d_min") v = "0,0,0";
    if (k == "dterm_lowpass_dyn_hz") v = "0,0";
    if (k == "dterm_lowpass_hz") v = "100";
    if (k == "dterm_lowpass2_hz") v = "0";
    if (k == "rc_smoothing_filter_type") v = "1, 0";  // no derivative filter on F
  }
  const BetaflightRateConfig c = BetaflightRateConfigFromHeaders(h, "test");
  const LinearLoopController loop = BetaflightRateLoop(c, 1, 0.3, 1200);  // pitch, below the TPA breakpoint
  EXPECT_DOUBLE_EQ(loop.h, 1.0 / 4000);
  const double dt = 1.0 / 4000, deg = 180 / std::numbers::pi;
  const double kp = static_cast<float>(0.032029) * 49.0f, ki = 0.244381 * 90, kd = 0.000529 * 40,
               kf = 0.013754 * 95 / 100.0;
  const double k1 = dt / (1 / (2 * std::numbers::pi * 100) + dt);  // the D lowpass's PT1
  for (const double f : {0.5, 5.0, 50.0, 400.0}) {
    const double w = 2 * std::numbers::pi * f;
    const std::complex<double> zi = std::exp(std::complex<double>(0, -w * dt));
    const std::complex<double> pt1 = k1 / (1.0 - (1 - k1) * zi);
    const std::complex<double> from_gyro =
        -(kp + ki * dt / (1.0 - zi) + kd * (1.0 - zi) / dt * pt1) * deg / 1000.0;
    const std::complex<double> from_setpoint =
        (kp + ki * dt / (1.0 - zi) + kf * (1.0 - zi) / dt) * deg / 1000.0;
    EXPECT_LT(std::abs(loop.FromOutput(w) - from_gyro), 1e-6 * std::abs(from_gyro)) << f;
    EXPECT_LT(std::abs(loop.FromReference(w) - from_setpoint), 1e-6 * std::abs(from_setpoint)) << f;
  }
  // TPA above the breakpoint scales P and D; the dynamic lowpass's cutoff follows the mixer throttle.
  const LinearLoopController high = BetaflightRateLoop(c, 1, 0.3, 1675);  // 65 (1675 - 1350) / 650 = 32 %
  const double w = 2 * std::numbers::pi * 20;
  const std::complex<double> zi = std::exp(std::complex<double>(0, -w * dt));
  const std::complex<double> i_part = -ki * dt / (1.0 - zi) * deg / 1000.0;
  EXPECT_NEAR(std::abs(high.FromOutput(w) - i_part), 0.68 * std::abs(loop.FromOutput(w) - i_part),
              1e-9 * std::abs(loop.FromOutput(w)));
  const LinearLoopController dyn =
      BetaflightRateLoop(BetaflightRateConfigFromHeaders(Header429(), "test"), 0, 0.5, 1200);
  EXPECT_NE(dyn.description.find("D lowpass 132 Hz and 150 Hz"), std::string::npos) << dyn.description;
  EXPECT_EQ(dyn.free_names, std::vector<std::string>{"integrator0"});
}

TEST(BetaflightRate, ReplaysARealLogWithinTheStatedTolerances) {
  const std::string bbl = test::SharedDir() + "/data/real/gimbal-ghost/test/btfl_001.bbl";
  if (!std::ifstream(bbl).good()) GTEST_SKIP() << bbl << " is absent (../shared not beside the repository)";
  const std::string bytes = ReadWholeFile(bbl);
  const BlackboxLog log = DecodeBlackbox(bytes, 3, bbl);
  const BetaflightRateConfig c = BetaflightRateConfigFromHeaders(log.headers, bbl);
  auto column = [&](const std::string& name, double scale = 1.0) {
    const int f = log.i.Find(name);
    EXPECT_GE(f, 0) << name;
    std::vector<double> v(log.rows());
    for (std::size_t r = 0; r < v.size(); ++r)
      v[r] = static_cast<double>(log.Value(r, static_cast<std::size_t>(f))) * scale;
    return v;
  };
  const double d_bound[2] = {0.25, 0.1};
  for (int axis : {0, 1}) {
    const std::string a = std::to_string(axis);
    BetaflightAxisSignals s{
        column("time"),         column("setpoint[" + a + "]"), column("gyroADC[" + a + "]"),
        column("rcCommand[3]"), column("setpoint[3]", 1e-3),   column("rcCommand[" + a + "]")};
    const std::vector<double> P = column("axisP[" + a + "]"), I = column("axisI[" + a + "]"),
                              D = column("axisD[" + a + "]");
    const BetaflightTerms r = ReplayBetaflightRate(c, axis, s, I, true);
    std::vector<bool> below(P.size());
    for (std::size_t k = 0; k < below.size(); ++k) below[k] = s.throttle[k] < c.tpa_breakpoint;
    const TermAgreement p = CompareTerm(r.P, P, BetaflightPBound(c, axis), below);
    EXPECT_GT(p.frames, 20000u);
    EXPECT_EQ(p.within_bound, 1.0) << axis;
    EXPECT_GT(p.correlation, 0.99) << axis;
    const TermAgreement i = CompareTerm(r.I, I, BetaflightIBound(c, axis, 16.1));
    EXPECT_GT(i.within_bound, 0.99) << axis;
    const TermAgreement d = CompareTerm(r.D, D, 0);
    EXPECT_LT(d.rms_error, d_bound[axis] * d.rms_logged) << axis;
    EXPECT_GT(d.correlation, 0.97) << axis;
  }
}

}  // namespace
}  // namespace crossid
