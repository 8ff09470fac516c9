#include "importers/importers.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>

#include "blackbox/blackbox.h"
#include "common/atomic_file.h"
#include "common/csv.h"
#include "common/error.h"
#include "common/limits.h"
#include "common/numbers.h"
#include "controller/betaflight_rate.h"
#include "controller/px4_rate.h"
#include "dataflash/dataflash.h"
#include "ulog/ulog.h"

namespace crossid {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kG = 9.80665;
// About the channels an import fills (rates, setpoints, sticks, motors, attitude, PID terms):
// the time base's size is checked for that many.
constexpr std::size_t kImportColumns = 32;

// A topic as columns on its own time base (seconds). An on-change topic (vehicle_status, ...)
// is published only when something changes: its values hold between messages.
struct Source {
  std::vector<double> t;
  std::map<std::string, std::vector<double>> fields;
  bool on_change = false;
  const std::vector<double>* Get(const std::string& f) const {
    auto it = fields.find(f);
    return it == fields.end() ? nullptr : &it->second;
  }
};

// Microseconds as text: an integer when it is one (to a nanosecond), else to a nanosecond.
std::string FormatMicroseconds(double us) {
  const double r = std::round(us);
  if (std::abs(us - r) < 1e-3) return fmt::format("{}", static_cast<long long>(r));
  return FormatDouble(std::round(us * 1000) / 1000);
}

double MedianDt(const std::vector<double>& t) {
  std::vector<double> d;
  for (std::size_t i = 1; i < t.size(); ++i) d.push_back(t[i] - t[i - 1]);
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

void QuaternionToEuler(double w, double x, double y, double z, double* phi, double* theta, double* psi) {
  *phi = std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  *theta = std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0));
  *psi = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

// How a field is carried onto the common time base.
enum class Interp {
  kLinear,  // continuous signals: linear, NaN outside the span and across gaps (> 5 periods)
  kAngle,   // an angle on the circle: linear along the shorter arc, the result in (-pi, pi]
  kHold,    // discrete values (modes, states, flags): the last value at or before the instant
};

double WrapPi(double a) {
  return a - 2 * std::numbers::pi * std::floor((a + std::numbers::pi) / (2 * std::numbers::pi));
}

// Calls f(i, j, w) for every instant tq[i] within the source's span and not inside one of its
// gaps (> 5 of its periods: a dropout): tq[i] lies between t[j] and t[j + 1], at fraction w.
template <typename F>
void ForEachBracket(const std::vector<double>& t, std::span<const double> tq, F&& f) {
  if (t.size() < 2) return;
  const double gap = 5 * MedianDt(t);
  std::size_t j = 0;
  for (std::size_t i = 0; i < tq.size(); ++i) {
    const double q = tq[i];
    if (q < t.front() || q > t.back()) continue;
    while (j + 2 < t.size() && t[j + 1] < q) ++j;
    if (t[j + 1] - t[j] > gap) continue;
    f(i, j, (q - t[j]) / (t[j + 1] - t[j]));
  }
}

std::vector<double> Resample(const std::vector<double>& t, const std::vector<double>& x,
                             std::span<const double> tq, Interp how, bool on_change = false) {
  std::vector<double> y(tq.size(), NAN);
  if (t.empty()) return y;
  if (how == Interp::kHold || on_change) {
    // Zero-order hold; an on-change topic's last value holds to the end of the log.
    std::size_t j = 0;
    for (std::size_t i = 0; i < tq.size(); ++i) {
      const double q = tq[i];
      if (q < t.front()) continue;
      if (!on_change && q > t.back()) continue;
      while (j + 1 < t.size() && t[j + 1] <= q) ++j;
      y[i] = x[j];
    }
    return y;
  }
  ForEachBracket(t, tq, [&](std::size_t i, std::size_t j, double w) {
    y[i] = how == Interp::kAngle ? WrapPi(x[j] + w * WrapPi(x[j + 1] - x[j])) : x[j] + w * (x[j + 1] - x[j]);
  });
  return y;
}

// Adds channels to `d` from source fields: out = scale * in + offset.
void Map(Dataset& d, const Source& s, const std::string& field, const std::string& channel, double scale = 1,
         double offset = 0, Interp how = Interp::kLinear) {
  const auto* v = s.Get(field);
  if (!v || d.Has(channel)) return;
  std::vector<double> y = Resample(s.t, *v, d.t(), how, s.on_change);
  for (double& x : y) x = scale * x + offset;
  d.AddChannel(channel, std::move(y));
}

// The attitude from a quaternion topic: the quaternion itself is interpolated (normalised
// linear interpolation along the shorter arc), then turned into Z-Y-X Euler angles, so a roll
// through +-180 degrees never blends +179 and -179 into 0.
void MapAttitude(Dataset& d, const Source& s, const char* prefix) {
  std::array<const std::vector<double>*, 4> q{};
  for (int k = 0; k < 4; ++k) q[static_cast<std::size_t>(k)] = s.Get(fmt::format("{}[{}]", prefix, k));
  if (!q[0] || !q[1] || !q[2] || !q[3] || d.Has("phi") || s.t.size() < 2) return;
  const Samples& tq = d.t();
  std::vector<double> ph(tq.size(), NAN), th(tq.size(), NAN), ps(tq.size(), NAN);
  ForEachBracket(s.t, tq, [&](std::size_t i, std::size_t j, double w) {
    double a[4], b[4], dot = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      a[k] = (*q[k])[j];
      b[k] = (*q[k])[j + 1];
      dot += a[k] * b[k];
    }
    const double sign = dot < 0 ? -1.0 : 1.0;  // q and -q are one attitude: take the shorter arc
    double m[4], norm = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      m[k] = (1 - w) * a[k] + w * sign * b[k];
      norm += m[k] * m[k];
    }
    norm = std::sqrt(norm);
    if (norm > 0)
      QuaternionToEuler(m[0] / norm, m[1] / norm, m[2] / norm, m[3] / norm, &ph[i], &th[i], &ps[i]);
  });
  d.AddChannel("phi", std::move(ph));
  d.AddChannel("theta", std::move(th));
  d.AddChannel("psi", std::move(ps));
}

// The common time base 0, 1/rate, ... over t1 - t0; its size is checked before it is allocated.
std::vector<double> Grid(double t0, double t1, double rate, const std::string& name) {
  if (!(t1 > t0)) {
    throw Error(name,
                fmt::format("the time base has no extent ({} distinct time stamps): nothing to resample",
                            t1 == t0 ? "one" : "no"));
  }
  std::string why;
  const std::size_t n = GridSamples(t1 - t0, rate, kImportColumns, &why);
  if (n == 0)
    throw Error(name, "cannot resample onto one time base: " + why +
                          " (cut the log, or choose a lower time-base rate)");
  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = static_cast<double>(i) / rate;
  return t;
}

// A --rate asked of an import, against the log's own rate: resampling far above it adds samples and no
// information, and it was the way to a 2 GB import inside the option's bounds (issue 34).
constexpr double kMaxUpsampling = 8;
double CheckedRate(double asked, double native, const std::string& name) {
  if (asked > 0 && native > 0 && asked > kMaxUpsampling * native)
    throw Error(name,
                fmt::format("--rate {:g} Hz is {:.0f} times the log's own rate ({:g} Hz): at most {:g} times "
                            "({:g} Hz), as resampling adds no information",
                            asked, asked / native, native, kMaxUpsampling, kMaxUpsampling * native));
  return asked;
}

// The rate of a time base from its median step; refused when the times do not advance.
double RateOf(const std::vector<double>& t, const std::string& name) {
  const double dt = MedianDt(t);
  if (!(dt > 0)) {
    throw Error(
        name,
        "its time stamps do not advance (the median step is 0): the time base needs a rate given explicitly");
  }
  return 1.0 / dt;
}

