#include "controller/betaflight_rate.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string_view>

#include "common/error.h"
#include "common/numbers.h"
#include "controller/loop.h"

namespace crossid {
namespace {

// pid.h of 4.2: the gains' scalings, iterm relax's threshold, anti-gravity's gain.
constexpr double kPScale = 0.032029, kIScale = 0.244381, kDScale = 0.000529, kFScale = 0.013754;
constexpr double kRelaxThreshold = 40.0, kAgKi = 21.586988;
// pid.c of 4.2: d_min's filters and gains, the anti-gravity high-pass; mixer.c: the dynamic lowpass's
// update (every 5 ms, the throttle in 1 % steps).
constexpr double kDMinGainFactor = 0.00005, kDMinSetpointGainFactor = 0.00005, kDMinRangeHz = 80,
                 kDMinLowpassHz = 10, kAntiGravityHz = 15, kDynLpfUpdateUs = 5000;
constexpr int kFeatureAntiGravity = 1 << 28, kFeatureAirmode = 1 << 22;  // config/feature.h
constexpr int kFilterPt1 = 0;                                            // dterm_filter_type: 0 PT1, 1 biquad

// A header's numbers, "47,85,38" -> {47, 85, 38}.
class Headers {
 public:
  Headers(const std::vector<std::pair<std::string, std::string>>& h, const std::string& source)
      : h_(h), source_(source) {}
  const std::string* Find(std::string_view name) const {
    for (const auto& [k, v] : h_)
      if (k == name) return &v;
    return nullptr;
  }
  std::vector<int> Ints(std::string_view name, std::size_t count, std::optional<int> fallback = {}) const {
    const std::string* v = Find(name);
    if (!v) {
      if (fallback) return std::vector<int>(count, *fallback);
      throw Error(source_, fmt::format("the header has no \"{}\": the rate controller needs it", name));
    }
    std::vector<int> out;
    std::size_t a = 0;
    while (a <= v->size() && out.size() < count) {
      const std::size_t b = std::min(v->find(',', a), v->size());
      std::string_view item = std::string_view(*v).substr(a, b - a);
      while (!item.empty() && item.front() == ' ') item.remove_prefix(1);  // "1, 1"
      const std::optional<double> x = ParseDouble(item);
      if (!x) break;
      out.push_back(static_cast<int>(*x));
      a = b + 1;
    }
    if (out.size() < count)
      throw Error(source_, fmt::format("header \"{}\" is \"{}\": {} number{} expected", name, *v, count,
                                       count > 1 ? "s" : ""));
    return out;
  }
  int Int(std::string_view name, std::optional<int> fallback = {}) const {
    return Ints(name, 1, fallback)[0];
  }

