#include "flight/simulator.h"

#include <fmt/format.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <random>

#include "common/error.h"
#include "common/numbers.h"

namespace crossid {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

struct ScenarioInfo {
  Scenario s;
  const char* name;
  double duration;
};
constexpr ScenarioInfo kScenarios[] = {
    {Scenario::kTrimHover, "trim-hover", 60},
    {Scenario::kChirpRoll, "chirp-roll", 130},
    {Scenario::kChirpPitch, "chirp-pitch", 130},
    {Scenario::kChirpYaw, "chirp-yaw", 130},
    {Scenario::kChirpThrottle, "chirp-throttle", 130},
    {Scenario::kAttitudeRegulation, "attitude-regulation", 65},
    {Scenario::kAttitudeTracking, "attitude-tracking", 65},
    {Scenario::kAttitudeSweep, "attitude-sweep", 135},
    {Scenario::kPositionHold, "position-hold", 125},
    {Scenario::kPositionSweep, "position-sweep", 215},
};

}  // namespace

Scenario ParseScenario(const std::string& name) {
  std::string all;
  for (const auto& i : kScenarios) {
    if (name == i.name) return i.s;
    all += (all.empty() ? "" : ", ") + std::string(i.name);
  }
  throw Error(fmt::format("unknown scenario \"{}\": {}", name, all));
}

std::string ScenarioName(Scenario s) {
  for (const auto& i : kScenarios) {
    if (i.s == s) return i.name;
  }
  return "?";
}

WindOptions DefaultWind() {
  WindOptions w;
  w.mean = {1.06, 1.06, 0.0};  // 1.5 m/s towards the north-east
  w.gust_std = 0.6;
  w.gust_time = 3.0;
  return w;
}

GyroPlantParams GyroParamsFromVehicle(const VehicleFile& vf) {
  const Vehicle& v = vf.params;
  GyroPlantParams p;
  p.body = FullConstantsFromVehicle(vf);
  auto need = [&](const auto& m, const char* key) {
    if (!m) {
      throw Error(
          vf.path,
          fmt::format("{} is missing: the gyro plant needs it (identify it, or simulate the full model)",
                      key));
    }
    return *m;
  };
  p.hover_roll = need(v.gyro_hover.roll, "gyro.hover.roll");
  p.hover_pitch = need(v.gyro_hover.pitch, "gyro.hover.pitch");
  p.hover_yaw_rate = need(v.gyro_hover.yaw_rate, "gyro.hover.yaw_rate");
  p.cruise_roll_rate = need(v.gyro_cruise.roll_rate, "gyro.cruise.roll_rate");
  p.cruise_pitch_rate = need(v.gyro_cruise.pitch_rate, "gyro.cruise.pitch_rate");
  p.cruise_yaw_rate = need(v.gyro_cruise.yaw_rate, "gyro.cruise.yaw_rate");
  if (v.trim) {
    p.ua0 = v.trim->ua;
    p.ue0 = v.trim->ue;
    p.uth0 = v.trim->uth;
    p.ur0 = v.trim->ur;
    p.phi0 = v.trim->phi;
    p.theta0 = v.trim->theta;
  }
  return p;
}

FullModelConstants FullConstantsFromVehicle(const VehicleFile& vf) {
  const Vehicle& v = vf.params;
  FullModelConstants c;
  c.mass = vf.Require(v.vehicle.mass, "vehicle.mass");
  c.arm = vf.Require(v.vehicle.arm_length, "vehicle.arm_length");
  if (!v.vehicle.inertia) throw Error(vf.path, "vehicle.inertia is missing");
  c.Jxx = v.vehicle.inertia->Jxx;
  c.Jyy = v.vehicle.inertia->Jyy;
  c.Jzz = v.vehicle.inertia->Jzz;
  c.K_f = vf.Require(v.rotor.K_f, "rotor.K_f");
  c.tau_f = vf.Require(v.rotor.tau_f, "rotor.tau_f");
  c.K_v = vf.Require(v.rotor.K_v, "rotor.K_v");
  c.d = vf.Require(v.rotor.d, "rotor.d");
  c.drag = v.vehicle.drag.value_or(0.0);
  if (v.trim) c.motor_trim = v.trim->uth;
  return c;
}

// ---- the full model with its gyro emulation ---------------------------------------------

FullPlant::FullPlant(const FullModelConstants& c, const GyroPlantParams& gyro, GyroMode mode,
                     const GyroEmulationGains& g)
    : c_(c), gp_(gyro), mode_(mode), g_(g) {
  Reset({0, 0, 0}, 0);
}

void FullPlant::Reset(const Eigen::Vector3d& pos, double psi) {
  x_.setZero();
  x_.segment<3>(FullIndex::kPos) = pos;
  x_(FullIndex::kEul + 2) = psi;
  Step(GyroInputs{gp_.ua0, gp_.ue0, gp_.uth0, gp_.ur0}, 1e-9, {0, 0, 0});
}