// The PX4 mapping, from topics by name (ULog or ulog2csv), timestamps in microseconds.
Dataset FromPx4(std::map<std::string, Source> topics, const std::map<std::string, double>& params,
                const std::string& name, const ImportOptions& o) {
  auto sh = [&](const char* n) -> const Source* {
    auto it = topics.find(n);
    return it == topics.end() || it->second.t.size() < (it->second.on_change ? 1u : 2u) ? nullptr
                                                                                        : &it->second;
  };
  const Source* rates = sh("vehicle_rates_setpoint");
  const Source* gyro = sh("vehicle_angular_velocity");
  if (!gyro) gyro = sh("vehicle_attitude");
  if (!gyro) gyro = sh("sensor_combined");
  if (!gyro) gyro = sh("sensor_gyro");
  if (!gyro && !rates)
    throw Error(name,
                "no body-rate topic (vehicle_attitude, sensor_combined, sensor_gyro) nor rate setpoints");
  // The common time base: the span every mapped topic shares with the gyro, at the setpoint's rate.
  const Source* base = rates ? rates : gyro;
  double t0 = base->t.front(), t1 = base->t.back();
  if (gyro) {
    t0 = std::max(t0, gyro->t.front());
    t1 = std::min(t1, gyro->t.back());
  }
  const double native = std::max(1.0, std::round(RateOf(base->t, name)));
  const double rate = o.rate_hz > 0 ? CheckedRate(o.rate_hz, native, name) : std::min(1000.0, native);
  Dataset d(name);
  d.mutable_t() = Grid(t0, t1, rate, name);
  // Shift every source to the common zero (the topics are ours: in place).
  for (auto& [k, src] : topics) {
    for (double& v : src.t) v -= t0;
  }
  if (const Source* s = sh("vehicle_angular_velocity")) {
    Map(d, *s, "xyz[0]", "p");
    Map(d, *s, "xyz[1]", "q");
    Map(d, *s, "xyz[2]", "r");
  }
  if (const Source* s = sh("vehicle_attitude")) {
    Map(d, *s, "rollspeed", "p");
    Map(d, *s, "pitchspeed", "q");
    Map(d, *s, "yawspeed", "r");
    MapAttitude(d, *s, "q");
  }
  if (const Source* s = sh("sensor_combined")) {
    Map(d, *s, "gyro_rad[0]", "p");
    Map(d, *s, "gyro_rad[1]", "q");
    Map(d, *s, "gyro_rad[2]", "r");
    Map(d, *s, "gyro_rad_s[0]", "p");
    Map(d, *s, "gyro_rad_s[1]", "q");
    Map(d, *s, "gyro_rad_s[2]", "r");
    Map(d, *s, "accelerometer_m_s2[0]", "fx");
    Map(d, *s, "accelerometer_m_s2[1]", "fy");
    Map(d, *s, "accelerometer_m_s2[2]", "fz");
  }
  if (const Source* s = sh("sensor_gyro")) {  // board frame = body frame when SENS_BOARD_ROT = 0
    Map(d, *s, "x", "p");
    Map(d, *s, "y", "q");
    Map(d, *s, "z", "r");
  }
  if (const Source* s = sh("sensor_accel")) {
    Map(d, *s, "x", "fx");
    Map(d, *s, "y", "fy");
    Map(d, *s, "z", "fz");
  }
  if (const Source* s = sh("vehicle_rates_setpoint")) {
    Map(d, *s, "roll", "sp_p");
    Map(d, *s, "pitch", "sp_q");
    Map(d, *s, "yaw", "sp_r");
    Map(d, *s, "thrust", "sp_thrust");
    Map(d, *s, "thrust_body[2]", "sp_thrust", -1.0);
  }
  if (const Source* s = sh("vehicle_attitude_setpoint")) {
    Map(d, *s, "roll_body", "ref_phi", 1, 0, Interp::kAngle);
    Map(d, *s, "pitch_body", "ref_theta", 1, 0, Interp::kAngle);
    Map(d, *s, "yaw_body", "ref_psi", 1, 0, Interp::kAngle);
  }
  if (const Source* s = sh("actuator_controls_0")) {
    for (int i = 0; i < 4; ++i)
      Map(d, *s, fmt::format("control[{}]", i),
          std::vector<std::string>{"ctl_roll", "ctl_pitch", "ctl_yaw",
                                   "ctl_thrust"}[static_cast<std::size_t>(i)]);
  }
  if (const Source* s = sh("actuator_outputs")) {
    // PWM to -1..1 with PWM_MIN / PWM_MAX; PX4's quad X order (1 front-right, 2 rear-left,
    // 3 front-left, 4 rear-right) to ours (1 front-right, 2 front-left, 3 rear-left, 4 rear-right).
    const double lo = params.count("PWM_MIN") ? params.at("PWM_MIN") : 1000.0;
    const double hi = params.count("PWM_MAX") ? params.at("PWM_MAX") : 2000.0;
    const double sc = 2.0 / (hi - lo), of = -1.0 - 2.0 * lo / (hi - lo);
    Map(d, *s, "output[0]", "m1", sc, of);
    Map(d, *s, "output[2]", "m2", sc, of);
    Map(d, *s, "output[1]", "m3", sc, of);
    Map(d, *s, "output[3]", "m4", sc, of);
  }
  if (const Source* s = sh("input_rc")) {
    auto ch = [&](const char* p, int def) {
      return params.count(p) && params.at(p) > 0 ? static_cast<int>(params.at(p)) - 1 : def;
    };
    Map(d, *s, fmt::format("values[{}]", ch("RC_MAP_ROLL", 0)), "ua", 1 / 500.0, -3.0);
    Map(d, *s, fmt::format("values[{}]", ch("RC_MAP_PITCH", 1)), "ue", 1 / 500.0, -3.0);
    Map(d, *s, fmt::format("values[{}]", ch("RC_MAP_THROTTLE", 2)), "uth", 1 / 500.0, -3.0);
    Map(d, *s, fmt::format("values[{}]", ch("RC_MAP_YAW", 3)), "ur", 1 / 500.0, -3.0);
  }
  if (const Source* s = sh("vehicle_local_position")) {
    Map(d, *s, "z", "z");
    Map(d, *s, "vz", "vd");
  }
  if (const Source* s = sh("vehicle_status")) Map(d, *s, "nav_state", "nav_state", 1, 0, Interp::kHold);
  // The log's acz (gravity removed, eq. 3.22) from the specific force and the attitude.
  if (d.Has("fz") && d.Has("phi") && d.Has("theta")) {
    std::vector<double> acz(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) {
      acz[i] = d.Get("fz")[i] + kG * std::cos(d.Get("theta")[i]) * std::cos(d.Get("phi")[i]);
    }
    d.AddChannel("acz", acz);
  }
  d.metadata().Set("rate_hz", FormatDouble(rate));
  d.metadata().Set("gyro_mode", "cruise");  // a stabilised vehicle's rate loop: the cruise-mode model
  d.metadata().Set("source_format", "px4");
  d.metadata().Set("t0_us", FormatMicroseconds(t0 * 1e6));
  d.metadata().Set("note", "imported from " + name + " (crossid import; docs/import.md)");
  // The rate and attitude controllers' parameters (the closed-loop fit's controller, controller/px4_rate.h).
  for (const auto& [k, v] : params)
    if (IsPx4ControllerParameter(k)) d.metadata().Set("px4_" + k, FormatDouble(v));
  return d;
}

// PX4 topics published on change, not periodically: their values hold between messages.
bool IsOnChangeTopic(const std::string& topic) {
  static const char* kOnChange[] = {"vehicle_status",       "vehicle_status_flags", "vehicle_land_detected",
                                    "vehicle_control_mode", "actuator_armed",       "commander_state",
                                    "home_position"};
  return std::any_of(std::begin(kOnChange), std::end(kOnChange), [&](const char* k) { return topic == k; });
}

Source SourceFromUlog(const UlogTopic& t) {
  Source s;
  const auto* ts = t.Column("timestamp");
  if (!ts) return s;
  for (double v : *ts) s.t.push_back(v * 1e-6);
  for (std::size_t c = 0; c < t.fields.size(); ++c) s.fields[t.fields[c].name] = t.columns[c];
  s.on_change = IsOnChangeTopic(t.name);
  return s;
}

Source SourceFromCsv(const CsvTable& t, const std::string& time_col, double time_scale) {
  Source s;
  const auto* ts = t.Find(time_col);
  if (!ts) return s;
  for (double v : *ts) s.t.push_back(v * time_scale);
  for (std::size_t c = 0; c < t.names.size(); ++c) {
    if (!t.text_columns.count(t.names[c])) s.fields[t.names[c]] = t.columns[c];
  }
  return s;
}