 private:
  const std::vector<std::pair<std::string, std::string>>& h_;
  const std::string& source_;
};

// Betaflight's filters (common/filter.c), at the PID rate.
struct Pt1 {
  double k = 1, state = 0;
  void SetCutoff(double hz, double dt) { k = hz > 0 ? dt / (1.0 / (2 * std::numbers::pi * hz) + dt) : 1.0; }
  double Apply(double x) { return state += k * (x - state); }
};
struct BiquadLowpass {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
  double x1 = 0, x2 = 0, y1 = 0, y2 = 0;  // DF1's inputs and outputs, or (x1, x2) DF2T's states
  bool df1 = false;                       // the direct form 1 (a dynamic lowpass), else 2 transposed
  // biquadFilterInit's LPF (Q = 1/sqrt(2)); biquadFilterUpdate keeps the state.
  void SetCutoff(double hz, double dt) {
    const double w = 2 * std::numbers::pi * hz * dt, sn = std::sin(w), cs = std::cos(w);
    const double alpha = sn / std::numbers::sqrt2;  // sn / (2 Q)
    const double a0 = 1 + alpha;
    b0 = (1 - cs) / 2 / a0, b1 = (1 - cs) / a0, b2 = b0, a1 = -2 * cs / a0, a2 = (1 - alpha) / a0;
  }
  double Apply(double x) {
    if (df1) {
      const double y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
      x2 = x1, x1 = x, y2 = y1, y1 = y;
      return y;
    }
    const double y = b0 * x + x1;
    x1 = b1 * x - a1 * y + x2;
    x2 = b2 * x - a2 * y;
    return y;
  }
};

// A D-term lowpass of either type (dterm_filter_type: 0 PT1, 1 biquad); a cutoff of 0 passes.
struct DtermLowpass {
  int type = 0;
  bool on = false;
  Pt1 pt1;
  BiquadLowpass biquad;
  void Init(int filter_type, double hz, double dt, bool dynamic) {
    *this = {};
    type = filter_type, on = hz > 0, biquad.df1 = dynamic;
    SetCutoff(hz, dt);
  }
  void SetCutoff(double hz, double dt) {
    if (hz <= 0) return;
    if (type == kFilterPt1)
      pt1.SetCutoff(hz, dt);
    else
      biquad.SetCutoff(hz, dt);
  }
  double Apply(double x) { return !on ? x : type == kFilterPt1 ? pt1.Apply(x) : biquad.Apply(x); }
};

// The dynamic D-term lowpass's cutoff at the mixer throttle t (0..1; dynLpfDTermUpdate, curve expo as
// the header's or 4.2's default), an unsigned int as the firmware keeps it.
double DynamicDtermCutoff(const BetaflightRateConfig& c, double t) {
  const double expo = c.dyn_curve_expo / 10.0;
  const double cutoff =
      c.dyn_curve_expo > 0
          ? (c.dterm_dyn_max_hz - c.dterm_dyn_min_hz) * (t * (1 - t) * expo + t) + c.dterm_dyn_min_hz
          : std::max(t * (1 - t * t / 3.0) * 1.5 * c.dterm_dyn_max_hz, double(c.dterm_dyn_min_hz));
  return std::floor(cutoff);
}

// TPA's attenuation at the RX throttle (1000..2000), in integer percent as rc.c computes it.
double TpaAt(const BetaflightRateConfig& c, double throttle) {
  if (throttle < c.tpa_breakpoint) return 1.0;
  const int over = static_cast<int>(std::min(throttle, 2000.0)) - c.tpa_breakpoint;
  const int prop = throttle < 2000 ? 100 - c.tpa_rate * over / (2000 - c.tpa_breakpoint) : 100 - c.tpa_rate;
  return prop / 100.0;
}

// One axis's controller state across PID loops.
class AxisController {
 public:
  AxisController(const BetaflightRateConfig& c, int axis) : c_(c), axis_(axis), dt_(1.0 / c.pid_hz) {
    kp_ = static_cast<float>(kPScale) * static_cast<float>(c.P[axis]), ki_ = kIScale * c.I[axis],
    kd_ = kDScale * c.D[axis];
    kf_ = kFScale * c.F[axis] / 100.0;
    d_min_percent_ = c.d_min[axis] > 0 && c.d_min[axis] < c.D[axis] ? c.d_min[axis] / double(c.D[axis]) : 0;
    d_min_gyro_gain_ = c.d_min_gain * kDMinGainFactor / kDMinLowpassHz;
    d_min_sp_gain_ =
        c.d_min_gain * kDMinSetpointGainFactor * c.d_min_advance * c.pid_hz / (100 * kDMinLowpassHz);
    Reset(0);
  }

