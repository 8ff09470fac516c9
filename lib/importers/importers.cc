#include "importers/importers.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>

#include "common/atomic_file.h"
#include "common/csv.h"
#include "common/error.h"
#include "common/limits.h"
#include "common/numbers.h"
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
void ForEachBracket(const std::vector<double>& t, const std::vector<double>& tq, F&& f) {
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
                             const std::vector<double>& tq, Interp how, bool on_change = false) {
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
  const std::vector<double>& tq = d.t();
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
  const double rate =
      o.rate_hz > 0 ? o.rate_hz : std::min(1000.0, std::max(1.0, std::round(RateOf(base->t, name))));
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
  const double rate = o.rate_hz > 0 ? o.rate_hz : std::max(1.0, std::round(RateOf(s.t, name)));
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
Dataset Tidy(Dataset d) {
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

// A raw Betaflight / INAV blackbox log starts with its header lines.
bool LooksLikeBlackbox(const std::string& path) {
  try {
    const std::string head = ReadFileHead(path, 64);
    return head.rfind("H Product:Blackbox flight data recorder", 0) == 0;
  } catch (const Error&) {
    return false;
  }
}

}  // namespace

bool IsForeignLog(const std::string& path) {
  if (LooksLikeUlog(path)) return true;
  const auto b = Base(path);
  return (b.size() > 4 && b.substr(b.size() - 4) == ".csv") ||
         (b.size() > 7 && b.substr(b.size() - 7) == ".csv.gz");
}

Dataset ImportFlight(const std::vector<std::string>& files, const ImportOptions& o) {
  if (files.empty()) throw Error("give at least one file to import");
  const std::string& first = files.front();
  for (const auto& f : files) {
    if (LooksLikeBlackbox(f)) {
      throw Error(
          f,
          "a raw Betaflight blackbox log (.bbl / .BFL): crossid does not decode it natively yet; run "
          "blackbox_decode on it and import the CSV it writes (any --unit-* options; .csv.gz is read too)");
    }
  }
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
  // CSV: Betaflight's one file, or PX4's one file per topic.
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
    return Tidy(FromBetaflight(std::move(tables[0]), first, o));
  }
  std::map<std::string, Source> topics;
  std::map<std::string, double> params;
  const std::vector<CsvTopic> names = TopicsOfCsvs(files);
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!tables[i].Find("timestamp")) {
      throw Error(files[i],
                  "not a ulog2csv file (no timestamp column) nor a blackbox_decode CSV (no \"time (us)\")");
    }
    for (const auto& [col, example] : tables[i].text_columns) {
      throw Error(files[i], fmt::format("column {} holds text ({}): not a ulog2csv number",
                                        QuoteForMessage(col), QuoteForMessage(example)));
    }
    if (names[i].multi != InstanceOf(o, names[i].topic)) continue;  // another instance, whatever the order
    Source src = SourceFromCsv(tables[i], "timestamp", 1e-6);
    src.on_change = IsOnChangeTopic(names[i].topic);
    topics[names[i].topic] = std::move(src);
  }
  return Tidy(FromPx4(std::move(topics), params, first, o));
}

}  // namespace crossid