Eigen::Vector4d FullPlant::Emulate(const FullState<double>& x, const GyroInputs& in) const {
  const double p = x(FullIndex::kRate), q = x(FullIndex::kRate + 1), r = x(FullIndex::kRate + 2);
  double p_cmd, q_cmd;
  if (mode_ == GyroMode::kHover) {
    // Angle hold: the stick sets the angle (the identified static gain about the trim).
    const double phi_cmd = gp_.phi0 + gp_.hover_roll.K * (in.ua - gp_.ua0);
    const double theta_cmd = gp_.theta0 + gp_.hover_pitch.K * (in.ue - gp_.ue0);
    p_cmd = g_.angle * (phi_cmd - x(FullIndex::kEul));
    q_cmd = g_.angle * (theta_cmd - x(FullIndex::kEul + 1));
  } else {
    p_cmd = gp_.cruise_roll_rate.K * (in.ua - gp_.ua0);
    q_cmd = gp_.cruise_pitch_rate.K * (in.ue - gp_.ue0);
  }
  const double r_cmd =
      (mode_ == GyroMode::kHover ? gp_.hover_yaw_rate.K : gp_.cruise_yaw_rate.K) * (in.ur - gp_.ur0);
  return MixCross(in.uth, g_.rate_roll * (p_cmd - p), g_.rate_pitch * (q_cmd - q), g_.rate_yaw * (r_cmd - r));
}

Eigen::Vector4d FullPlant::MotorsNow(const GyroInputs& in) const {
  Eigen::Vector4d m = Emulate(x_, in);
  for (int i = 0; i < 4; ++i) m(i) = SaturateMotor(m(i));
  return m;
}