  void Reset(double iterm) {
    relax_ = {}, ag_ = {}, d_min_lp_ = {}, ff_ = {}, yaw_p_ = {};
    const bool dyn = c_.dterm_dyn_min_hz > 0;
    lp1_.Init(c_.dterm_filter_type, dyn ? c_.dterm_dyn_min_hz : c_.dterm_lowpass_hz, dt_, dyn);
    lp2_.Init(c_.dterm_filter2_type, c_.dterm_lowpass2_hz, dt_, false);
    relax_.SetCutoff(c_.iterm_relax_cutoff, dt_);
    ag_.SetCutoff(kAntiGravityHz, dt_);
    d_min_lp_.SetCutoff(kDMinLowpassHz, dt_);
    ff_.SetCutoff(c_.derivative_hz, dt_);
    yaw_p_.SetCutoff(c_.yaw_lowpass_hz, dt_);
    d_min_range_ = {};
    d_min_range_.SetCutoff(kDMinRangeHz, dt_);
    iterm_ = iterm;
    airmode_on_ = false;
    primed_ = false;
    last_dyn_us_ = -1e18;
    last_quantized_ = -1;
  }

  void SetIntegral(double iterm) { iterm_ = iterm; }

  // One PID loop at time t_us with its inputs; the terms after it.
  void Loop(double t_us, double sp, double gyro, double rc_throttle, double mixer, double stick) {
    UpdateDynamicLowpass(t_us, mixer);
    const double ag_hpf = mixer - ag_.Apply(mixer);
    const double g_d = lp2_.Apply(lp1_.Apply(gyro));
    if (!primed_) prev_g_d_ = g_d, prev_sp_ = sp, primed_ = true;
    const double tpa = Tpa(rc_throttle);
    const double e = sp - gyro;
    // In single precision, as the firmware computes it, so that the logged truncation agrees.
    P = static_cast<float>(kp_) * static_cast<float>(e) * static_cast<float>(tpa);
    if (axis_ == 2 && c_.yaw_lowpass_hz > 0) P = yaw_p_.Apply(P);
    // I: relaxed while the setpoint moves (roll and pitch, or all axes with RPY), and accelerated
    // by anti-gravity when the throttle moves.
    double ie = e;
    const double sp_hpf = std::abs(sp - relax_.Apply(sp));
    if (c_.iterm_relax > 0 && (axis_ < 2 || c_.iterm_relax == 2 || c_.iterm_relax == 4)) {
      const double factor = std::max(0.0, 1 - sp_hpf / kRelaxThreshold);
      const bool decreasing = (iterm_ > 0 && ie < 0) || (iterm_ < 0 && ie > 0);
      if (!(c_.iterm_relax >= 3 && decreasing)) ie = c_.iterm_relax_type == 1 ? ie * factor : ie;
    }
    const double accelerator = c_.anti_gravity && c_.anti_gravity_mode == 0
                                   ? std::abs(ag_hpf) * 0.01 * (c_.anti_gravity_gain - 1000)
                                   : 0;
    iterm_ = std::clamp(iterm_ + (ki_ * dt_ + dt_ * accelerator * kAgKi) * ie, -double(c_.iterm_limit),
                        double(c_.iterm_limit));
    // core.c: below the RX's min_check (the logged throttle at its bottom) and until airmode has
    // been activated by the throttle once, the integral is held at zero.
    if (c_.airmode && rc_throttle >= 1000 + 10.0 * c_.airmode_activate_throttle) airmode_on_ = true;
    if (rc_throttle < 1000.5 && !airmode_on_) iterm_ = 0;
    I = iterm_;
    const double sp_delta = sp - prev_sp_;
    prev_sp_ = sp;
    // D on the measurement, its d_min boost, TPA.
    const double delta = -(g_d - prev_g_d_) * c_.pid_hz;
    prev_g_d_ = g_d;
    double d_min = 1.0;
    if (d_min_percent_ > 0) {
      const double gyro_factor = std::abs(d_min_range_.Apply(delta)) * d_min_gyro_gain_;
      const double sp_factor = std::abs(sp_delta) * d_min_sp_gain_;
      d_min = d_min_percent_ + (1 - d_min_percent_) * std::max(gyro_factor, sp_factor);
      d_min = std::min(d_min_lp_.Apply(d_min), 1.0);
    }
    D = kd_ > 0 ? kd_ * delta * tpa * d_min : 0;
    double ff_delta = sp_delta;
    if (c_.derivative_hz > 0) ff_delta = ff_.Apply(ff_delta);
    // feedforward_transition: F grows with the stick's deflection up to 100 / transition percent.
    const double deflection =
        std::min(1.0, std::abs(stick) / (500.0 - (axis_ == 2 ? c_.yaw_deadband : c_.deadband)));
    const double transition =
        c_.ff_transition > 0 ? std::min(1.0, deflection * 100.0 / c_.ff_transition) : 1.0;
    F = kf_ * transition * ff_delta * c_.pid_hz;
  }

