#include "tune/firmware_loops.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "common/error.h"
#include "common/numbers.h"
#include "fit/closed_loop_log.h"

namespace crossid {
namespace {

using C = std::complex<double>;
const char* const kAxisWord[3] = {"roll", "pitch", "yaw"};

bool DMinOn(const BetaflightRateConfig& c, int axis) {
  return c.d_min[axis] > 0 && c.d_min[axis] < c.D[axis];
}

std::string Trim(std::string_view s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string_view::npos) return {};
  const auto b = s.find_last_not_of(" \t");
  return std::string(s.substr(a, b - a + 1));
}

int Rounded(double v) { return static_cast<int>(std::lround(std::max(0.0, v))); }

double Float32(double v) { return static_cast<double>(static_cast<float>(v)); }

std::string ArduPilotName(int axis, const char* gain) {
  return fmt::format("ATC_RAT_{}_{}", ArduPilotAxisName(axis), gain);
}

}  // namespace

const char* FirmwareName(Firmware f) {
  switch (f) {
    case Firmware::kArduPilot:
      return "ardupilot";
    case Firmware::kBetaflight:
      return "betaflight";
    case Firmware::kPx4:
      break;
  }
  return "px4";
}

Firmware ParseFirmware(const std::string& name) {
  if (name == "ardupilot") return Firmware::kArduPilot;
  if (name == "betaflight") return Firmware::kBetaflight;
  if (name == "px4") return Firmware::kPx4;
  throw Error(fmt::format("unknown firmware \"{}\": use ardupilot, betaflight or px4", name));
}

FirmwareRateLoop FirmwareRateLoopOf(const Dataset& log, int axis, double h, bool attitude_loop) {
  if (axis < 0 || axis > 2) throw Error(log.source(), "the rate loop's axis is not known");
  FirmwareRateLoop l;
  l.axis = axis;
  l.attitude_loop = attitude_loop;
  l.h = h;
  l.source = log.source();
  const auto& md = log.metadata().entries();
  if (FirmwareParameters ap = ArduPilotParametersOfHeader(md); !ap.empty()) {
    l.firmware = Firmware::kArduPilot;
    l.ardupilot = ArduPilotRateGainsFromParameters(ap, axis, log.source());
    l.parameters = std::move(ap);
    l.start = {l.ardupilot.P, l.ardupilot.I, l.ardupilot.D};
    l.output_limit = 1;  // the mixer's roll / pitch / yaw input
  } else if (const auto bf = BetaflightHeadersOfMetadata(md); bf.size() > 1) {
    l.firmware = Firmware::kBetaflight;
    if (attitude_loop)
      throw Error(log.source(),
                  "Betaflight's level modes are not modelled: tune its rate loop (sp_p, sp_q, sp_r)");
    l.betaflight = BetaflightRateConfigFromHeaders(bf, log.source());
    l.mixer_throttle = MedianOf(log, "sp_thrust", 0.5);
    l.rc_throttle = 1500 + 500 * MedianOf(log, "uth", 0.0);
    l.h = 1 / l.betaflight.pid_hz;
    const auto& c = l.betaflight;
    l.start = {double(c.P[axis]), double(c.I[axis]), double(DMinOn(c, axis) ? c.d_min[axis] : c.D[axis])};
    l.output_limit = 0.5;  // pidsum_limit 500, the PID sum / 1000
  } else if (FirmwareParameters px4 = Px4ParametersOfHeader(md); !px4.empty()) {
    l.firmware = Firmware::kPx4;
    l.px4 = Px4RateGainsFromParameters(px4, axis, log.source());
    l.parameters = std::move(px4);
    // At the gyro's rate where the log's interval is a whole number of its loops (as LogLoopController).
    const double loops = l.px4.loop_hz * h;
    if (l.px4.loop_hz > 0 && loops >= 1.5 && std::abs(loops - std::round(loops)) < 1e-6)
      l.h = 1 / l.px4.loop_hz;
    l.start = {l.px4.P, l.px4.I, l.px4.D};
    l.output_limit = 1;
  } else {
    throw Error(
        log.source(),
        "the log carries no controller crossid models: ArduPilot's ATC_ parameters (crossid import of a "
        "DataFlash log), Betaflight 4.2's header (of a blackbox log) or PX4's MC_ parameters");
  }
  l.description = l.Controller(l.start).description;
  return l;
}