void FullPlant::Step(const GyroInputs& in, double dt, const Eigen::Vector3d& wind, double max_substep,
                     const GyroPlant::InputSignal& signal) {
  const int n = std::max(1, static_cast<int>(std::ceil(dt / max_substep - 1e-9)));
  const double h = dt / n;
  Eigen::Vector4d motors = Emulate(x_, in);
  for (int i = 0; i < n; ++i) {
    // The gyro runs faster than the autopilot: every substep, on the stick as it is then.
    motors = Emulate(x_, signal ? signal(t_ + i * h) : in);
    const auto f = [&](const FullState<double>& s) { return FullDerivative<double>(s, motors, wind, c_); };
    const FullState<double> k1 = f(x_), k2 = f(x_ + h / 2 * k1), k3 = f(x_ + h / 2 * k2), k4 = f(x_ + h * k3);
    x_ += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  t_ += dt;
  VehicleState& o = out_;
  o.pos = x_.segment<3>(FullIndex::kPos);
  o.vel_body = x_.segment<3>(FullIndex::kVel);
  o.eul = x_.segment<3>(FullIndex::kEul);
  o.rate = x_.segment<3>(FullIndex::kRate);
  const Eigen::Matrix3d R = RotationBodyToNed(o.eul(0), o.eul(1), o.eul(2));
  o.vel_ned = R * o.vel_body;
  Eigen::Vector3d accel;
  FullDerivative<double>(x_, motors, wind, c_, &accel);
  o.accel = accel;
  o.saturated = (motors.array().abs() > 1.0).any();
  for (int i = 0; i < 4; ++i) o.motors(i) = SaturateMotor(motors(i));
}

// ---- the pilot --------------------------------------------------------------------------------

namespace {

/// A pilot in manual mode (section 3.3.2.4): hovers, flies sweeps on one channel with a
/// non-linear frequency rise and a wandering amplitude, corrects nothing but the vehicle's
/// leaving the field while sweeping, and brings it back between sweeps. Holds the altitude
/// with the throttle unless sweeping it.
class Pilot {
 public:
  Pilot(const GyroPlantParams& gp, GyroMode mode, std::uint64_t seed, double radius)
      : gp_(gp), mode_(mode), rng_(seed), radius_(radius) {
    std::uniform_real_distribution<double> u(0.9, 1.25);
    warp_ = u(rng_);  // how unevenly this pilot raises the frequency
  }

  /// The stick a sweep moves, parsed once (not compared as a string every tick).
  enum class Stick { kNone, kUa, kUe, kUth, kUr };
  static Stick StickNamed(const std::string& axis) {
    return axis == "ua"    ? Stick::kUa
           : axis == "ue"  ? Stick::kUe
           : axis == "uth" ? Stick::kUth
           : axis == "ur"  ? Stick::kUr
                           : Stick::kNone;
  }
  static double* Slot(GyroInputs* u, Stick s) {
    switch (s) {
      case Stick::kUa:
        return &u->ua;
      case Stick::kUe:
        return &u->ue;
      case Stick::kUth:
        return &u->uth;
      case Stick::kUr:
        return &u->ur;
      case Stick::kNone:
        break;
    }
    return nullptr;
  }
  // The hand's jitter on a stick: channels 0 1 2 on ua ue ur, half of channel 3 on the throttle.
  double Jitter(Stick s) const {
    switch (s) {
      case Stick::kUa:
        return jitter_[0];
      case Stick::kUe:
        return jitter_[1];
      case Stick::kUr:
        return jitter_[2];
      case Stick::kUth:
        return 0.5 * jitter_[3];
      case Stick::kNone:
        break;
    }
    return 0;
  }

  void SetSweep(const std::string& axis, const ChirpOptions& profile, double start) {
    axis_ = StickNamed(axis);
    profile_ = profile;
    start_ = start;
  }

  /// The sweep's deviation at time t (0 outside sweeps), with the pilot's imperfections: the
  /// profile's time runs as T (tau / T)^warp, so the frequency rise is not linear.
  double SweepValue(double t, bool* sweeping) const {
    *sweeping = false;
    if (axis_ == Stick::kNone) return 0;
    const ChirpOptions& o = profile_;
    const double period = o.duration_s + o.gap_s;
    const double rel = t - start_;
    if (rel < 0) return 0;
    const int k = static_cast<int>(std::floor(rel / period));
    if (k >= o.repeat) return 0;
    const double tau = rel - k * period;
    if (tau > o.duration_s) return 0;
    *sweeping = true;
    const double T = o.duration_s;
    const double warped = T * std::pow(tau / T, warp_);
    double ph, f;
    ChirpPhase(o, warped, &ph, &f);
    double amp = o.amplitude;
    const double edge = std::min(tau, T - tau);
    if (edge < 1.0) amp *= 0.5 - 0.5 * std::cos(std::numbers::pi * edge);  // eases in and out
    if (o.wander > 0) {
      amp *= 1.0 + o.wander * std::sin(2 * std::numbers::pi * 0.06 * t + 1.3 * k + warp_);
    }
    return amp * std::sin(ph);
  }

  GyroInputs Command(double t, const Measurement& m, const Eigen::Vector3d& home, double dt) {
    GyroInputs u{gp_.ua0, gp_.ue0, gp_.uth0, gp_.ur0};
    bool sweeping = false;
    const double sweep = SweepValue(t, &sweeping);
    const Eigen::Vector3d err = home - m.s.pos;
    const double dist = std::hypot(err(0), err(1));
    const bool correct_xy = !sweeping || dist > radius_;
    // Small stick jitter: a human hand.
    for (double& j : jitter_) j = 0.97 * j + 0.0015 * noise_(rng_);
    // Position: desired tilt from the position error, in the heading frame.
    double phi_des = gp_.phi0, theta_des = gp_.theta0;
    if (correct_xy) {
      const double c = std::cos(m.s.eul(2)), s = std::sin(m.s.eul(2));
      const double ex = c * err(0) + s * err(1), ey = -s * err(0) + c * err(1);
      const Eigen::Vector3d vb = m.s.vel_ned;
      const double vx = c * vb(0) + s * vb(1), vy = -s * vb(0) + c * vb(1);
      // A gentle hand: at most 3 degrees of correction, about the hover attitude.
      theta_des = gp_.theta0 + std::clamp(-(0.02 * ex - 0.1 * vx), -0.05, 0.05);
      phi_des = gp_.phi0 + std::clamp(0.02 * ey - 0.1 * vy, -0.05, 0.05);
    }
    if (mode_ == GyroMode::kHover) {
      u.ua = gp_.ua0 + (phi_des - gp_.phi0) / gp_.hover_roll.K;
      u.ue = gp_.ue0 + (theta_des - gp_.theta0) / gp_.hover_pitch.K;
    } else {
      // In cruise mode the gyro only holds rates: the pilot flies the angles himself.
      const double sr = gp_.cruise_roll_rate.K < 0 ? -1 : 1, sp = gp_.cruise_pitch_rate.K < 0 ? -1 : 1;
      u.ua = gp_.ua0 + sr * (0.35 * (phi_des - m.s.eul(0)) - 0.06 * m.s.rate(0));
      u.ue = gp_.ue0 + sp * (0.35 * (theta_des - m.s.eul(1)) - 0.06 * m.s.rate(1));
    }
    // Heading: held gently between sweeps, left alone during them (unless sweeping yaw).
    const double ky = mode_ == GyroMode::kHover ? gp_.hover_yaw_rate.K : gp_.cruise_yaw_rate.K;
    if (!sweeping)
      u.ur = gp_.ur0 + (ky < 0 ? -1 : 1) * (0.3 * WrapPi(psi_home_ - m.s.eul(2)) - 0.1 * m.s.rate(2));
    // Altitude: throttle PD, unless the throttle is being swept (then only far off).
    const double alt_err = home(2) - m.s.pos(2);  // NED: positive when too high
    if (axis_ != Stick::kUth || !sweeping) {
      u.uth = gp_.uth0 - std::clamp(0.05 * alt_err - 0.08 * m.s.vel_ned(2), -0.1, 0.1);
    } else if (std::abs(alt_err) > 3.0) {  // sweeping the throttle: only keep it in the field
      u.uth = gp_.uth0 - std::clamp(0.02 * alt_err - 0.03 * m.s.vel_ned(2), -0.03, 0.03);
    }
    u.ua += jitter_[0];
    u.ue += jitter_[1];
    u.ur += jitter_[2];
    u.uth += 0.5 * jitter_[3];
    if (sweeping) {
      GyroInputs trim{gp_.ua0, gp_.ue0, gp_.uth0, gp_.ur0};
      *Slot(&u, axis_) = *Slot(&trim, axis_) + sweep + Jitter(axis_);
    }
    (void)dt;
    return u;
  }

  double psi_home_ = 0;

 private:
  GyroPlantParams gp_;
  GyroMode mode_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  double radius_;
  double warp_ = 1.0;
  double jitter_[4] = {0, 0, 0, 0};
  Stick axis_ = Stick::kNone;
  ChirpOptions profile_;
  double start_ = 0;
};

ChirpOptions DefaultSweep(const std::string& axis, GyroMode mode) {
  ChirpOptions o;
  o.f0_hz = 0.2;
  o.f1_hz = mode == GyroMode::kCruise ? 3.0 : 2.0;
  o.duration_s = 30;
  o.repeat = 3;
  o.gap_s = 10;
  o.wander = 0.15;
  o.dwell_cycles = 0;
  if (axis == "ua" || axis == "ue") o.amplitude = mode == GyroMode::kHover ? 0.09 : 0.05;
  if (axis == "ur") o.amplitude = 0.1;
  if (axis == "uth") {
    o.amplitude = 0.08;  // the altitude corrections between sweeps are about 0.05: stay clear of them
    o.f1_hz = 3.0;
  }
  return o;
}

}  // namespace

// The stick a scenario or a given profile sweeps ("" for none).
std::string SweptStick(const SimOptions& opt) {
  std::string axis;
  switch (opt.scenario) {
    case Scenario::kChirpRoll:
      axis = "ua";
      break;
    case Scenario::kChirpPitch:
      axis = "ue";
      break;
    case Scenario::kChirpYaw:
      axis = "ur";
      break;
    case Scenario::kChirpThrottle:
      axis = "uth";
      break;
    default:
      break;
  }
  if (opt.profile) {
    if (opt.profile_axis.empty()) throw Error("a sweep profile needs the stick it moves (ua, ue, uth or ur)");
    axis = opt.profile_axis;
  }
  if (!axis.empty() && axis != "ua" && axis != "ue" && axis != "uth" && axis != "ur") {
    throw Error(fmt::format("the swept stick must be ua, ue, uth or ur, found \"{}\"", axis));
  }
  return axis;
}

// The log's channels, filled a sample at a time with each value beside its name (the columns
// are the names of the first row, in its order; every row names the same ones).
class ChannelTable {
 public:
  explicit ChannelTable(std::size_t samples) : n_(samples) {}
  void Put(std::size_t k, std::initializer_list<std::pair<const char*, double>> row) {
    if (names_.empty()) {
      for (const auto& [name, v] : row) {
        names_.emplace_back(name);
        data_.emplace_back(n_, NAN);
      }
    }
    std::size_t c = 0;
    for (const auto& [name, v] : row) data_[c++][k] = v;
  }
  void Resize(std::size_t samples) {
    for (auto& col : data_) col.resize(samples);
  }
  void MoveInto(Dataset* d) {
    for (std::size_t c = 0; c < names_.size(); ++c) d->AddChannel(names_[c], std::move(data_[c]));
  }

 private:
  std::size_t n_;
  std::vector<std::string> names_;
  std::vector<std::vector<double>> data_;
};

namespace {

// The flight's length, checked against the rate and the size a simulated flight may have.
double CheckedDuration(const SimOptions& opt) {
  double duration = opt.duration;
  for (const auto& i : kScenarios) {
    if (i.s == opt.scenario && duration <= 0) duration = i.duration;
  }
  if (!(opt.rate_hz > 0) || !(duration > 0) || !std::isfinite(duration) || !(opt.rate_hz <= kMaxSimRateHz)) {
    throw Error(fmt::format("the duration and rate must be positive and finite, the rate at most {:g} Hz",
                            kMaxSimRateHz));
  }
  if (duration * opt.rate_hz > static_cast<double>(kMaxSimSamples)) {
    throw Error(fmt::format("{:g} s at {:g} Hz is {:.4g} samples, above the {} a simulated flight may have",
                            duration, opt.rate_hz, duration * opt.rate_hz, kMaxSimSamples));
  }
  return duration;
}

bool FlownByAutopilot(Scenario s) {
  return s == Scenario::kAttitudeRegulation || s == Scenario::kAttitudeTracking ||
         s == Scenario::kAttitudeSweep || s == Scenario::kPositionHold || s == Scenario::kPositionSweep;
}

// The autopilot's phase of a scenario: engaged bumplessly at engage_at, its references (a
// sinusoid of varying amplitude when tracking, the position where the switch was flipped when
// holding), the pilot keeping the altitude (section 4.5).
class AutopilotPhase {
 public:
  AutopilotPhase(const VehicleFile& vehicle, const SimOptions& opt, const GyroPlantParams& gp,
                 const Eigen::Vector3d& home)
      : opt_(opt),
        active_(FlownByAutopilot(opt.scenario)),
        ap_(GainsFromVehicle(vehicle.params, opt.tuned_gains), gp, opt.gyro_mode),
        hold_(home.head<2>()) {}
  static constexpr double kEngageAt = 5.0;
  bool active() const { return active_; }
  bool On(double tk) const { return active_ && tk >= kEngageAt; }

  // The controller's command at tk (NaN when the scenario has no autopilot), its references in refs.
  GyroInputs Command(double tk, const Measurement& m, const GyroInputs& manual, double dt,
                     AutopilotRefs* refs) {
    AutopilotRefs& r = *refs;
    if (active_ && tk >= kEngageAt && !engaged_) hold_ = m.s.pos.head<2>();
    r.x = hold_(0);
    r.y = hold_(1);
    GyroInputs ctl{NAN, NAN, NAN, NAN};
    if (!active_) return ctl;
    if (opt_.scenario == Scenario::kAttitudeTracking) {
      // A sinusoid of varying amplitude (Figure 4.5): 5 to 15 degrees at 0.1 Hz on roll and pitch.
      const double a = (10 + 5 * std::sin(2 * std::numbers::pi * 0.02 * tk)) / kDeg;
      r.phi = a * std::sin(2 * std::numbers::pi * 0.1 * tk);
      r.theta = a * std::sin(2 * std::numbers::pi * 0.1 * tk + std::numbers::pi / 2);
    }
    r.position = opt_.scenario == Scenario::kPositionHold || opt_.scenario == Scenario::kPositionSweep;
    AutopilotInputs ai{m.s.pos(0), m.s.pos(1), m.s.vel_ned(0), m.s.vel_ned(1), m.s.eul(0),
                       m.s.eul(1), m.s.eul(2), m.s.rate(0),    m.s.rate(1),    m.s.rate(2)};
    if (On(tk) && !engaged_) {
      ap_.Engage(manual, ai, r);  // bumpless: the fail-safe switch flips to autopilot
      engaged_ = true;
    }
    ctl = ap_.Update(ai, &r, dt);
    ctl.uth = manual.uth;  // the pilot keeps the altitude (section 4.5)
    return ctl;
  }

 private:
  const SimOptions& opt_;
  bool active_;
  Autopilot ap_;
  bool engaged_ = false;
  Eigen::Vector2d hold_;  // position hold: where the switch was flipped
};

// The loop a sweep scenario measures (SimOptions::sweep_loop), checked once.
enum class SweptLoop { kNone, kRoll, kPitch, kHeading, kX, kY };
SweptLoop SweptLoopOf(const SimOptions& opt) {
  const std::string& l = opt.sweep_loop;
  if (opt.scenario == Scenario::kAttitudeSweep) {
    if (l.empty() || l == "roll") return SweptLoop::kRoll;
    if (l == "pitch") return SweptLoop::kPitch;
    if (l == "heading" || l == "yaw") return SweptLoop::kHeading;
    throw Error(fmt::format("attitude-sweep sweeps the roll, pitch or heading loop, not \"{}\"", l));
  }
  if (opt.scenario == Scenario::kPositionSweep) {
    if (l.empty() || l == "x") return SweptLoop::kX;
    if (l == "y") return SweptLoop::kY;
    throw Error(fmt::format("position-sweep sweeps the x or y position loop, not \"{}\"", l));
  }
  if (!l.empty()) throw Error("a swept loop is for the attitude-sweep and position-sweep scenarios");
  return SweptLoop::kNone;
}

// A logarithmic sweep added to a controller's output, as ArduPilot's SystemID mode injects into the
// mixer, from 10 s, eased in and out over a second, the references held: attitude loops 0.1 Hz to 0.4
// of the loop rate over 120 s, 0.05 of full input; position loops 0.03 to 3 Hz over 200 s, 1 m/s^2
// (5.8 degrees of tilt). The log's ctl_ua (ctl_an) is the controller's output, ua (acc_n) what the
// plant receives: their difference the injection (crossid margins LOG --controller-output ctl_ua
// --plant-input ua).
double SweepAt(const SimOptions& opt, SweptLoop loop, double tk) {
  const bool position = loop == SweptLoop::kX || loop == SweptLoop::kY;
  ChirpOptions c;
  c.f0_hz = position ? 0.03 : 0.1;
  c.f1_hz = position ? std::min(3.0, 0.4 * opt.rate_hz) : 0.4 * opt.rate_hz;
  c.duration_s = position ? 200 : 120;
  c.logarithmic = true;
  c.rate_hz = opt.rate_hz;
  const double tau = tk - 10.0;
  if (!(tau >= 0 && tau <= c.duration_s)) return 0;
  double ph = 0, f = 0;
  ChirpPhase(c, tau, &ph, &f);
  const double edge = std::min(1.0, std::min(tau, c.duration_s - tau));
  const double a = opt.sweep_amplitude > 0 ? opt.sweep_amplitude : position ? 1.0 : 0.05;
  return a * (0.5 - 0.5 * std::cos(std::numbers::pi * edge)) * std::sin(ph);
}

void InjectSweep(const SimOptions& opt, SweptLoop loop, double tk, GyroInputs* u) {
  double* slot = loop == SweptLoop::kRoll ? &u->ua : loop == SweptLoop::kPitch ? &u->ue : &u->ur;
  *slot = std::clamp(*slot + SweepAt(opt, loop, tk), -1.0, 1.0);
}

// One sample of the log: what the INS reports, and what was commanded.
void LogSample(ChannelTable* data, std::size_t k, const Measurement& m, const VehicleState& s,
               const GyroInputs& u, const Eigen::Vector4d& motors_now, double mode, const GyroInputs& ctl,
               const AutopilotRefs& refs, bool autopilot) {
  const Eigen::Vector3d& p = m.s.pos;
  data->Put(k, {{"x", p(0)},
                {"y", p(1)},
                {"z", p(2)},
                {"vn", m.s.vel_ned(0)},
                {"ve", m.s.vel_ned(1)},
                {"vd", m.s.vel_ned(2)},
                {"u", m.s.vel_body(0)},
                {"v", m.s.vel_body(1)},
                {"w", m.s.vel_body(2)},
                {"phi", m.s.eul(0)},
                {"theta", m.s.eul(1)},
                {"psi", WrapPi(m.s.eul(2))},
                {"p", m.s.rate(0)},
                {"q", m.s.rate(1)},
                {"r", m.s.rate(2)},
                {"acx", m.s.accel(0)},
                {"acy", m.s.accel(1)},
                {"acz", m.s.accel(2)},
                {"ua", u.ua},
                {"ue", u.ue},
                {"uth", u.uth},
                {"ur", u.ur},
                {"m1", motors_now(0)},
                {"m2", motors_now(1)},
                {"m3", motors_now(2)},
                {"m4", motors_now(3)},
                {"mode", mode},
                {"ctl_ua", ctl.ua},
                {"ctl_ue", ctl.ue},
                {"ctl_uth", ctl.uth},
                {"ctl_ur", ctl.ur},
                {"ref_phi", autopilot ? refs.phi : NAN},
                {"ref_theta", autopilot ? refs.theta : NAN},
                {"ref_psi", autopilot ? refs.psi : NAN},
                {"ref_x", refs.position ? refs.x : NAN},
                {"ref_y", refs.position ? refs.y : NAN},
                {"ref_z", NAN},
                {"baro_alt", m.baro_alt},
                {"gps_alt", m.gps_alt},
                {"sat", s.saturated ? 1.0 : 0.0}});
}

// The hardware-in-the-loop tick hook's timing, a sample at a time, and its summary.
struct LoopTiming {
  std::vector<double> dt, compute, missed;
  double jitter_sq = 0;
  void Record(const SimOptions& opt, std::size_t k, const GyroInputs& u, double h, SimSummary* sum) {
    double period = NAN, comp = NAN;
    bool miss = false;
    opt.tick_hook(k, u, &period, &comp, &miss);
    dt.push_back(period);
    compute.push_back(comp);
    missed.push_back(miss ? 1.0 : 0.0);
    if (std::isfinite(period) && k > 0) {
      jitter_sq += (period - h) * (period - h);
      sum->period_max = std::max(sum->period_max, period);
    }
    if (std::isfinite(comp)) sum->compute_max = std::max(sum->compute_max, comp);
    if (miss) ++sum->missed_deadlines;
  }
  void Resize(std::size_t n) {
    dt.resize(n);
    compute.resize(n);
    missed.resize(n);
  }
  // The channels loop_dt, loop_compute, loop_missed and the jitter, into the log.
  void MoveInto(Dataset* d, SimSummary* sum) {
    dt.resize(d->size(), NAN);
    compute.resize(d->size(), NAN);
    missed.resize(d->size(), 0.0);
    d->AddChannel("loop_dt", std::move(dt));
    d->AddChannel("loop_compute", std::move(compute));
    d->AddChannel("loop_missed", std::move(missed));
    sum->period_jitter_rms = d->size() > 1 ? std::sqrt(jitter_sq / static_cast<double>(d->size() - 1)) : 0;
    d->metadata().Set("hil", "1");
  }
};

// The autopilot's scores on the true state, once the switch-in transient is over.
struct Scores {
  double att_sq = 0, pos_sq = 0;
  std::size_t att_n = 0, pos_n = 0;
  void Add(const VehicleState& s, const AutopilotRefs& refs, SimSummary* sum) {
    const double ea = std::max(std::abs(s.eul(0) - refs.phi), std::abs(s.eul(1) - refs.theta)) * kDeg;
    sum->max_attitude_error_deg = std::max(sum->max_attitude_error_deg, ea);
    att_sq += ea * ea;
    ++att_n;
    if (refs.position) {
      const double ep = std::hypot(s.pos(0) - refs.x, s.pos(1) - refs.y);
      sum->max_position_error_m = std::max(sum->max_position_error_m, ep);
      pos_sq += ep * ep;
      ++pos_n;
    }
  }
  void Finish(SimSummary* sum) const {
    sum->rms_attitude_error_deg = att_n ? std::sqrt(att_sq / static_cast<double>(att_n)) : 0;
    sum->rms_position_error_m = pos_n ? std::sqrt(pos_sq / static_cast<double>(pos_n)) : 0;
  }
};

bool Diverged(const VehicleState& s) {
  return !std::isfinite(s.pos.norm()) || std::abs(s.eul(0)) > 1.4 || std::abs(s.eul(1)) > 1.4 ||
         s.pos.norm() > 1e4;
}

// The log's metadata: how it was flown.
void DescribeFlight(const SimOptions& opt, const std::string& axis, Dataset* d) {
  d->set_source("simulate");
  d->metadata().Set("rate_hz", FormatDouble(opt.rate_hz));
  d->metadata().Set("gyro_mode", Name(opt.gyro_mode));
  d->metadata().Set("scenario", ScenarioName(opt.scenario));
  d->metadata().Set("plant", opt.plant == PlantKind::kGyro ? "gyro" : "full");
  d->metadata().Set("seed", std::to_string(opt.seed));
  if (!axis.empty()) d->metadata().Set("perturbed", axis);
  if (opt.scenario == Scenario::kAttitudeSweep || opt.scenario == Scenario::kPositionSweep)
    d->metadata().Set("swept_loop", !opt.sweep_loop.empty()                    ? opt.sweep_loop
                                    : opt.scenario == Scenario::kAttitudeSweep ? "roll"
                                                                               : "x");
  d->metadata().Set("wind", fmt::format("mean {} {} {} m/s, gusts {} m/s", FormatDouble(opt.wind.mean(0)),
                                        FormatDouble(opt.wind.mean(1)), FormatDouble(opt.wind.mean(2)),
                                        FormatDouble(opt.wind.gust_std)));
  d->metadata().Set(
      "note",
      fmt::format("crossid simulate {} ({} plant, gyro in {} mode)", ScenarioName(opt.scenario),
                  opt.plant == PlantKind::kGyro ? "gyro-in-the-loop" : "full 6-DOF", Name(opt.gyro_mode)));
}

}  // namespace

SimResult Simulate(const VehicleFile& vehicle, const SimOptions& opt) {
  const GyroPlantParams gp = GyroParamsFromVehicle(vehicle);
  const FullModelConstants fc = gp.body;
  const double duration = CheckedDuration(opt);
  const double dt = 1.0 / opt.rate_hz;
  // Seeds of the independent random sources, all from the one seed.
  std::mt19937_64 seeder(opt.seed);
  Wind wind(opt.wind, seeder());
  Sensors sensors(opt.sensors, seeder());
  Pilot pilot(gp, opt.gyro_mode, seeder(), opt.field_radius);
  const Eigen::Vector3d home(0, 0, -2.3);
  std::unique_ptr<GyroPlant> gyro;
  std::unique_ptr<FullPlant> full;
  if (opt.plant == PlantKind::kGyro) {
    gyro = std::make_unique<GyroPlant>(gp, opt.gyro_mode);
    gyro->Reset(home, 0);
  } else {
    full = std::make_unique<FullPlant>(fc, gp, opt.gyro_mode, opt.emulation);
    full->Reset(home, 0);
  }
  auto truth = [&]() -> const VehicleState& { return gyro ? gyro->state() : full->state(); };
  const std::string axis = SweptStick(opt);
  if (!axis.empty())
    pilot.SetSweep(axis, opt.profile ? *opt.profile : DefaultSweep(axis, opt.gyro_mode), 10.0);
  AutopilotPhase autopilot(vehicle, opt, gp, home);
  const SweptLoop swept = SweptLoopOf(opt);
  const auto n = static_cast<std::size_t>(std::floor(duration * opt.rate_hz + 1e-9)) + 1;
  ChannelTable data(n);
  // The position loop's outputs, logged in the scenarios that fly it (ctl_an ctl_ae: the PIDs', acc_n
  // acc_e: with a position sweep's injection), so that other flights' logs keep their columns.
  const bool position_log =
      opt.scenario == Scenario::kPositionHold || opt.scenario == Scenario::kPositionSweep;
  std::vector<std::vector<double>> pos_cols(position_log ? 4 : 0, std::vector<double>(n, NAN));
  LoopTiming timing;
  Scores scores;
  std::vector<double> t(n);
  SimResult res;
  GyroInputs u{gp.ua0, gp.ue0, gp.uth0, gp.ur0};
  GyroInputs stick_at = u;  // the pilot's stick at this tick
  Eigen::Vector3d w = wind.Step(0);
  for (std::size_t k = 0; k < n; ++k) {
    const double tk = static_cast<double>(k) * dt;
    t[k] = tk;
    const VehicleState& s = truth();
    const Measurement m = sensors.Sample(s, dt);
    // Who flies.
    // The pilot's hand: it decides now where the stick is to be at the next tick (the sweep at
    // its schedule's value then, the corrections from what it sees now) and moves it there
    // evenly, so the logged stick is exactly linear between samples (the time-domain fit's and
    // the frequency response's --intersample foh) and the corrections come one tick late.
    const GyroInputs manual = stick_at;
    const GyroInputs target = pilot.Command(tk + dt, m, home, dt);
    AutopilotRefs refs;
    const bool on = autopilot.On(tk);
    if (on && swept == SweptLoop::kX) refs.inject_n = SweepAt(opt, swept, tk);
    if (on && swept == SweptLoop::kY) refs.inject_e = SweepAt(opt, swept, tk);
    const GyroInputs ctl = autopilot.Command(tk, m, manual, dt, &refs);
    u = on ? ctl : manual;
    if (on && (swept == SweptLoop::kRoll || swept == SweptLoop::kPitch || swept == SweptLoop::kHeading))
      InjectSweep(opt, swept, tk, &u);
    // The motor inputs at this tick, for the inputs just decided (the PWM measurement board
    // logs what the gyro sends the ESCs now; the gyro plant's motors follow the throttle).
    const Eigen::Vector4d motors_now = full ? full->MotorsNow(u) : Eigen::Vector4d::Constant(u.uth);
    LogSample(&data, k, m, s, u, motors_now, on ? 1 : 0, ctl, refs, autopilot.active());
    if (position_log && refs.position && on) {
      pos_cols[0][k] = refs.ctl_n;
      pos_cols[1][k] = refs.ctl_e;
      pos_cols[2][k] = refs.ctl_n + refs.inject_n;
      pos_cols[3][k] = refs.ctl_e + refs.inject_e;
    }
    if (opt.tick_hook) timing.Record(opt, k, u, dt, &res.summary);
    if (on && tk >= AutopilotPhase::kEngageAt + 2.0) scores.Add(s, refs, &res.summary);
    res.summary.max_tilt_deg =
        std::max(res.summary.max_tilt_deg, std::max(std::abs(s.eul(0)), std::abs(s.eul(1))) * kDeg);
    if (Diverged(s)) {
      res.summary.diverged = true;
      t.resize(k + 1);
      data.Resize(k + 1);
      for (auto& c : pos_cols) c.resize(k + 1);
      if (opt.tick_hook) timing.Resize(k + 1);
      break;
    }
    if (k + 1 < n) {
      w = wind.Step(dt);
      // In manual mode the stick moves between samples; an autopilot's command is held.
      GyroPlant::InputSignal stick;
      if (!on) {
        stick = [tk, dt, u, target](double t) {
          return Interpolate(u, target, std::clamp((t - tk) / dt, 0.0, 1.0));
        };
      }
      // RK4 substeps of 10 ms: h times the fastest pole (the rotor lag, the gyro's rate loops)
      // stays near 0.1, where RK4's error is below 1e-6 of the state.
      if (gyro)
        gyro->Step(u, dt, w, 0.005, stick);  // the gyro plant: 5 ms, for the 34 ms cruise lag
      else
        full->Step(u, dt, w, 0.01, stick);
    }
    stick_at = target;
  }
  res.summary.duration = t.back();
  scores.Finish(&res.summary);
  Dataset& d = res.log;
  DescribeFlight(opt, axis, &d);
  d.mutable_t() = std::move(t);
  data.MoveInto(&d);
  if (position_log) {
    const char* names[4] = {"ctl_an", "ctl_ae", "acc_n", "acc_e"};
    for (int c = 0; c < 4; ++c) d.AddChannel(names[c], std::move(pos_cols[c]));
  }
  if (opt.tick_hook) timing.MoveInto(&d, &res.summary);
  return res;
}

Eigen::Matrix4d CrossMixerMatrix() {
  Eigen::Matrix4d M;
  for (int c = 0; c < 4; ++c) {
    double v[4] = {0, 0, 0, 0};
    v[c] = 1;
    M.col(c) = MixCross(v[0], v[1], v[2], v[3]);
  }
  return M;
}

}  // namespace crossid