  double P = 0, I = 0, D = 0, F = 0;

 private:
  double Tpa(double throttle) const { return TpaAt(c_, throttle); }
  void UpdateDynamicLowpass(double t_us, double mixer) {
    if (c_.dterm_dyn_min_hz <= 0 || t_us - last_dyn_us_ < kDynLpfUpdateUs) return;
    const int q = static_cast<int>(std::lround(mixer * 100));
    if (q == last_quantized_) return;
    lp1_.SetCutoff(DynamicDtermCutoff(c_, q / 100.0), dt_);
    last_quantized_ = q;
    last_dyn_us_ = t_us;
  }

  const BetaflightRateConfig& c_;
  int axis_;
  double dt_;
  double kp_ = 0, ki_ = 0, kd_ = 0, kf_ = 0, d_min_percent_ = 0, d_min_gyro_gain_ = 0, d_min_sp_gain_ = 0;
  DtermLowpass lp1_, lp2_;
  Pt1 relax_, ag_, d_min_lp_, ff_, yaw_p_;
  BiquadLowpass d_min_range_;
  double iterm_ = 0, prev_g_d_ = 0, prev_sp_ = 0, last_dyn_us_ = 0;
  int last_quantized_ = -1;
  bool primed_ = false, airmode_on_ = false;
};

}  // namespace

BetaflightRateConfig BetaflightRateConfigFromHeaders(
    const std::vector<std::pair<std::string, std::string>>& headers, const std::string& source) {
  const Headers h(headers, source);
  BetaflightRateConfig c;
  const std::string* fw = h.Find("Firmware revision");
  c.firmware = fw ? *fw : "";
  if (!c.firmware.starts_with("Betaflight 4.2."))
    throw Error(source,
                fmt::format("the rate controller is modelled for Betaflight 4.2 (src/main/flight/pid.c "
                            "of the 4.2 releases); this log is {}",
                            c.firmware.empty() ? "of no named firmware" : "\"" + c.firmware + "\""));
  const int looptime = h.Int("looptime"), denom = h.Int("pid_process_denom");
  if (looptime <= 0 || denom <= 0)
    throw Error(source,
                fmt::format("looptime {} and pid_process_denom {} must be positive", looptime, denom));
  c.pid_hz = 1e6 / (static_cast<double>(looptime) * denom);
  const char* names[3] = {"rollPID", "pitchPID", "yawPID"};
  const std::vector<int> ff = h.Ints("feedforward_weight", 3, 0), dmin = h.Ints("d_min", 3, 0);
  for (int a = 0; a < 3; ++a) {
    const std::vector<int> pid = h.Ints(names[a], 3);
    c.P[a] = pid[0], c.I[a] = pid[1], c.D[a] = pid[2], c.F[a] = ff[a], c.d_min[a] = dmin[a];
  }
  c.tpa_rate = h.Int("tpa_rate", 0);
  c.tpa_breakpoint = h.Int("tpa_breakpoint", 2000);
  c.dterm_filter_type = h.Int("dterm_filter_type", kFilterPt1);
  c.dterm_lowpass_hz = h.Int("dterm_lowpass_hz", 0);
  const std::vector<int> dyn = h.Ints("dterm_lowpass_dyn_hz", 2, 0);
  c.dterm_dyn_min_hz = dyn[0], c.dterm_dyn_max_hz = dyn[1];
  c.dterm_filter2_type = h.Int("dterm_filter2_type", kFilterPt1);
  c.dterm_lowpass2_hz = h.Int("dterm_lowpass2_hz", 0);
  c.dterm_notch_hz = h.Int("dterm_notch_hz", 0);
  c.yaw_lowpass_hz = h.Int("yaw_lowpass_hz", 0);
  c.d_min_gain = h.Int("d_min_gain", 0);
  c.d_min_advance = h.Int("d_min_advance", 0);
  c.iterm_relax = h.Int("iterm_relax", 0);
  c.iterm_relax_type = h.Int("iterm_relax_type", 1);
  c.iterm_relax_cutoff = h.Int("iterm_relax_cutoff", 15);
  c.iterm_limit = h.Int("iterm_limit", 400);
  c.anti_gravity_mode = h.Int("anti_gravity_mode", 0);
  c.anti_gravity_gain = h.Int("anti_gravity_gain", 1000);
  const int features = h.Int("features", 0);
  c.anti_gravity = (features & kFeatureAntiGravity) != 0;
  c.airmode = (features & kFeatureAirmode) != 0;
  c.airmode_activate_throttle = h.Int("airmode_activate_throttle", 25);
  // rc_smoothing_filter_type "input, derivative": derivative 1 a PT1 (2, a biquad, is taken as one).
  const std::vector<int> types = h.Ints("rc_smoothing_filter_type", 2, 0);
  const std::vector<int> cut = h.Ints("rc_smoothing_active_cutoffs", 2, 0);
  c.derivative_hz = types[1] > 0 ? cut[1] : 0;
  c.interpolated_ff = h.Int("ff_interpolate_sp", 0) > 0;
  for (int type : {c.dterm_filter_type, c.dterm_filter2_type})
    if (type != 0 && type != 1)
      throw Error(source, fmt::format("D-term lowpass type {}: PT1 (0) and biquad (1) are modelled", type));
  c.ff_transition = h.Int("feedforward_transition", 0);
  c.deadband = h.Int("deadband", 0);
  c.yaw_deadband = h.Int("yaw_deadband", 0);
  return c;
}

BetaflightTerms ReplayBetaflightRate(const BetaflightRateConfig& c, int axis, const BetaflightAxisSignals& s,
                                     const std::vector<double>& logged_i, bool integral_from_log) {
  if (axis < 0 || axis > 2) throw Error(fmt::format("internal: axis {}", axis));
  const std::size_t n = s.time_us.size();
  BetaflightTerms out;
  for (auto* v : {&out.P, &out.I, &out.D, &out.F}) v->assign(n, 0.0);
  if (n == 0) return out;
  std::vector<double> steps;
  for (std::size_t r = 1; r < n; ++r) steps.push_back(s.time_us[r] - s.time_us[r - 1]);
  std::vector<double> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2),
                   sorted.end());
  const double frame_us = sorted.empty() ? 1e6 / c.pid_hz : sorted[sorted.size() / 2];
  const double loop_us = 1e6 / c.pid_hz;
  AxisController ctl(c, axis);
  ctl.Reset(logged_i.empty() ? 0.0 : logged_i[0]);
  auto record = [&](std::size_t r) {
    out.P[r] = std::trunc(ctl.P), out.I[r] = std::trunc(ctl.I), out.D[r] = std::trunc(ctl.D),
    out.F[r] = std::trunc(ctl.F);
  };
  auto at = [&](const std::vector<double>& v, std::size_t r) { return v.empty() ? 0.0 : v[r]; };
  ctl.Loop(s.time_us[0], s.setpoint[0], s.gyro[0], s.throttle[0], s.mixer[0], at(s.stick, 0));
  record(0);
  for (std::size_t r = 1; r < n; ++r) {
    const double span = s.time_us[r] - s.time_us[r - 1];
    if (!(span > 0) || span > 4 * frame_us) {  // a gap: start again from this frame
      ctl.Reset(logged_i.empty() ? 0.0 : logged_i[r]);
      ctl.Loop(s.time_us[r], s.setpoint[r], s.gyro[r], s.throttle[r], s.mixer[r], at(s.stick, r));
      record(r);
      continue;
    }
    // One frame ahead: the integral from the frame before, its truncated log read as the middle of
    // the count it was truncated to.
    if (integral_from_log && !logged_i.empty()) {
      const double l = logged_i[r - 1];
      ctl.SetIntegral(l > 0 ? l + 0.5 : l < 0 ? l - 0.5 : 0.0);
    }
    const int loops = std::max(1, static_cast<int>(std::lround(span / loop_us)));
    for (int j = 1; j <= loops; ++j) {
      const double f = static_cast<double>(j) / loops;
      auto lerp = [&](const std::vector<double>& v) { return v[r - 1] + f * (v[r] - v[r - 1]); };
      ctl.Loop(s.time_us[r - 1] + f * span, lerp(s.setpoint), lerp(s.gyro), lerp(s.throttle), lerp(s.mixer),
               s.stick.empty() ? 0.0 : lerp(s.stick));
    }
    record(r);
  }
  return out;
}