LinearLoopController FirmwareRateLoop::Controller(const std::vector<double>& pid, bool ff) const {
  switch (firmware) {
    case Firmware::kArduPilot: {
      ArduPilotRateGains g = ardupilot;
      g.P = pid[0], g.I = pid[1], g.D = pid[2];
      if (!ff) g.FF = g.D_FF = 0;
      return ArduPilotRateLoop(g, h, attitude_loop);
    }
    case Firmware::kPx4: {
      Px4RateGains g = px4;
      g.P = pid[0], g.I = pid[1], g.D = pid[2];
      if (!ff) g.FF = 0;
      return Px4RateLoop(g, h, attitude_loop);
    }
    case Firmware::kBetaflight:
      break;
  }
  // Betaflight's gains are integers: these are rounded (a unit gain, the basis, is exact).
  BetaflightRateConfig c = betaflight;
  c.P[axis] = Rounded(pid[0]);
  c.I[axis] = Rounded(pid[1]);
  c.D[axis] = Rounded(pid[2]);
  c.d_min[axis] = 0;  // D at its base
  if (!ff) c.F[axis] = 0;
  return BetaflightRateLoop(c, axis, mixer_throttle, rc_throttle);
}

FirmwareParameters FirmwareRateLoop::Export(const std::vector<double>& pid) const {
  // P, I and D, and beside them the settings the design flew as the log set them (its filters and
  // feed-forward), those the log held: one it did not hold is left to the firmware's own value.
  const auto held = [this](const std::string& n) {
    return std::any_of(parameters.begin(), parameters.end(), [&](const auto& p) { return p.first == n; });
  };
  FirmwareParameters out;
  switch (firmware) {
    case Firmware::kArduPilot: {
      const ArduPilotRateGains& g = ardupilot;
      out = {{ArduPilotName(axis, "P"), Float32(pid[0])},
             {ArduPilotName(axis, "I"), Float32(pid[1])},
             {ArduPilotName(axis, "D"), Float32(pid[2])}};
      for (const auto& [gain, value] :
           {std::pair{"FF", g.FF}, std::pair{"D_FF", g.D_FF}, std::pair{"IMAX", g.IMAX},
            std::pair{"FLTT", g.FLTT}, std::pair{"FLTE", g.FLTE}, std::pair{"FLTD", g.FLTD}})
        if (held(ArduPilotName(axis, gain))) out.push_back({ArduPilotName(axis, gain), Float32(value)});
      const std::string angle = fmt::format("ATC_ANG_{}_P", ArduPilotAxisName(axis));
      if (held(angle)) out.push_back({angle, Float32(g.angle_P)});
      return out;
    }
    case Firmware::kPx4: {
      const Px4RateGains& g = px4;
      out = {{Px4RateParameter(axis, "P"), Float32(pid[0])},
             {Px4RateParameter(axis, "I"), Float32(pid[1])},
             {Px4RateParameter(axis, "D"), Float32(pid[2])}};
      for (const auto& [gain, value] : {std::pair{"FF", g.FF}, std::pair{"K", g.K}})
        if (held(Px4RateParameter(axis, gain))) out.push_back({Px4RateParameter(axis, gain), Float32(value)});
      const char* const angle[3] = {"MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P"};
      if (held(angle[axis])) out.push_back({angle[axis], Float32(g.angle_P)});
      return out;
    }
    case Firmware::kBetaflight:
      break;
  }
  const BetaflightRateConfig& c = betaflight;
  const char* a = kAxisWord[axis];
  const int d_base = Rounded(pid[2]);
  int d = d_base, d_min = 0;
  if (DMinOn(c, axis)) {  // the boost to D in the log's ratio
    d_min = d_base;
    d = std::max(d_min + 1, Rounded(pid[2] * c.D[axis] / double(c.d_min[axis])));
  }
  return {{fmt::format("p_{}", a), double(Rounded(pid[0]))},
          {fmt::format("i_{}", a), double(Rounded(pid[1]))},
          {fmt::format("d_{}", a), double(d)},
          {fmt::format("d_min_{}", a), double(d_min)},
          {fmt::format("f_{}", a), double(c.F[axis])},
          // The D-term lowpasses the design flew (global settings, not the axis's).
          {"dterm_lowpass_hz", double(c.dterm_lowpass_hz)},
          {"dterm_lowpass_dyn_min_hz", double(c.dterm_dyn_min_hz)},
          {"dterm_lowpass_dyn_max_hz", double(c.dterm_dyn_max_hz)},
          {"dterm_lowpass2_hz", double(c.dterm_lowpass2_hz)}};
}