std::string Base(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}

// "<log>_<topic>_<multi>.csv" split into topic and multi id. The log's name may hold '_' and
// topic names end in one another ("vehicle_status", "vtol_vehicle_status"): with several files
// of one flight their common "<log>_" prefix is cut off exactly; a lone file falls back to the
// longest topic name PX4 has that ends the name at a '_' boundary.
struct CsvTopic {
  std::string topic;
  int multi = 0;
};

std::vector<CsvTopic> TopicsOfCsvs(const std::vector<std::string>& files) {
  std::vector<std::string> stems;
  for (const auto& f : files) {
    std::string b = Base(f);
    if (b.size() > 3 && b.substr(b.size() - 3) == ".gz") b.resize(b.size() - 3);  // ulog2csv's, compressed
    if (b.size() > 4 && b.substr(b.size() - 4) == ".csv") b.resize(b.size() - 4);
    stems.push_back(b);
  }
  std::vector<CsvTopic> out(files.size());
  std::vector<std::string> rest(files.size());
  for (std::size_t i = 0; i < stems.size(); ++i) {
    const auto u = stems[i].find_last_of('_');
    if (u != std::string::npos && u + 1 < stems[i].size() &&
        stems[i].find_first_not_of("0123456789", u + 1) == std::string::npos) {
      out[i].multi = std::atoi(stems[i].c_str() + u + 1);
      rest[i] = stems[i].substr(0, u);
    } else {
      rest[i] = stems[i];
    }
  }
  static const char* kKnown[] = {"vehicle_rates_setpoint",
                                 "vehicle_attitude_setpoint",
                                 "vehicle_attitude",
                                 "vehicle_angular_velocity",
                                 "sensor_combined",
                                 "sensor_gyro",
                                 "sensor_accel",
                                 "actuator_controls_0",
                                 "actuator_outputs",
                                 "input_rc",
                                 "vehicle_local_position",
                                 "vehicle_status",
                                 "vtol_vehicle_status",
                                 "vehicle_status_flags",
                                 "vehicle_land_detected",
                                 "vehicle_attitude_groundtruth",
                                 "vehicle_local_position_setpoint",
                                 "vehicle_local_position_groundtruth",
                                 "vehicle_angular_velocity_groundtruth",
                                 "vehicle_control_mode",
                                 "actuator_armed",
                                 "estimator_status",
                                 "cpuload",
                                 "battery_status",
                                 "rate_ctrl_status"};
  auto is_known = [&](const std::string& t) {
    return std::any_of(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return t == k; });
  };
  // The "<log>_" prefix: among the '_' boundaries inside the names' common prefix, the one
  // after which most names are topics PX4 has (the shortest on a tie).
  std::size_t common = std::string::npos;
  if (files.size() > 1) {
    std::size_t len = rest[0].size();
    for (const auto& r : rest) {
      std::size_t k = 0;
      while (k < len && k < r.size() && r[k] == rest[0][k]) ++k;
      len = k;
    }
    int best = 0;
    for (std::size_t b = 0; b < len; ++b) {
      if (rest[0][b] != '_') continue;
      int score = 0;
      for (const auto& r : rest) score += is_known(r.substr(b + 1));
      if (score > best) {
        best = score;
        common = b + 1;
      }
    }
  }
  for (std::size_t i = 0; i < rest.size(); ++i) {
    if (common != std::string::npos && common < rest[i].size()) {
      out[i].topic = rest[i].substr(common);
      continue;
    }
    std::string best;
    for (const char* k : kKnown) {
      const std::string ks(k);
      const bool ends =
          rest[i].size() >= ks.size() && rest[i].compare(rest[i].size() - ks.size(), ks.size(), ks) == 0;
      const bool at_boundary =
          rest[i].size() == ks.size() || (ends && rest[i][rest[i].size() - ks.size() - 1] == '_');
      if (ends && at_boundary && ks.size() > best.size()) best = ks;
    }
    out[i].topic = best.empty() ? rest[i] : best;
  }
  return out;
}

// blackbox_decode's headers carry units: "gyroADC[0] (deg/s)", "time (us)", "accSmooth[0] (g)".
// Each field is renamed to its bare name and scaled to what the mapping below expects (the
// decoder's raw defaults): time in us, rotation in deg/s, acceleration in counts (acc_1G 2048).
// Returns what it did, for the import note; a unit it does not know leaves the field out.
std::vector<std::string> NormaliseBetaflightUnits(CsvTable* t) {
  std::vector<std::string> notes;
  for (std::size_t c = 0; c < t->names.size(); ++c) {
    std::string& n = t->names[c];
    const auto open = n.rfind(" (");
    if (open == std::string::npos || n.back() != ')') continue;
    const std::string base = n.substr(0, open), unit = n.substr(open + 2, n.size() - open - 3);
    double scale = 1;
    bool known = true;
    const bool rotation =
        base.rfind("gyroADC", 0) == 0 || base.rfind("setpoint[", 0) == 0 || base.rfind("debug", 0) == 0;
    const bool accel = base.rfind("accSmooth", 0) == 0 || base.rfind("accADC", 0) == 0;
    if (base == "time") {
      scale = unit == "us" ? 1 : unit == "ms" ? 1e3 : unit == "s" ? 1e6 : (known = false, 1);
    } else if (rotation && base != "setpoint[3]") {
      scale = unit == "deg/s" ? 1 : unit == "rad/s" ? 180 / std::numbers::pi : (known = false, 1);
    } else if (accel) {
      scale = unit == "g"                                              ? 2048
              : (unit == "m/s/s" || unit == "m/s^2" || unit == "m/s2") ? 2048 / kG
                                                                       : (known = false, 1);
    } else {
      // Units of channels crossid does not map (V, A, mAh, cm, flags): the bare name, as it is.
    }
    if (!known) {
      notes.push_back(fmt::format("{} left out: unit {} not known", n, unit));
      n = "\x01" + n;  // no mapping will find it
      continue;
    }
    if (scale != 1) {
      for (double& v : t->columns[c]) v *= scale;
      notes.push_back(fmt::format("{} converted from {}", base, unit));
    }
    n = base;
  }
  return notes;
}