TermAgreement CompareTerm(const std::vector<double>& replayed, const std::vector<double>& logged,
                          double bound, const std::vector<bool>& use) {
  TermAgreement a;
  a.bound = bound;
  double se = 0, sl = 0, slr = 0, ml = 0, mr = 0;
  std::size_t within = 0;
  for (std::size_t k = 0; k < std::min(replayed.size(), logged.size()); ++k) {
    if (!use.empty() && !use[k]) continue;
    const double e = replayed[k] - logged[k];
    ++a.frames;
    se += e * e;
    sl += logged[k] * logged[k];
    ml += logged[k], mr += replayed[k];
    a.max_error = std::max(a.max_error, std::abs(e));
    if (bound > 0 && std::abs(e) <= bound) ++within;
  }
  if (a.frames == 0) return a;
  const double n = static_cast<double>(a.frames);
  ml /= n, mr /= n;
  double cl = 0, cr = 0;
  for (std::size_t k = 0; k < std::min(replayed.size(), logged.size()); ++k) {
    if (!use.empty() && !use[k]) continue;
    cl += (logged[k] - ml) * (logged[k] - ml), cr += (replayed[k] - mr) * (replayed[k] - mr);
    slr += (logged[k] - ml) * (replayed[k] - mr);
  }
  a.rms_logged = std::sqrt(sl / n);
  a.rms_error = std::sqrt(se / n);
  a.correlation = cl > 0 && cr > 0 ? slr / std::sqrt(cl * cr) : 0;
  a.within_bound = bound > 0 ? static_cast<double>(within) / n : 0;
  return a;
}