LinearLoopController FirmwareRateLoop::ReadBack(const FirmwareParameters& exported) const {
  switch (firmware) {
    case Firmware::kArduPilot: {
      FirmwareParameters p = parameters;  // the firmware's reader: the last value of a name counts
      p.insert(p.end(), exported.begin(), exported.end());
      return ArduPilotRateLoop(ArduPilotRateGainsFromParameters(p, axis, "the export"), h, attitude_loop);
    }
    case Firmware::kPx4: {
      FirmwareParameters p = parameters;
      p.insert(p.end(), exported.begin(), exported.end());
      return Px4RateLoop(Px4RateGainsFromParameters(p, axis, "the export"), h, attitude_loop);
    }
    case Firmware::kBetaflight:
      break;
  }
  BetaflightRateConfig c = betaflight;
  for (const auto& [name, value] : exported) {
    int* field = nullptr;
    for (int ax = 0; ax < 3 && !field; ++ax) {
      const std::string a = kAxisWord[ax];
      if (name == "p_" + a) field = &c.P[ax];
      if (name == "i_" + a) field = &c.I[ax];
      if (name == "d_" + a) field = &c.D[ax];
      if (name == "f_" + a) field = &c.F[ax];
      if (name == "d_min_" + a) field = &c.d_min[ax];
    }
    if (name == "dterm_lowpass_hz") field = &c.dterm_lowpass_hz;
    if (name == "dterm_lowpass_dyn_min_hz") field = &c.dterm_dyn_min_hz;
    if (name == "dterm_lowpass_dyn_max_hz") field = &c.dterm_dyn_max_hz;
    if (name == "dterm_lowpass2_hz") field = &c.dterm_lowpass2_hz;
    if (!field)
      throw Error(fmt::format("the export sets {}, which the Betaflight model does not read", name));
    *field = static_cast<int>(std::lround(value));
  }
  return BetaflightRateLoop(c, axis, mixer_throttle, rc_throttle);
}

TuneProblem FirmwareTuneProblem(const FirmwareRateLoop& loop, const ProcessModel& plant,
                                const std::vector<double>& plant_std, double rate_noise,
                                const std::string& name) {
  TuneProblem pr;
  pr.name = name;
  pr.gain_names = {"P", "I", "D", "feed-forward"};
  pr.start = {loop.start[0], loop.start[1], loop.start[2], 1.0};
  pr.free = {loop.start[0] > 0, loop.start[1] > 0, loop.start[2] > 0, false};
  pr.proportional = 0;
  pr.integral = 1;
  pr.derivative = 2;
  pr.plant_names = ParameterNames(plant);
  pr.plant = ParameterValues(plant);
  pr.plant_std = plant_std;
  pr.plant_std.resize(pr.plant.size(), 0.0);
  pr.plant_extra.assign(pr.plant.size(), 0.0);
  pr.plant_min.assign(pr.plant.size(), -std::numeric_limits<double>::infinity());
  const std::vector<ParameterInfo> info = DeclaredParameters(plant);
  for (std::size_t i = 0; i < info.size() && i < pr.plant_min.size(); ++i)
    if (info[i].role == ParameterRole::kTimeConstant || info[i].role == ParameterRole::kDelay)
      pr.plant_min[i] = 0;
  // The basis: the firmware's controller with one gain at 1 (the feed-forward as the log flies it).
  const auto basis = std::make_shared<std::vector<LinearLoopController>>(
      std::vector<LinearLoopController>{loop.Controller({1, 0, 0}, false), loop.Controller({0, 1, 0}, false),
                                        loop.Controller({0, 0, 1}, false), loop.Controller({0, 0, 0}, true)});
  const double h = loop.h;
  const bool attitude = loop.attitude_loop;
  // The controllers' responses do not depend on the plant: computed once per frequency for every
  // sample (the samples share their grids, so their frequencies are the same numbers).
  struct ControllerAt {
    std::vector<C> from_output, from_reference;
  };
  const auto cache = std::make_shared<std::unordered_map<double, ControllerAt>>();
  pr.make = [basis, cache, plant, h, rate_noise, attitude](const std::vector<double>& p,
                                                           const std::string& sample) {
    const ProcessModel m = Reduced(WithParameterValues(plant, p));
    return LoopSample(
        sample,
        [basis, cache, m, h, attitude](double w) {
          auto it = cache->find(w);
          if (it == cache->end()) {
            ControllerAt c;
            for (const LinearLoopController& b : *basis) {
              c.from_output.push_back(b.FromOutput(w));
              c.from_reference.push_back(b.FromReference(w));
            }
            it = cache->emplace(w, std::move(c)).first;
          }
          const C g = DiscreteFrequencyResponse(m, w, h, /*zero_order_hold=*/true);
          // With an attitude reference the reference's output is the attitude, the rate's sum.
          const C out = attitude ? h / (1.0 - std::exp(C(0.0, -w * h))) : C(1.0);
          LoopBasisPoint b;
          for (std::size_t i = 0; i < basis->size(); ++i) {
            const C y = it->second.from_output[i];
            b.L.push_back(-y * g);  // the loop broken at the plant's input (controller/loop.h's sign)
            b.R.push_back(it->second.from_reference[i] * g * out);
            b.C.push_back(y);
          }
          b.P = g;
          return b;
        },
        h, 4, 0.01, LoopSensors{{0, 0, 0, 0}, {rate_noise}, {"gyro"}}, 2.0);
  };
  pr.output_limit = loop.output_limit;
  pr.f_min_hz = 0.2;
  pr.f_max_hz = 0.25 / h;
  pr.f_max_reason = "a quarter of the loop rate";
  return pr;
}

