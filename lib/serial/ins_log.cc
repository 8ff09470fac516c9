#include "serial/ins_log.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/numbers.h"
#include "log/log_writer.h"

namespace crossid {
namespace {

// One column of the recorded log: its name, its value in a packet, and whether it travels as a
// double (written exactly) or a float.
struct Column {
  const char* name;
  double (*get)(const InsState&, const ServoMap&);
  bool wide;
};

double Flagged(bool valid, float v) { return valid ? v : NAN; }

const Column kColumns[] = {
    {"x", [](const InsState& s, const ServoMap&) -> double { return s.x; }, false},
    {"y", [](const InsState& s, const ServoMap&) -> double { return s.y; }, false},
    {"z", [](const InsState& s, const ServoMap&) -> double { return s.z; }, false},
    {"vn", [](const InsState& s, const ServoMap&) -> double { return s.vn; }, false},
    {"ve", [](const InsState& s, const ServoMap&) -> double { return s.ve; }, false},
    {"vd", [](const InsState& s, const ServoMap&) -> double { return s.vd; }, false},
    {"phi", [](const InsState& s, const ServoMap&) -> double { return s.phi; }, false},
    {"theta", [](const InsState& s, const ServoMap&) -> double { return s.theta; }, false},
    {"psi", [](const InsState& s, const ServoMap&) -> double { return s.psi; }, false},
    {"p", [](const InsState& s, const ServoMap&) -> double { return s.p; }, false},
    {"q", [](const InsState& s, const ServoMap&) -> double { return s.q; }, false},
    {"r", [](const InsState& s, const ServoMap&) -> double { return s.r; }, false},
    {"acx", [](const InsState& s, const ServoMap&) -> double { return s.acx; }, false},
    {"acy", [](const InsState& s, const ServoMap&) -> double { return s.acy; }, false},
    {"acz", [](const InsState& s, const ServoMap&) -> double { return s.acz; }, false},
    {"ua", [](const InsState& s, const ServoMap& m) { return NormalisedPulse(m, s.rc[0]); }, false},
    {"ue", [](const InsState& s, const ServoMap& m) { return NormalisedPulse(m, s.rc[1]); }, false},
    {"uth", [](const InsState& s, const ServoMap& m) { return NormalisedPulse(m, s.rc[2]); }, false},
    {"ur", [](const InsState& s, const ServoMap& m) { return NormalisedPulse(m, s.rc[3]); }, false},
    {"mode", [](const InsState& s, const ServoMap& m) { return s.rc[4] > m.center_us ? 1.0 : 0.0; }, false},
    {"baro_alt", [](const InsState& s, const ServoMap&) -> double { return s.baro_alt; }, false},
    {"gps_alt", [](const InsState& s, const ServoMap&) -> double { return s.gps_alt; }, false},
    {"lat", [](const InsState& s, const ServoMap&) { return s.lat_deg; }, true},
    {"lon", [](const InsState& s, const ServoMap&) { return s.lon_deg; }, true},
    {"airspeed", [](const InsState& s, const ServoMap&) { return Flagged(s.flags & 1, s.airspeed); }, false},
    {"sonar_alt", [](const InsState& s, const ServoMap&) { return Flagged(s.flags & 2, s.sonar); }, false},
};

}  // namespace

const std::vector<std::string>& InsLogColumns() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const Column& c : kColumns) n.emplace_back(c.name);
    return n;
  }();
  return names;
}

std::string InsLogHeader(const std::string& note, double rate_hz) {
  Dataset empty;
  empty.metadata().Set("rate_hz", fmt::format("{:g}", rate_hz));
  empty.metadata().Set("note", note);
  for (const std::string& c : InsLogColumns()) empty.AddChannel(c, {});
  return FormatLog(empty);
}

double NormalisedPulse(const ServoMap& m, std::uint16_t pulse_us) {
  if (pulse_us == 0) return NAN;
  const double us = pulse_us;
  return us >= m.center_us ? (us - m.center_us) / (m.max_us - m.center_us)
                           : (us - m.center_us) / (m.center_us - m.min_us);
}

void AppendInsLogRow(const InsState& s, double t, const ServoMap& pulses, std::string* line) {
  AppendDouble(*line, t);
  for (const Column& c : kColumns) {
    *line += ' ';
    const double v = c.get(s, pulses);
    if (std::isnan(v)) {
      *line += "nan";
    } else if (c.wide) {
      AppendDouble(*line, v);
    } else {
      fmt::format_to(std::back_inserter(*line), "{}", static_cast<float>(v));
    }
  }
  *line += '\n';
}

InsState InsStateOfSample(const Dataset& d, std::size_t k, const ServoMap& pulses) {
  const auto get = [&](const char* c) -> double {
    const double v = d.Has(c) ? d.Get(c)[k] : NAN;
    return std::isfinite(v) ? v : 0.0;
  };
  const auto f = [&](const char* c) { return static_cast<float>(get(c)); };
  const auto stick = [&](const char* c) -> std::uint16_t {
    if (!d.Has(c) || !std::isfinite(d.Get(c)[k])) return 0;  // no pulse
    return static_cast<std::uint16_t>(std::lround(PulseUs(pulses, std::clamp(d.Get(c)[k], -1.0, 1.0))));
  };
  InsState s;
  s.time_ms = static_cast<std::uint32_t>(std::lround((d.t()[k] - d.t()[0]) * 1000.0));
  s.lat_deg = get("lat");
  s.lon_deg = get("lon");
  s.gps_alt = f("gps_alt");
  s.vn = f("vn");
  s.ve = f("ve");
  s.vd = f("vd");
  s.x = f("x");
  s.y = f("y");
  s.z = f("z");
  s.baro_alt = f("baro_alt");
  s.acx = f("acx");
  s.acy = f("acy");
  s.acz = f("acz");
  s.phi = f("phi");
  s.theta = f("theta");
  s.psi = f("psi");
  s.p = f("p");
  s.q = f("q");
  s.r = f("r");
  const auto mode =
      static_cast<std::uint16_t>(std::lround(get("mode") > 0.5 ? pulses.max_us : pulses.min_us));
  s.rc = {stick("ua"), stick("ue"), stick("uth"), stick("ur"), mode, 0, 0, 0};
  if (d.Has("airspeed") && std::isfinite(d.Get("airspeed")[k])) {
    s.airspeed = f("airspeed");
    s.flags |= 1;
  }
  if (d.Has("sonar_alt") && std::isfinite(d.Get("sonar_alt")[k])) {
    s.sonar = f("sonar_alt");
    s.flags |= 2;
  }
  s.flags |= 4;  // the replayed log stands for a GPS fix
  return s;
}

}  // namespace crossid