double BetaflightPBound(const BetaflightRateConfig& c, int axis) { return 1.0 + kPScale * c.P[axis]; }

double BetaflightIBound(const BetaflightRateConfig& c, int axis, double loops_per_frame) {
  return 1.5 + 0.5 * kIScale * c.I[axis] * loops_per_frame / c.pid_hz;
}

namespace {

// The linear form of one axis's PID (BetaflightRateLoop): AxisController's arithmetic with what is not
// linear held at an operating point. x = [lp1 (4), lp2 (4), previous g_D, previous setpoint, I, F's
// derivative PT1, yaw's P PT1]; the lowpasses' states as their kind keeps them (PT1: 1, biquad DF2T: 2,
// DF1: 4), the rest zero. Inputs in rad/s, the output the PID sum / 1000 (ctl_roll ...).
class BetaflightLinearLoop : public LoopStep {
 public:
  BetaflightLinearLoop(const BetaflightRateConfig& c, int axis, double mixer, double rc_throttle)
      : c_(c), axis_(axis), dt_(1.0 / c.pid_hz) {
    kp_ = static_cast<float>(kPScale) * static_cast<float>(c.P[axis]);
    ki_ = kIScale * c.I[axis];
    kd_ = kDScale * c.D[axis];
    kf_ = kFScale * c.F[axis] / 100.0;
    tpa_ = TpaAt(c, rc_throttle);
    // d_min: the D gain at its base (the boost follows the gyro's and the setpoint's speed).
    d_min_ = c.d_min[axis] > 0 && c.d_min[axis] < c.D[axis] ? c.d_min[axis] / double(c.D[axis]) : 1.0;
    const bool dyn = c.dterm_dyn_min_hz > 0;
    lp1_.Init(c.dterm_filter_type, dyn ? DynamicDtermCutoff(c, mixer) : c.dterm_lowpass_hz, dt_, dyn);
    lp2_.Init(c.dterm_filter2_type, c.dterm_lowpass2_hz, dt_, false);
    ff_.SetCutoff(c.derivative_hz, dt_);
    yaw_p_.SetCutoff(c.yaw_lowpass_hz, dt_);
  }
  int states() const override { return 13; }
  int free_states() const override { return 1; }
  std::vector<std::string> free_state_names() const override { return {"integrator0"}; }
  // At rest at the first sample: the lowpasses holding its gyro, the derivatives zero; the integral free.
  void Start(double r0, double y0, const double* free, double* x) const override {
    const double sp = r0 * kToDeg, g = y0 * kToDeg;
    std::fill(x, x + states(), 0.0);
    Settle(lp1_, g, x);
    Settle(lp2_, g, x + 4);
    x[8] = g;
    x[9] = sp;
    x[10] = free[0] * 1000;  // the integrator in the firmware's counts
    if (axis_ == 2 && c_.yaw_lowpass_hz > 0) x[12] = kp_ * (sp - g) * tpa_;
  }
  double Step(double* x, double r, double y) const override {
    const double sp = r * kToDeg, gyro = y * kToDeg;
    DtermLowpass lp1 = lp1_, lp2 = lp2_;
    Load(&lp1, x);
    Load(&lp2, x + 4);
    const double g_d = lp2.Apply(lp1.Apply(gyro));
    Store(lp1, x);
    Store(lp2, x + 4);
    double P = kp_ * (sp - gyro) * tpa_;
    if (axis_ == 2 && c_.yaw_lowpass_hz > 0) {
      Pt1 f = yaw_p_;
      f.state = x[12];
      P = f.Apply(P);
      x[12] = f.state;
    }
    x[10] += ki_ * dt_ * (sp - gyro);
    const double delta = -(g_d - x[8]) * c_.pid_hz;
    x[8] = g_d;
    const double D = kd_ > 0 ? kd_ * delta * tpa_ * d_min_ : 0;
    double ff_delta = sp - x[9];
    x[9] = sp;
    if (c_.derivative_hz > 0) {
      Pt1 f = ff_;
      f.state = x[11];
      ff_delta = f.Apply(ff_delta);
      x[11] = f.state;
    }
    const double F = kf_ * ff_delta * c_.pid_hz;
    return (P + x[10] + D + F) / 1000;
  }