double WhiteNoiseLevel(std::span<const double> x) {
  double s = 0;
  std::size_t n = 0;
  for (std::size_t k = 1; k < x.size(); ++k) {
    const double d = x[k] - x[k - 1];
    if (!std::isfinite(d)) continue;
    s += d * d;
    ++n;
  }
  return n ? std::sqrt(s / static_cast<double>(n) / 2) : 0.0;
}

std::string FirmwareFile(Firmware f, const FirmwareParameters& p, const std::string& comment) {
  std::ostringstream o;
  std::istringstream lines(comment);
  std::string line;
  while (std::getline(lines, line)) o << "# " << line << "\n";
  switch (f) {
    case Firmware::kArduPilot:
      for (const auto& [n, v] : p) o << n << "," << fmt::format("{}", static_cast<float>(v)) << "\n";
      break;
    case Firmware::kPx4:
      o << "#\n# Vehicle-Id Component-Id Name Value Type\n";
      for (const auto& [n, v] : p)
        o << "1\t1\t" << n << "\t" << fmt::format("{}", static_cast<float>(v)) << "\t9\n";
      break;
    case Firmware::kBetaflight:
      for (const auto& [n, v] : p) o << "set " << n << " = " << std::lround(v) << "\n";
      break;
  }
  return o.str();
}

FirmwareParameters ParseFirmwareFile(Firmware f, const std::string& text, const std::string& name) {
  FirmwareParameters out;
  std::istringstream in(text);
  std::string line;
  std::size_t number = 0;
  const auto value_of = [&](const std::string& s) {
    const std::optional<double> v = ParseDouble(Trim(s));
    if (!v || !std::isfinite(*v)) throw Error(name, number, fmt::format("\"{}\" is not a number", Trim(s)));
    return *v;
  };
  const auto is_name = [](const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    });
  };
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (f == Firmware::kArduPilot) {
      const auto comma = t.find_first_of(", \t");
      const std::string n = Trim(t.substr(0, comma));
      if (comma == std::string::npos || !is_name(n))
        throw Error(name, number, "not a NAME,VALUE parameter line");
      out.push_back({n, value_of(t.substr(comma + 1))});
    } else if (f == Firmware::kPx4) {
      std::vector<std::string> fields;
      std::istringstream fs(t);
      for (std::string x; fs >> x;) fields.push_back(x);
      if (fields.size() != 5 || !is_name(fields[2]))
        throw Error(name, number,
                    "not a QGroundControl parameter line (vehicle, component, name, value, type)");
      out.push_back({fields[2], value_of(fields[3])});
    } else {
      if (t == "save" || t.rfind("profile ", 0) == 0 || t.rfind("rateprofile ", 0) == 0) continue;
      const auto eq = t.find('=');
      if (t.rfind("set ", 0) != 0 || eq == std::string::npos)
        throw Error(name, number, "not a Betaflight CLI \"set NAME = VALUE\" line");
      const std::string n = Trim(t.substr(4, eq - 4));
      if (!is_name(n)) throw Error(name, number, fmt::format("\"{}\" is not a setting's name", n));
      out.push_back({n, value_of(t.substr(eq + 1))});
    }
  }
  return out;
}

}  // namespace crossid