Dataset FromBetaflight(CsvTable t, const std::string& name, const ImportOptions& o) {
  std::vector<std::string> notes = NormaliseBetaflightUnits(&t);
  if (!t.Find("time") || !t.Find("gyroADC[0]")) {
    throw Error(name, "not a blackbox_decode CSV: no \"time (us)\" or gyroADC[0] column");
  }
  for (const auto& [col, example] : t.text_columns) {
    notes.push_back(
        fmt::format("{} left out: it holds names (e.g. {}); decode with --unit-flags raw for numbers", col,
                    QuoteForMessage(example)));
  }
  Source s = SourceFromCsv(t, "time", 1e-6);
  if (s.t.size() < 2) throw Error(name, fmt::format("{} data row: at least two are needed", s.t.size()));
  const double t0 = s.t.front();
  for (double& v : s.t) v -= t0;
  // Blackbox logging keeps one PID loop in N: uniform but for missing iterations; resample.
  const double native = std::max(1.0, std::round(RateOf(s.t, name)));
  const double rate = o.rate_hz > 0 ? CheckedRate(o.rate_hz, native, name) : native;
  Dataset d(name);
  d.mutable_t() = Grid(0, s.t.back(), rate, name);
  for (int i = 0; i < 3; ++i) {
    const char* rate_ch[] = {"p", "q", "r"};
    const char* sp_ch[] = {"sp_p", "sp_q", "sp_r"};
    const char* stick[] = {"ua", "ue", "ur"};
    Map(d, s, fmt::format("gyroADC[{}]", i), rate_ch[i], kDeg);  // deg/s -> rad/s
    Map(d, s, fmt::format("setpoint[{}]", i), sp_ch[i], kDeg);
    Map(d, s, fmt::format("rcCommand[{}]", i), stick[i], 1 / 500.0);  // +-500 -> +-1
    Map(d, s, fmt::format("debug[{}]", i), fmt::format("gyro_raw_{}", rate_ch[i]), kDeg);
  }
  Map(d, s, "rcCommand[3]", "uth", 1 / 500.0, -3.0);  // 1000..2000 us -> -1..1
  Map(d, s, "setpoint[3]", "sp_thrust", 1 / 1000.0);
  // accSmooth: raw counts, 2048 per g (acc_1G), z up when level: to FRD specific force.
  Map(d, s, "accSmooth[0]", "fx", kG / 2048.0);
  Map(d, s, "accSmooth[1]", "fy", kG / 2048.0);
  Map(d, s, "accSmooth[2]", "fz", -kG / 2048.0);
  // Motors: DShot motorOutput range to -1..1; Betaflight's quad X order (0 rear-right,
  // 1 front-right, 2 rear-left, 3 front-left) to ours.
  const double sc = 2.0 / (o.bf_motor_max - o.bf_motor_min),
               of = -1.0 - 2.0 * o.bf_motor_min / (o.bf_motor_max - o.bf_motor_min);
  Map(d, s, "motor[1]", "m1", sc, of);
  Map(d, s, "motor[3]", "m2", sc, of);
  Map(d, s, "motor[2]", "m3", sc, of);
  Map(d, s, "motor[0]", "m4", sc, of);
  for (const char* term : {"axisP", "axisI", "axisD", "axisF"}) {
    for (int i = 0; i < 3; ++i) Map(d, s, fmt::format("{}[{}]", term, i), fmt::format("{}_{}", term, i));
  }
  // The rate controllers' outputs to the mixer, as the ArduPilot and PX4 imports have them: the PID
  // sum over PID_MIXER_SCALING (1000; mixer.c), before the pidsum limit. A term the log leaves out
  // (yaw's D with D8 = 0) is zero.
  const char* ctl[] = {"ctl_roll", "ctl_pitch", "ctl_yaw"};
  for (int i = 0; i < 3; ++i) {
    if (!d.Has(fmt::format("axisP_{}", i))) continue;
    std::vector<double> sum(d.size(), 0.0);
    for (const char* term : {"axisP", "axisI", "axisD", "axisF"}) {
      const std::string n = fmt::format("{}_{}", term, i);
      if (!d.Has(n)) continue;
      const Samples& v = d.Get(n);
      for (std::size_t k = 0; k < sum.size(); ++k) sum[k] += v[k] / 1000.0;
    }
    d.AddChannel(ctl[i], std::move(sum));
  }
  d.metadata().Set("rate_hz", FormatDouble(rate));
  d.metadata().Set("gyro_mode", "cruise");
  d.metadata().Set("source_format", "betaflight");
  d.metadata().Set("t0_us", FormatMicroseconds(t0 * 1e6));
  d.metadata().Set("note", "imported from " + name + " (crossid import; docs/import.md)");
  if (!notes.empty()) {
    std::string all;
    for (const auto& n : notes) all += (all.empty() ? "" : "; ") + n;
    d.metadata().Set("import_note", all);
  }
  return d;
}

// Keeps the span where the rates (and rate setpoints) are all known, re-zeroes the time (t0_us
// moves with it: it stays the source time of t = 0), and drops channels with no value at all
// (a topic logged only in another flight mode).
// ---- Betaflight blackbox ----------------------------------------------------------------------

// A decoded blackbox log through the blackbox_decode CSV mapping (FromBetaflight): its fields by
// name in the decoder's raw units, the motor range and acc_1G from the log's own header.
Dataset FromBlackbox(const std::string& path, const ImportOptions& o) {
  const std::string bytes = ReadWholeFile(path);
  const std::vector<std::size_t> logs = FindBlackboxLogs(bytes);
  if (logs.size() > 1 && o.log == 0) {
    throw Error(path, fmt::format("holds {} logs: give --log N (1 to {}; crossid info lists them)",
                                  logs.size(), logs.size()));
  }
  const BlackboxLog log = DecodeBlackbox(bytes, o.log == 0 ? 1 : o.log, path);
  if (log.rows() < 2)
    throw Error(path, fmt::format("log {}: {} main frames: at least two are needed", log.index, log.rows()));
  CsvTable t;
  std::vector<std::string> notes = log.warnings;
  double acc = 2048;
  if (const std::string* a = log.Header("acc_1G")) {
    const auto v = ParseDouble(*a);
    if (v && *v > 0) acc = *v;
  }
  if (const std::string* g = log.Header("gyro_scale"); g && *g != "0x3f800000") {
    notes.push_back(fmt::format("gyro_scale {} is not 1.0: gyroADC taken as deg/s all the same", *g));
  }
  for (std::size_t j = 0; j < log.i.size(); ++j) {
    t.names.push_back(log.i.names[j]);
    std::vector<double> c(log.rows());
    const bool accel = log.i.names[j].rfind("accSmooth", 0) == 0;
    for (std::size_t r = 0; r < log.rows(); ++r) {
      c[r] = static_cast<double>(log.Value(r, j));
      if (accel) c[r] *= 2048 / acc;  // the mapping's counts are 2048 per g
    }
    t.columns.push_back(std::move(c));
  }
  ImportOptions bo = o;
  if (const std::string* m = log.Header("motorOutput")) {
    const auto comma = m->find(',');
    const auto lo = ParseDouble(m->substr(0, comma));
    const auto hi = comma == std::string::npos ? std::nullopt : ParseDouble(m->substr(comma + 1));
    if (lo && hi && *hi > *lo) {
      bo.bf_motor_min = *lo;
      bo.bf_motor_max = *hi;
    }
  }
  Dataset d = FromBetaflight(std::move(t), path, bo);
  d.metadata().Set("source_format", "betaflight-blackbox");
  d.metadata().Set("blackbox_log", fmt::format("{}", log.index));
  d.metadata().Set("firmware", log.Firmware());
  // The rate PID's settings (controller/betaflight_rate.h), for the closed-loop fit through it.
  for (const std::string& name : BetaflightRateHeaderNames())
    if (const std::string* v = log.Header(name)) d.metadata().Set("bf_" + name, *v);
  std::string warn;
  if (const std::string* w = d.metadata().Find("import_warning")) warn = *w;
  for (const auto& n : notes) warn += (warn.empty() ? "" : "; ") + n;
  if (!warn.empty()) d.metadata().Set("import_warning", warn);
  return d;
}

// ---- ArduPilot DataFlash -----------------------------------------------------------------------

// A column's factor to SI from its FMTU unit (DFReader's names), or from the unit ArduPilot's
// LogStructure.h gives the field when the log has no FMTU (old firmware): deg -> rad, cm -> m.
// NaN for a unit that is not the quantity expected.
double SiFactor(const DataflashType& t, int col, const char* fallback) {
  const std::string unit =
      col < static_cast<int>(t.units.size()) && !t.units[static_cast<std::size_t>(col)].empty()
          ? t.units[static_cast<std::size_t>(col)]
          : std::string(fallback);
  if (unit == "deg" || unit == "degheading" || unit == "deg/s") return kDeg;
  if (unit == "rad" || unit == "rad/s" || unit == "m/s/s" || unit == "-" || unit == "us" || unit == "Hz" ||
      unit == "s")
    return 1;
  if (unit == "cdeg" || unit == "cdeg/s") return kDeg / 100;  // (DFReader already divides c / e by 100)
  if (unit == "cm/s/s") return 0.01;
  return NAN;
}

// The message type's rows as a Source (time in s of the log, TimeUS or TimeMS), its fields by
// column name in DFReader's values; rows of other instances dropped (a column "I" or "C").
Source SourceOf(const DataflashLog& log, const DataflashType& t, int instance = 0) {
  Source s;
  int tc = t.Column("TimeUS");
  double tscale = 1e-6;
  if (tc < 0) {
    tc = t.Column("TimeMS");
    tscale = 1e-3;
  }
  if (tc < 0 || !t.decodable) return s;
  const int ic = t.Column("I");
  std::vector<std::size_t> rows;
  rows.reserve(t.count);
  double last = -std::numeric_limits<double>::infinity();
  for (std::size_t r = 0; r < t.count; ++r) {
    if (ic >= 0 && log.Value(t, r, ic) != instance) continue;
    const double tt = log.Value(t, r, tc) * tscale;
    if (!(tt > last)) continue;  // a repeated or backwards stamp: not a new sample
    last = tt;
    rows.push_back(r);
    s.t.push_back(tt);
  }
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    if (static_cast<int>(c) == tc || t.format[c] == 'n' || t.format[c] == 'N' || t.format[c] == 'Z') continue;
    std::vector<double> v(rows.size());
    for (std::size_t k = 0; k < rows.size(); ++k) v[k] = log.Value(t, rows[k], static_cast<int>(c));
    s.fields[t.columns[c]] = std::move(v);
  }
  return s;
}