 private:
  static constexpr double kToDeg = 180 / std::numbers::pi;
  static void Load(DtermLowpass* f, const double* x) {
    f->pt1.state = x[0];
    f->biquad.x1 = x[0], f->biquad.x2 = x[1], f->biquad.y1 = x[2], f->biquad.y2 = x[3];
  }
  static void Store(const DtermLowpass& f, double* x) {
    if (!f.on) return;
    if (f.type == kFilterPt1) {
      x[0] = f.pt1.state;
    } else {
      x[0] = f.biquad.x1, x[1] = f.biquad.x2, x[2] = f.biquad.y1, x[3] = f.biquad.y2;
    }
  }
  // A lowpass's state at rest under the input g (unit DC gain: its output g).
  static void Settle(const DtermLowpass& f, double g, double* x) {
    if (!f.on) return;
    if (f.type == kFilterPt1) {
      x[0] = g;
    } else if (f.biquad.df1) {
      x[0] = x[1] = x[2] = x[3] = g;
    } else {
      x[0] = g * (1 - f.biquad.b0);
      x[1] = g * (f.biquad.b2 - f.biquad.a2);
    }
  }
  const BetaflightRateConfig& c_;
  int axis_;
  double dt_, kp_ = 0, ki_ = 0, kd_ = 0, kf_ = 0, tpa_ = 1, d_min_ = 1;
  DtermLowpass lp1_, lp2_;
  Pt1 ff_, yaw_p_;
};

}  // namespace

