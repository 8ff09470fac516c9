#include "importers/importers.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>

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

// A topic as columns on its own time base (seconds).
struct Source {
  std::vector<double> t;
  std::map<std::string, std::vector<double>> fields;
  const std::vector<double>* Get(const std::string& f) const {
    auto it = fields.find(f);
    return it == fields.end() ? nullptr : &it->second;
  }
};

double MedianDt(const std::vector<double>& t) {
  std::vector<double> d;
  for (std::size_t i = 1; i < t.size(); ++i) d.push_back(t[i] - t[i - 1]);
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

// Linear interpolation onto tq; NaN outside the source's span or across its gaps (> 5 periods).
std::vector<double> Resample(const std::vector<double>& t, const std::vector<double>& x,
                             const std::vector<double>& tq) {
  std::vector<double> y(tq.size(), NAN);
  if (t.size() < 2) return y;
  const double gap = 5 * MedianDt(t);
  std::size_t j = 0;
  for (std::size_t i = 0; i < tq.size(); ++i) {
    const double q = tq[i];
    if (q < t.front() || q > t.back()) continue;
    while (j + 2 < t.size() && t[j + 1] < q) ++j;
    if (t[j + 1] - t[j] > gap) continue;
    const double w = (q - t[j]) / (t[j + 1] - t[j]);
    y[i] = x[j] + w * (x[j + 1] - x[j]);
  }
  return y;
}

// Adds channels to `d` from source fields: out = scale * in + offset.
void Map(Dataset& d, const Source& s, const std::string& field, const std::string& channel, double scale = 1,
         double offset = 0) {
  const auto* v = s.Get(field);
  if (!v || d.Has(channel)) return;
  std::vector<double> y = Resample(s.t, *v, d.t());
  for (double& x : y) x = scale * x + offset;
  d.AddChannel(channel, std::move(y));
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
    throw Error(name, "cannot resample onto one time base: " + why + " (cut the log, or lower --rate)");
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
        "its time stamps do not advance (the median step is 0): give the time base rate with --rate HZ");
  }
  return 1.0 / dt;
}

void QuaternionToEuler(double w, double x, double y, double z, double* phi, double* theta, double* psi) {
  *phi = std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  *theta = std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0));
  *psi = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