// Adds a DataFlash field in SI (its FMTU unit, else `fallback`); a field of an unexpected unit is
// left out and said in `notes`.
void MapSi(Dataset& d, const DataflashType& t, const Source& s, const char* field, const std::string& channel,
           const char* fallback, std::vector<std::string>* notes, Interp how = Interp::kLinear) {
  const int c = t.Column(field);
  if (c < 0 || !s.Get(field) || d.Has(channel)) return;
  const double k = SiFactor(t, c, fallback);
  if (!std::isfinite(k)) {
    notes->push_back(fmt::format("{}.{} left out: unit {} not known", t.name, field,
                                 t.units[static_cast<std::size_t>(c)]));
    return;
  }
  if (how != Interp::kAngle) {
    Map(d, s, field, channel, k, 0, how);
    return;
  }
  // An angle is interpolated on the circle in radians: scaled before, not after.
  Source rad;
  rad.t = s.t;
  rad.on_change = s.on_change;
  std::vector<double>& v = rad.fields[field] = *s.Get(field);
  for (double& x : v) x *= k;
  Map(d, rad, field, channel, 1, 0, how);
}

// The DataFlash fields crossid import maps (docs/import.md), in order: a channel already filled is
// not filled again (RATE's rates before IMU's gyro).
struct DataflashField {
  const char *type, *field, *channel, *unit;  // unit: the field's when the log has no FMTU
  Interp how;
};
constexpr DataflashField kDataflashFields[] = {
    {"RATE", "R", "p", "deg/s", Interp::kLinear},
    {"RATE", "P", "q", "deg/s", Interp::kLinear},
    {"RATE", "Y", "r", "deg/s", Interp::kLinear},
    {"RATE", "RDes", "sp_p", "deg/s", Interp::kLinear},
    {"RATE", "PDes", "sp_q", "deg/s", Interp::kLinear},
    {"RATE", "YDes", "sp_r", "deg/s", Interp::kLinear},
    {"RATE", "ROut", "ctl_roll", "-", Interp::kLinear},
    {"RATE", "POut", "ctl_pitch", "-", Interp::kLinear},
    {"RATE", "YOut", "ctl_yaw", "-", Interp::kLinear},
    {"RATE", "AOut", "ctl_thrust", "-", Interp::kLinear},
    {"IMU", "GyrX", "p", "rad/s", Interp::kLinear},
    {"IMU", "GyrY", "q", "rad/s", Interp::kLinear},
    {"IMU", "GyrZ", "r", "rad/s", Interp::kLinear},
    {"IMU", "AccX", "fx", "m/s/s", Interp::kLinear},
    {"IMU", "AccY", "fy", "m/s/s", Interp::kLinear},
    {"IMU", "AccZ", "fz", "m/s/s", Interp::kLinear},
    {"ATT", "Roll", "phi", "deg", Interp::kAngle},
    {"ATT", "Pitch", "theta", "deg", Interp::kAngle},
    {"ATT", "Yaw", "psi", "deg", Interp::kAngle},
    {"ATT", "DesRoll", "ref_phi", "deg", Interp::kAngle},
    {"ATT", "DesPitch", "ref_theta", "deg", Interp::kAngle},
    {"ATT", "DesYaw", "ref_psi", "deg", Interp::kAngle},
    {"SIDD", "Gx", "sid_p", "deg/s", Interp::kLinear},
    {"SIDD", "Gy", "sid_q", "deg/s", Interp::kLinear},
    {"SIDD", "Gz", "sid_r", "deg/s", Interp::kLinear},
    {"SIDD", "Ax", "sid_ax", "m/s/s", Interp::kLinear},
    {"SIDD", "Ay", "sid_ay", "m/s/s", Interp::kLinear},
    {"SIDD", "Az", "sid_az", "m/s/s", Interp::kLinear},
    {"SIDD", "Targ", "sid_targ", "-", Interp::kLinear},
    {"SIDD", "F", "sid_f", "Hz", Interp::kLinear},
};

double Param(const std::map<std::string, double>& p, const char* name, double def) {
  const auto it = p.find(name);
  return it == p.end() ? def : it->second;
}

const char* SidAxisName(int axis) {
  static const char* const kNames[] = {"none",
                                       "input roll angle",
                                       "input pitch angle",
                                       "input yaw angle",
                                       "recovery roll angle",
                                       "recovery pitch angle",
                                       "recovery yaw angle",
                                       "rate roll",
                                       "rate pitch",
                                       "rate yaw",
                                       "mixer roll",
                                       "mixer pitch",
                                       "mixer yaw",
                                       "mixer thrust",
                                       "measured lateral position",
                                       "measured longitudinal position",
                                       "measured lateral velocity",
                                       "measured longitudinal velocity",
                                       "input lateral velocity",
                                       "input longitudinal velocity"};
  return axis >= 0 && axis < static_cast<int>(std::size(kNames)) ? kNames[axis] : "unknown axis";
}

// The natural model of a sweep on SID_AXIS `axis` (docs/import.md): the chirp enters at the input
// and the gyro (SIDD, unfiltered) or the attitude answers.
void NaturalModel(int axis, std::string* in, std::string* out) {
  static const char* const kRate[] = {"sid_p", "sid_q", "sid_r"};
  static const char* const kAngle[] = {"phi", "theta", "psi"};
  static const char* const kRef[] = {"ref_phi", "ref_theta", "ref_psi"};
  static const char* const kSp[] = {"sp_p", "sp_q", "sp_r"};
  static const char* const kCtl[] = {"ctl_roll", "ctl_pitch", "ctl_yaw"};
  if (axis >= 1 && axis <= 6) {
    *in = kRef[(axis - 1) % 3];
    *out = kAngle[(axis - 1) % 3];
  } else if (axis >= 7 && axis <= 9) {
    *in = kSp[axis - 7];
    *out = kRate[axis - 7];
  } else if (axis >= 10 && axis <= 12) {
    *in = kCtl[axis - 10];
    *out = kRate[axis - 10];
  } else if (axis == 13) {
    *in = "ctl_thrust";
    *out = "sid_az";
  } else {
    *in = "sid_targ";
    out->clear();
  }
}