LinearLoopController BetaflightRateLoop(const BetaflightRateConfig& c, int axis, double mixer_throttle,
                                        double rc_throttle) {
  if (axis < 0 || axis > 2) throw Error(fmt::format("internal: axis {}", axis));
  const BetaflightLinearLoop loop(c, axis, mixer_throttle, rc_throttle);
  static const char* const kNames[] = {"roll", "pitch", "yaw"};
  return Linearised(
      loop, 1.0 / c.pid_hz,
      fmt::format(
          "{} rate PID {} at {:g} Hz: P {} I {} D {} (d_min {}) F {}, TPA {:.0f} %, D lowpass {} Hz{}",
          c.firmware, kNames[axis], c.pid_hz, c.P[axis], c.I[axis], c.D[axis], c.d_min[axis], c.F[axis],
          100 * TpaAt(c, rc_throttle),
          c.dterm_dyn_min_hz > 0 ? DynamicDtermCutoff(c, mixer_throttle) : c.dterm_lowpass_hz,
          c.dterm_lowpass2_hz > 0 ? fmt::format(" and {} Hz", c.dterm_lowpass2_hz) : ""));
}

const std::vector<std::string>& BetaflightRateHeaderNames() {
  static const std::vector<std::string> names = {"looptime",
                                                 "pid_process_denom",
                                                 "rollPID",
                                                 "pitchPID",
                                                 "yawPID",
                                                 "feedforward_weight",
                                                 "d_min",
                                                 "tpa_rate",
                                                 "tpa_breakpoint",
                                                 "dterm_filter_type",
                                                 "dterm_lowpass_hz",
                                                 "dterm_lowpass_dyn_hz",
                                                 "dterm_filter2_type",
                                                 "dterm_lowpass2_hz",
                                                 "dterm_notch_hz",
                                                 "yaw_lowpass_hz",
                                                 "d_min_gain",
                                                 "d_min_advance",
                                                 "iterm_relax",
                                                 "iterm_relax_type",
                                                 "iterm_relax_cutoff",
                                                 "iterm_limit",
                                                 "anti_gravity_mode",
                                                 "anti_gravity_gain",
                                                 "features",
                                                 "airmode_activate_throttle",
                                                 "rc_smoothing_filter_type",
                                                 "rc_smoothing_active_cutoffs",
                                                 "ff_interpolate_sp",
                                                 "feedforward_transition",
                                                 "deadband",
                                                 "yaw_deadband"};
  return names;
}

std::vector<std::pair<std::string, std::string>> BetaflightHeadersOfMetadata(
    const std::vector<std::pair<std::string, std::string>>& metadata) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [k, v] : metadata) {
    if (k == "firmware") out.emplace_back("Firmware revision", v);
    if (k.rfind("bf_", 0) == 0) out.emplace_back(k.substr(3), v);
  }
  return out;
}

}  // namespace crossid