// The PX4 mapping, from topics by name (ULog or ulog2csv), timestamps in microseconds.
Dataset FromPx4(std::map<std::string, Source> topics, const std::map<std::string, double>& params,
                const std::string& name, const ImportOptions& o) {
  auto sh = [&](const char* n) -> const Source* {
    auto it = topics.find(n);
    return it == topics.end() || it->second.t.size() < 2 ? nullptr : &it->second;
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
    const auto *qw = s->Get("q[0]"), *qx = s->Get("q[1]"), *qy = s->Get("q[2]"), *qz = s->Get("q[3]");
    if (qw && qx && qy && qz) {
      Source e;
      e.t = s->t;
      std::vector<double> ph(e.t.size()), th(e.t.size()), ps(e.t.size());
      for (std::size_t i = 0; i < e.t.size(); ++i)
        QuaternionToEuler((*qw)[i], (*qx)[i], (*qy)[i], (*qz)[i], &ph[i], &th[i], &ps[i]);
      e.fields = {{"phi", ph}, {"theta", th}, {"psi", ps}};
      Map(d, e, "phi", "phi");
      Map(d, e, "theta", "theta");
      Map(d, e, "psi", "psi");
    }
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
    Map(d, *s, "roll_body", "ref_phi");
    Map(d, *s, "pitch_body", "ref_theta");
    Map(d, *s, "yaw_body", "ref_psi");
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
  if (const Source* s = sh("vehicle_status")) Map(d, *s, "nav_state", "nav_state");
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
  d.metadata().Set("t0_us", FormatDouble(t0 * 1e6));
  d.metadata().Set("note", "imported from " + name + " (crossid import; docs/import.md)");
  return d;
}

Source SourceFromUlog(const UlogTopic& t) {
  Source s;
  const auto* ts = t.Column("timestamp");
  if (!ts) return s;
  for (double v : *ts) s.t.push_back(v * 1e-6);
  for (std::size_t c = 0; c < t.fields.size(); ++c) s.fields[t.fields[c].name] = t.columns[c];
  return s;
}

Source SourceFromCsv(const CsvTable& t, const std::string& time_col, double time_scale) {
  Source s;
  const auto* ts = t.Find(time_col);
  if (!ts) return s;
  for (double v : *ts) s.t.push_back(v * time_scale);
  for (std::size_t c = 0; c < t.names.size(); ++c) s.fields[t.names[c]] = t.columns[c];
  return s;
}

std::string Base(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}

// "<log>_<topic>_<multi>.csv" -> topic, from the topics PX4 has (the log name may hold '_').
std::string TopicOfCsv(const std::string& file) {
  std::string b = Base(file);
  if (b.size() > 4 && b.substr(b.size() - 4) == ".csv") b.resize(b.size() - 4);
  const auto last = b.find_last_of('_');
  if (last == std::string::npos) return b;
  b.resize(last);  // drop the multi id
  static const char* kKnown[] = {"vehicle_rates_setpoint", "vehicle_attitude_setpoint",
                                 "vehicle_attitude",       "vehicle_angular_velocity",
                                 "sensor_combined",        "sensor_gyro",
                                 "sensor_accel",           "actuator_controls_0",
                                 "actuator_outputs",       "input_rc",
                                 "vehicle_local_position", "vehicle_status"};
  for (const char* k : kKnown) {
    const std::string ks(k);
    if (b.size() >= ks.size() && b.compare(b.size() - ks.size(), ks.size(), ks) == 0) return ks;
  }
  return b;
}

Dataset FromBetaflight(const CsvTable& t, const std::string& name, const ImportOptions& o) {
  if (!t.Find("time (us)") || !t.Find("gyroADC[0]")) {
    throw Error(name, "not a blackbox_decode CSV: no \"time (us)\" or gyroADC[0] column");
  }
  Source s = SourceFromCsv(t, "time (us)", 1e-6);
  const double t0 = s.t.front();
  for (double& v : s.t) v -= t0;
  // Blackbox logging keeps one PID loop in N: uniform but for missing iterations; resample.
  if (s.t.size() < 2) throw Error(name, fmt::format("{} data row: at least two are needed", s.t.size()));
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
  d.metadata().Set("note", "imported from " + name + " (crossid import; docs/import.md)");
  return d;
}

// Keeps the span where the rates (and rate setpoints) are all known, re-zeroes the time, and
// drops channels with no value at all (a topic logged only in another flight mode).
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
  std::vector<Channel> keep;
  for (auto& c : out.mutable_channels()) {
    if (std::any_of(c.values.begin(), c.values.end(), [](double v) { return std::isfinite(v); }))
      keep.push_back(std::move(c));
  }
  out.mutable_channels() = std::move(keep);
  return out;
}

}  // namespace

bool IsForeignLog(const std::string& path) {
  if (LooksLikeUlog(path)) return true;
  const auto b = Base(path);
  return b.size() > 4 && b.substr(b.size() - 4) == ".csv";
}

Dataset ImportFlight(const std::vector<std::string>& files, const ImportOptions& o) {
  if (files.empty()) throw Error("give at least one file to import");
  const std::string& first = files.front();
  if (LooksLikeUlog(first)) {
    if (files.size() > 1) throw Error(files[1], "give one ULog file (its topics are all inside it)");
    const UlogFile u = ReadUlog(first);
    std::map<std::string, Source> topics;
    for (const auto& t : u.topics) {
      if (t.multi_id == 0 && t.Rows() > 0) topics[t.name] = SourceFromUlog(t);
    }
    Dataset d = Tidy(FromPx4(std::move(topics), u.parameters, first, o));
    for (const auto& w : u.warnings) d.metadata().Set("import_warning", w);
    return d;
  }
  // CSV: Betaflight's one file, or PX4's one file per topic.
  std::vector<CsvTable> tables;
  for (const auto& f : files) tables.push_back(ReadCsv(f));
  const bool bf = o.profile == ImportProfile::kBetaflight ||
                  (o.profile == ImportProfile::kAuto && tables[0].Find("time (us)"));
  if (bf) {
    if (files.size() > 1) throw Error(files[1], "give one blackbox_decode CSV (one log)");
    return Tidy(FromBetaflight(tables[0], first, o));
  }
  std::map<std::string, Source> topics;
  std::map<std::string, double> params;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!tables[i].Find("timestamp")) {
      throw Error(files[i],
                  "not a ulog2csv file (no timestamp column) nor a blackbox_decode CSV (no \"time (us)\")");
    }
    topics[TopicOfCsv(files[i])] = SourceFromCsv(tables[i], "timestamp", 1e-6);
  }
  return Tidy(FromPx4(std::move(topics), params, first, o));
}

}  // namespace crossid