// The sweeps: each SIDS opens one, holding the SIDD rows up to the next SIDS (or a restart of
// SIDD's own clock); the chirp is where the target is not zero (SIDD goes on, target 0, until the
// pilot leaves the mode).
std::vector<SystemIdSweep> Sweeps(const DataflashLog& log) {
  std::vector<SystemIdSweep> out;
  const DataflashType* sidd = log.Find("SIDD");
  if (!sidd || sidd->count == 0 || !sidd->decodable) return out;
  const Source dd = SourceOf(log, *sidd);
  const auto* targ = dd.Get("Targ");
  const auto* clock = dd.Get("Time");
  if (!targ || dd.t.size() < 2) return out;
  std::vector<std::pair<double, std::vector<double>>> declared;  // SIDS time, its fields
  if (const DataflashType* sids = log.Find("SIDS"); sids && sids->decodable) {
    const Source ss = SourceOf(log, *sids);
    for (std::size_t r = 0; r < ss.t.size(); ++r) {
      std::vector<double> f;
      for (const char* c : {"Ax", "Mag", "FSt", "FSp", "TFin", "TC", "TR", "TFout"}) {
        const auto* v = ss.Get(c);
        f.push_back(v ? (*v)[r] : NAN);
      }
      declared.emplace_back(ss.t[r], std::move(f));
    }
  }
  // Runs of SIDD rows: split at a SIDS, a restart of SIDD's clock, or a gap of a second.
  std::vector<std::pair<std::size_t, std::size_t>> runs;
  std::size_t start = 0, next_sids = 0;
  while (next_sids < declared.size() && declared[next_sids].first <= dd.t[0]) ++next_sids;
  for (std::size_t k = 1; k <= dd.t.size(); ++k) {
    bool split = k == dd.t.size() || dd.t[k] - dd.t[k - 1] > 1.0 || (clock && (*clock)[k] < (*clock)[k - 1]);
    if (!split && next_sids < declared.size() && declared[next_sids].first <= dd.t[k]) split = true;
    if (!split) continue;
    runs.emplace_back(start, k);
    while (next_sids < declared.size() && k < dd.t.size() && declared[next_sids].first <= dd.t[k])
      ++next_sids;
    start = k;
  }
  const double median = MedianDt(dd.t);
  for (const auto& [a, b] : runs) {
    std::size_t first = b, last = a;
    for (std::size_t k = a; k < b; ++k) {
      if ((*targ)[k] != 0 && std::isfinite((*targ)[k])) {
        first = std::min(first, k);
        last = k;
      }
    }
    if (first >= b) continue;  // no chirp in this run
    SystemIdSweep w;
    w.index = static_cast<int>(out.size()) + 1;
    // The SIDS at or before the run's start (within a second) declares it.
    const std::vector<double>* decl = nullptr;
    for (const auto& [t, f] : declared) {
      if (t <= dd.t[a] + 1e-6 && t >= dd.t[a] - 1.0) {
        w.declared_s = t;
        decl = &f;
      }
    }
    if (decl) {
      w.axis = static_cast<int>((*decl)[0]);
      w.magnitude = (*decl)[1];
      w.f_start_hz = (*decl)[2];
      w.f_stop_hz = (*decl)[3];
      w.fade_in_s = (*decl)[4];
      w.const_freq_s = (*decl)[5];
      w.record_s = (*decl)[6];
      w.fade_out_s = (*decl)[7];
    } else {
      w.declared_s = dd.t[a];
      const std::map<std::string, double> params(log.parameters.begin(), log.parameters.end());
      w.axis = static_cast<int>(Param(params, "SID_AXIS", 0));
      if (const auto* f = dd.Get("F")) {
        w.f_start_hz = (*f)[first];
        w.f_stop_hz = (*f)[last];
      }
    }
    w.axis_name = SidAxisName(w.axis);
    w.t0 = dd.t[first];
    w.t1 = dd.t[last];
    w.left_s = dd.t[b - 1];
    w.rows = last - first + 1;
    w.rate_hz = median > 0 ? 1.0 / median : 0;
    NaturalModel(w.axis, &w.input, &w.output);
    out.push_back(std::move(w));
  }
  return out;
}

namespace {

// RCOU onto m1..m4 for a quad X (FRAME_CLASS 1, FRAME_TYPE 1), through SERVOn_FUNCTION and the
// motors' PWM range; a note saying why not for any other frame.
void MapMotors(Dataset& d, const Source* s, const std::map<std::string, double>& params,
               std::vector<std::string>* out_notes) {
  std::vector<std::string>& notes = *out_notes;
  // ArduPilot's quad X motors: 1 front-right, 2 rear-left, 3 front-left, 4 rear-right (as PX4),
  // on the outputs whose SERVOn_FUNCTION is 33 + motor - 1 (default: output n is motor n); ours
  // 1 front-right, 2 front-left, 3 rear-left, 4 rear-right.
  const double fclass = Param(params, "FRAME_CLASS", NAN), ftype = Param(params, "FRAME_TYPE", NAN);
  if (fclass == 1 && ftype == 1) {
    std::array<int, 4> out_of_motor{1, 2, 3, 4};
    for (int n = 1; n <= 16; ++n) {
      const double f = Param(params, fmt::format("SERVO{}_FUNCTION", n).c_str(), 0);
      if (f >= 33 && f <= 36) out_of_motor[static_cast<std::size_t>(f - 33)] = n;
    }
    double lo = Param(params, "MOT_PWM_MIN", 0), hi = Param(params, "MOT_PWM_MAX", 0);
    if (!(hi > lo)) {
      lo = Param(params, "RC3_MIN", 1000);
      hi = Param(params, "RC3_MAX", 2000);
    }
    if (!(hi > lo)) lo = 1000, hi = 2000;
    const double sc = 2.0 / (hi - lo), of = -1.0 - 2.0 * lo / (hi - lo);
    const std::array<int, 4> ours{1, 3, 2, 4};  // our m1..m4 are ArduPilot's motors 1, 3, 2, 4
    for (int m = 0; m < 4; ++m) {
      const int ap = ours[static_cast<std::size_t>(m)];
      Map(d, *s, fmt::format("C{}", out_of_motor[static_cast<std::size_t>(ap - 1)]),
          fmt::format("m{}", m + 1), sc, of);
    }
  } else {
    notes.push_back(
        std::isnan(fclass) || std::isnan(ftype)
            ? std::string("RCOU not mapped to motors: no FRAME_CLASS / FRAME_TYPE parameter (not "
                          "an ArduCopter 3.5+ log)")
            : fmt::format("RCOU not mapped to motors: FRAME_CLASS {} FRAME_TYPE {} is not a quad X", fclass,
                          ftype));
  }
}

// RCIN onto the sticks through RCMAP_* (1000-2000 us to -1..1).
void MapSticks(Dataset& d, const Source* s, const std::map<std::string, double>& params) {
  const auto ch = [&](const char* p, int def) {
    const double v = Param(params, p, def);
    return v >= 1 && v <= 16 ? static_cast<int>(v) : def;
  };
  Map(d, *s, fmt::format("C{}", ch("RCMAP_ROLL", 1)), "ua", 1 / 500.0, -3.0);
  Map(d, *s, fmt::format("C{}", ch("RCMAP_PITCH", 2)), "ue", 1 / 500.0, -3.0);
  Map(d, *s, fmt::format("C{}", ch("RCMAP_THROTTLE", 3)), "uth", 1 / 500.0, -3.0);
  Map(d, *s, fmt::format("C{}", ch("RCMAP_YAW", 4)), "ur", 1 / 500.0, -3.0);
}

// The import's metadata: rate, format, start, the sweep it cut, the frame's parameters, warnings.
void DescribeDataflashImport(const DataflashLog& log, double rate_hz, double t0,
                             const std::optional<SystemIdSweep>& sweep, const std::vector<std::string>& notes,
                             Dataset& d) {
  const std::string& name = log.path;
  d.metadata().Set("rate_hz", FormatDouble(rate_hz));
  d.metadata().Set("gyro_mode", "cruise");
  d.metadata().Set("source_format", "ardupilot-dataflash");
  d.metadata().Set("t0_us", FormatMicroseconds(t0 * 1e6));
  if (sweep) {
    const SystemIdSweep& w = *sweep;
    d.metadata().Set(
        "systemid", fmt::format("sweep {}: SID_AXIS {} ({}), {:g} to {:g} Hz, magnitude {:g}; natural "
                                "model {} -> {}",
                                w.index, w.axis, w.axis_name, w.f_start_hz, w.f_stop_hz, w.magnitude, w.input,
                                w.output.empty() ? "?" : w.output));
    // The band the sweep excites (excitation/chirp.h ExcitationBand): the frequency-domain fit's.
    d.metadata().Set("sid_f_start_hz", FormatDouble(w.f_start_hz));
    d.metadata().Set("sid_f_stop_hz", FormatDouble(w.f_stop_hz));
  }
  // The frame, the loop's rate, and the rate and attitude controllers' parameters (the closed-loop
  // fit's controller, controller/ardupilot_rate.h); the last value of a name, as the firmware's.
  for (const auto& [k, v] : log.parameters) {
    if (k == "FRAME_CLASS" || k == "FRAME_TYPE" || k == "SCHED_LOOP_RATE" || k == "INS_GYRO_FILTER" ||
        k.rfind("ATC_RAT_", 0) == 0 || k.rfind("ATC_ANG_", 0) == 0)
      d.metadata().Set("ap_" + k, FormatDouble(v));
  }
  // What the data need to be fitted as they were made (issue 31): ArduPilot holds each loop's mixer
  // command for the whole loop (a zero-order hold, not a line between samples) and logs the gyro sample
  // that answers it one loop later than its stamp; `identify` takes both from here unless told otherwise
  // (without them a SystemID sweep's delay came out 15 % off, printed as +- 0.8 %).
  double loop_hz = sweep && sweep->rate_hz > 0 ? sweep->rate_hz : 0;
  for (const auto& [k, v] : log.parameters) {  // the last value of the name, as the firmware's
    if (k == "SCHED_LOOP_RATE" && !(sweep && sweep->rate_hz > 0)) loop_hz = v;
  }
  if (!(loop_hz > 0)) loop_hz = rate_hz;
  d.metadata().Set("intersample", "zoh");
  d.metadata().Set("output_shift_s", fmt::format("{:.6g}", 1 / loop_hz));
  std::string warn;
  for (const auto& w : log.warnings) warn += (warn.empty() ? "" : "; ") + w;
  for (const auto& n : notes) warn += (warn.empty() ? "" : "; ") + n;
  if (!warn.empty()) d.metadata().Set("import_warning", warn);
  d.metadata().Set("note", "imported from " + name + " (crossid import; docs/import.md)");
}

}  // namespace

// The ArduPilot mapping (docs/import.md): RATE, ATT, IMU (instance 0), RCOU (the frame's motor
// order to ours), RCIN (RCMAP_*), MODE, SIDD onto one time base at RATE's rate (or, for a sweep,
// SIDD's over its chirp).
Dataset FromDataflash(const DataflashLog& log, const ImportOptions& o) {
  const std::string& name = log.path;
  const std::map<std::string, double> params(log.parameters.begin(), log.parameters.end());
  std::map<std::string, std::pair<const DataflashType*, Source>> src;
  for (const char* n : {"RATE", "ATT", "IMU", "RCOU", "RCIN", "MODE", "SIDD"}) {
    const DataflashType* t = log.Find(n);
    if (!t || t->count == 0) continue;
    Source s = SourceOf(log, *t);
    if (s.t.size() >= (std::string(n) == "MODE" ? 1u : 2u)) src[n] = {t, std::move(s)};
  }
  if (auto it = src.find("MODE"); it != src.end())
    it->second.second.on_change = true;  // held between changes
  const auto get = [&](const char* n) -> std::pair<const DataflashType*, const Source*> {
    const auto it = src.find(n);
    return it == src.end()
               ? std::pair<const DataflashType*, const Source*>{nullptr, nullptr}
               : std::pair<const DataflashType*, const Source*>{it->second.first, &it->second.second};
  };
  const auto [rate_t, rate] = get("RATE");
  const auto [imu_t, imu] = get("IMU");
  const auto [att_t, att] = get("ATT");
  const Source* base = rate ? rate : imu ? imu : att;
  if (!base) {
    throw Error(name,
                "no RATE, IMU or ATT messages with time stamps: nothing to import (crossid dataflash "
                "lists what the log holds)");
  }
  double t0 = base->t.front(), t1 = base->t.back(), hz = 0;
  std::optional<SystemIdSweep> sweep;  // the one --systemid cuts (found once)
  if (o.systemid != 0) {
    const std::vector<SystemIdSweep> sw = Sweeps(log);
    if (sw.empty()) throw Error(name, "no SystemID sweep (SIDD rows with a non-zero target) in the log");
    if (o.systemid < 1 || o.systemid > static_cast<int>(sw.size())) {
      throw Error(name,
                  fmt::format("--systemid {}: the log has {} sweep{} (crossid segment --systemid lists them)",
                              o.systemid, sw.size(), sw.size() == 1 ? "" : "s"));
    }
    sweep = sw[static_cast<std::size_t>(o.systemid - 1)];
    t0 = sweep->t0;
    t1 = sweep->t1;
    hz = std::round(sweep->rate_hz);
  } else if (rate && imu) {
    t0 = std::max(t0, imu->t.front());
    t1 = std::min(t1, imu->t.back());
    if (!(t1 > t0)) t0 = base->t.front(), t1 = base->t.back();
  }
  const double native = hz > 0 ? hz : std::max(1.0, std::round(RateOf(base->t, name)));
  const double rate_hz = o.rate_hz > 0 ? CheckedRate(o.rate_hz, native, name)
                         : hz > 0      ? hz
                                       : std::min(2000.0, native);
  Dataset d(name);
  d.mutable_t() = Grid(0, t1 - t0, rate_hz, name);
  for (auto& [k, v] : src)
    for (double& t : v.second.t) t -= t0;
  std::vector<std::string> notes;
  for (const DataflashField& f : kDataflashFields) {
    if (const auto [t, src] = get(f.type); src) MapSi(d, *t, *src, f.field, f.channel, f.unit, &notes, f.how);
  }
  if (att) {
    // psi in (-pi, pi] like every import (ATT.Yaw is a 0..360 heading)
    if (d.Has("psi")) {
      std::vector<double> v = d.Get("psi").ToVector();
      for (double& x : v) x = WrapPi(x);
      d.SetChannel("psi", v);
    }
  }
  if (const auto [t, s] = get("RCOU"); s) {
    MapMotors(d, s, params, &notes);
    (void)t;
  }
  if (const auto [t, s] = get("RCIN"); s) {
    MapSticks(d, s, params);
    (void)t;
  }
  if (const auto [t, s] = get("MODE"); s) {
    Map(d, *s, s->Get("ModeNum") ? "ModeNum" : "Mode", "ap_mode", 1, 0, Interp::kHold);
    (void)t;
  }
  if (d.Has("fz") && d.Has("phi") && d.Has("theta")) {
    std::vector<double> acz(d.size());
    for (std::size_t i = 0; i < d.size(); ++i)
      acz[i] = d.Get("fz")[i] + kG * std::cos(d.Get("theta")[i]) * std::cos(d.Get("phi")[i]);
    d.AddChannel("acz", acz);
  }
  DescribeDataflashImport(log, rate_hz, t0, sweep, notes, d);
  return d;
}

Dataset Tidy(Dataset d) {
  // A +-inf sample (a ulog2csv `inf`, a float's overflow in a DataFlash or blackbox field) is no
  // measurement: written as nan, the log format's missing value, and counted (crossid's reader refuses
  // an infinity, so the log written would not be read back).
  std::string nonfinite;
  for (Channel& c : d.mutable_channels()) {
    std::size_t n = 0;
    for (double& v : c.values.Mutable())
      if (std::isinf(v)) v = std::numeric_limits<double>::quiet_NaN(), ++n;
    if (n > 0)
      nonfinite +=
          fmt::format("{}{} ({} +-inf sample{})", nonfinite.empty() ? "" : ", ", c.name, n, n > 1 ? "s" : "");
  }
  if (!nonfinite.empty()) d.metadata().Set("import_nonfinite", nonfinite + ": written as nan (missing)");
  std::vector<std::string> core;
  for (const char* c : {"p", "q", "r", "sp_p", "sp_q", "sp_r"}) {
    if (d.Has(c)) core.push_back(c);
  }
  std::size_t first = d.size(), last = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    bool ok = true;
    for (const auto& c : core) ok = ok && std::isfinite(d.Get(c)[i]);
    if (ok) {
      first = std::min(first, i);
      last = i;
    }
  }
  if (first >= d.size()) throw Error(d.source(), "no instant holds every body rate and rate setpoint");
  // A channel that starts or ends just inside the record (its source's first or last sample falls
  // within 0.2 s, or two rows, of the grid's ends) bounds the record: no row at the record's ends
  // holds it as NaN. One that begins or ends well inside (SystemID's channels of a sweep within a
  // longer flight, a GPS that comes up late) keeps its NaN stretch.
  const double span = d.t()[last] - d.t()[first];
  const auto slack = static_cast<std::size_t>(
      std::max(2.0, span > 0 ? 0.2 * static_cast<double>(last - first) / span : 0.0));
  for (const Channel& c : d.channels()) {
    std::size_t a = first, b = last;
    while (a <= last && !std::isfinite(c.values[a])) ++a;
    if (a > last) continue;  // no data at all: dropped below
    while (!std::isfinite(c.values[b])) --b;
    if (a - first <= slack) first = a;
    if (last - b <= slack) last = b;
  }
  Dataset out = d.SliceIndex(first, last + 1);
  const double t0 = out.t().front();
  for (double& t : out.mutable_t()) t -= t0;
  if (const std::string* us = out.metadata().Find("t0_us")) {
    const double base = ParseDouble(*us).value_or(0);
    out.metadata().Set("t0_us", FormatMicroseconds(base + t0 * 1e6));
  }
  std::vector<Channel> keep;
  for (auto& c : out.mutable_channels()) {
    if (std::any_of(c.values.begin(), c.values.end(), [](double v) { return std::isfinite(v); }))
      keep.push_back(std::move(c));
  }
  out.mutable_channels() = std::move(keep);
  return out;
}

// The multi-instance a topic is read from: 0 unless --instance TOPIC:N says otherwise.
int InstanceOf(const ImportOptions& o, const std::string& topic) {
  auto it = o.instances.find(topic);
  return it == o.instances.end() ? 0 : it->second;
}

}  // namespace

bool IsForeignLog(const std::string& path) {
  if (LooksLikeUlog(path)) return true;
  const auto b = Base(path);
  return (b.size() > 4 && b.substr(b.size() - 4) == ".csv") ||
         (b.size() > 7 && b.substr(b.size() - 7) == ".csv.gz");
}

namespace {
Dataset ImportCsvs(const std::vector<std::string>& files, std::map<std::string, double> params,
                   const ImportOptions& o);

// pyulog's `ulog_params -o octave` file: "# name NAME", "# type: scalar", the value, a blank line.
// Its first bytes only: the first line of a big file of another kind may be all of it.
bool IsOctaveParameters(const std::string& path) { return ReadFileHead(path, 7) == "# name "; }

void ReadOctaveParameters(const std::string& path, std::map<std::string, double>* params) {
  std::istringstream in(ReadWholeFile(path, kMaxSmallFileBytes));  // a parameter list: small
  std::string line, name;
  std::size_t number = 0, name_line = 0;
  bool scalar = false;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("# name ", 0) == 0) {
      name = line.substr(7);
      name_line = number;
      scalar = false;
    } else if (line == "# type: scalar") {
      scalar = true;
    } else if (!line.empty() && line[0] != '#' && !name.empty()) {
      if (!scalar) throw Error(path, number, fmt::format("{} (line {}) is not a scalar", name, name_line));
      char* end = nullptr;
      const double v = std::strtod(line.c_str(), &end);
      if (end == line.c_str() || *end != '\0')
        throw Error(path, number, fmt::format("{}'s value {} is not a number", name, QuoteForMessage(line)));
      (*params)[name] = v;
      name.clear();
    }
  }
  if (params->empty()) throw Error(path, "holds no parameter (pyulog's ulog_params -o octave output)");
}
}  // namespace

namespace {
Dataset ImportFlightOf(const std::vector<std::string>& files, const ImportOptions& o) {
  if (files.empty()) throw Error("give at least one file to import");
  const std::string& first = files.front();
  const bool blackbox = LooksLikeBlackboxFile(first);
  if (o.log != 0 && !blackbox)
    throw Error(first, "--log picks a log of a Betaflight blackbox file (.bbl, .BFL); this is not one");
  if (blackbox) {
    if (files.size() > 1) throw Error(files[1], "give one blackbox file (--log N picks one of its logs)");
    if (o.systemid)
      throw Error(first, "--systemid reads an ArduPilot DataFlash log (.bin); this is a blackbox log");
    return Tidy(FromBlackbox(first, o));
  }
  if (LooksLikeDataflash(first)) {
    if (files.size() > 1) throw Error(files[1], "give one DataFlash log (its messages are all inside it)");
    // Only the types the mapping reads are held (a long log's GPS, EKF and BARO are counted only).
    const DataflashLog log =
        ReadDataflash(first, {{"RATE", "ATT", "IMU", "RCOU", "RCIN", "MODE", "SIDD", "SIDS"}});
    Dataset d = FromDataflash(log, o);
    return o.systemid ? d : Tidy(std::move(d));
  }
  if (o.systemid) throw Error(first, "--systemid reads an ArduPilot DataFlash log (.bin); this is not one");
  if (LooksLikeUlog(first)) {
    if (files.size() > 1) throw Error(files[1], "give one ULog file (its topics are all inside it)");
    const UlogFile u = ReadUlog(first);
    std::map<std::string, Source> topics;
    for (const auto& t : u.topics) {
      if (t.multi_id == InstanceOf(o, t.name) && t.Rows() > 0) topics[t.name] = SourceFromUlog(t);
    }
    for (const auto& [topic, n] : o.instances) {
      if (!topics.count(topic))
        throw Error(first, fmt::format("no instance {} of topic {} with data", n, topic));
    }
    Dataset d = Tidy(FromPx4(std::move(topics), u.parameters, first, o));
    std::string warnings;
    for (const auto& w : u.warnings) warnings += (warnings.empty() ? "" : "; ") + w;
    if (!warnings.empty()) d.metadata().Set("import_warning", warnings);
    return d;
  }
  // CSV: Betaflight's one file, or PX4's one file per topic (with pyulog's `ulog_params -o octave` output
  // of the log's parameters beside them, when given).
  std::map<std::string, double> params;
  std::vector<std::string> csvs;
  for (const auto& f : files) {
    if (IsOctaveParameters(f))
      ReadOctaveParameters(f, &params);
    else
      csvs.push_back(f);
  }
  if (csvs.empty()) throw Error(first, "a parameter file alone: give the topics' ulog2csv files beside it");
  return ImportCsvs(csvs, std::move(params), o);
}
}  // namespace

Dataset ImportFlight(const std::vector<std::string>& files, const ImportOptions& o) {
  if (files.empty()) return ImportFlightOf(files, o);
  return NamingOutOfMemory(files[0], [&] { return ImportFlightOf(files, o); });
}

namespace {
Dataset ImportCsvs(const std::vector<std::string>& files, std::map<std::string, double> params,
                   const ImportOptions& o) {
  const std::string& first = files.front();
  CsvOptions co;
  co.allow_text_columns = true;  // blackbox_decode's flag columns hold names
  std::vector<CsvTable> tables;
  for (const auto& f : files) tables.push_back(ReadCsv(f, co));
  auto has_time = [](const CsvTable& t) {
    return std::any_of(t.names.begin(), t.names.end(),
                       [](const std::string& n) { return n.rfind("time (", 0) == 0; });
  };
  const bool bf =
      o.profile == ImportProfile::kBetaflight || (o.profile == ImportProfile::kAuto && has_time(tables[0]));
  if (bf) {
    if (files.size() > 1) throw Error(files[1], "give one blackbox_decode CSV (one log)");
    if (!params.empty())
      throw Error(first, "a PX4 parameter file (parameters.octave) given with a blackbox_decode CSV");
    return Tidy(FromBetaflight(std::move(tables[0]), first, o));
  }
  std::map<std::string, Source> topics;
  const std::vector<CsvTopic> names = TopicsOfCsvs(files);
  std::string notes;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!tables[i].Find("timestamp")) {
      throw Error(files[i],
                  "not a ulog2csv file (no timestamp column) nor a blackbox_decode CSV (no \"time (us)\")");
    }
    if (names[i].multi != InstanceOf(o, names[i].topic)) continue;  // another instance, whatever the order
    // A text field (a char array: transponder_report's callsign) is no signal: left out, and said.
    for (const auto& [col, example] : tables[i].text_columns) {
      notes += fmt::format("{}{}.{} left out: it holds text (e.g. {})", notes.empty() ? "" : "; ",
                           names[i].topic, col, QuoteForMessage(example));
    }
    Source src = SourceFromCsv(tables[i], "timestamp", 1e-6);
    src.on_change = IsOnChangeTopic(names[i].topic);
    topics[names[i].topic] = std::move(src);
  }
  Dataset d = Tidy(FromPx4(std::move(topics), params, first, o));
  if (!notes.empty()) d.metadata().Set("import_note", notes);
  return d;
}
}  // namespace

std::vector<SystemIdSweep> SystemIdSweeps(const std::string& path) {
  return Sweeps(ReadDataflash(path, {{"SIDD", "SIDS"}}));
}

}  // namespace crossid
