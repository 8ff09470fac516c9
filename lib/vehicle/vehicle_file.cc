#include "vehicle/vehicle_file.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <yaml-cpp/eventhandler.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <variant>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/limits.h"
#include "common/numbers.h"
#include "common/text.h"

namespace crossid {
namespace {

constexpr const char* kFormat = "crossid-params/1";

enum class Sign { kAny, kPositive, kNonNegative };

// Reads typed values from a YAML tree, naming the key path in every message.
class Reader {
 public:
  explicit Reader(const std::string& name) : name_(name) {}

  std::string Describe(const YAML::Node& n) const {
    if (n.IsScalar()) return QuoteForMessage(n.Scalar());
    if (n.IsMap()) return "a map";
    if (n.IsSequence()) return "a list";
    return "nothing";
  }

  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw Error(name_, fmt::format("{} {}", key, what));
  }

  double Number(const YAML::Node& n, const std::string& key, Sign sign) const {
    const char* kind = sign == Sign::kPositive      ? "a positive number"
                       : sign == Sign::kNonNegative ? "a number >= 0"
                                                    : "a number";
    std::optional<double> v;
    if (n.IsScalar()) v = ParseDouble(n.Scalar());
    if (!v || std::isnan(*v)) Fail(key, fmt::format("must be {}, found {}", kind, Describe(n)));
    if ((sign == Sign::kPositive && !(*v > 0)) || (sign == Sign::kNonNegative && !(*v >= 0))) {
      Fail(key, fmt::format("must be {}, found {}", kind, Describe(n)));
    }
    return *v;
  }

  std::optional<double> Optional(const YAML::Node& parent, const std::string& prefix, const char* key,
                                 Sign sign) const {
    const YAML::Node n = parent[key];
    if (!n || n.IsNull()) return std::nullopt;
    return Number(n, prefix + "." + key, sign);
  }

  double Required(const YAML::Node& parent, const std::string& prefix, const char* key, Sign sign) const {
    const YAML::Node n = parent[key];
    if (!n || n.IsNull()) Fail(prefix + "." + key, "is missing");
    return Number(n, prefix + "." + key, sign);
  }

  bool Map(const YAML::Node& n, const std::string& key) const {
    if (!n || n.IsNull()) return false;
    if (!n.IsMap()) Fail(key, fmt::format("must be a map, found {}", Describe(n)));
    return true;
  }

  // A map key as text; a list or map used as a key is an error naming its parent.
  std::string Key(const YAML::Node& k, const std::string& parent) const {
    if (!k.IsScalar()) Fail(parent, fmt::format("has a key that is {}, not a name", Describe(k)));
    return k.Scalar();
  }

  const std::string& name() const { return name_; }

 private:
  const std::string& name_;
};

// The name model M declares for its parameter of role `role` (the rotor section holds RotorThrust's
// gain and lag, and YawTorque's coefficient, under their models' names).
template <typename M>
std::string NameOf(ParameterRole role) {
  for (const ParameterInfo& p : M::kParameters) {
    if (p.role == role) return std::string(p.name);
  }
  throw std::logic_error("the model declares no parameter of that role");
}
const std::string kThrustGain = NameOf<RotorThrust<>>(ParameterRole::kGain);
const std::string kThrustLag = NameOf<RotorThrust<>>(ParameterRole::kTimeConstant);
const std::string kYawCoefficient = NameOf<YawTorque<>>(ParameterRole::kCoefficient);

// An identified group's `std` map: a standard deviation per parameter, each a number >= 0; and
// its `fit`, a percentage or a map of them.
void CheckStatistics(const Reader& r, const YAML::Node& n, const std::string& key) {
  if (!n || !n.IsMap()) return;
  if (const YAML::Node s = n["std"]; r.Map(s, key + ".std")) {
    for (const auto& kv : s)
      r.Number(kv.second, key + ".std." + r.Key(kv.first, key + ".std"), Sign::kNonNegative);
  }
  if (const YAML::Node f = n["fit"]) {
    if (f.IsMap()) {
      for (const auto& kv : f) r.Number(kv.second, key + ".fit." + r.Key(kv.first, key + ".fit"), Sign::kAny);
    } else {
      r.Number(f, key + ".fit", Sign::kAny);
    }
  }
}

Inertia ReadInertia(const Reader& r, const YAML::Node& n, const std::string& key, Sign sign) {
  return {r.Required(n, key, "Jxx", sign), r.Required(n, key, "Jyy", sign), r.Required(n, key, "Jzz", sign)};
}

// A model's section, read from the model's declared parameters (lib/model/models.h): a gain or a
// zero any number, a time constant or a damping ratio positive, the delay optional (0) and not
// negative; of poles that may be listed in any order, those after the first may be left out (tied
// to it, as Table 3.7 gives the hover poles). A first-order rate's tau may be 0: the gain with a
// delay that identify writes for a lag below one sample (Reduced, model/models.h).
ProcessModel ReadModelLike(const Reader& r, const YAML::Node& n, const std::string& key,
                           const ProcessModel& like) {
  CheckStatistics(r, n, key);
  const std::vector<ParameterInfo> declared = DeclaredParameters(like);
  std::vector<double> v(declared.size(), 0.0);
  const bool interchangeable =
      std::visit([](const auto& m) { return InterchangeablePoles<std::decay_t<decltype(m)>>(); }, like);
  const Sign lag = std::holds_alternative<FirstOrderRate<>>(like) ? Sign::kNonNegative : Sign::kPositive;
  std::optional<double> first_pole;
  for (std::size_t i = 0; i < declared.size(); ++i) {
    const std::string name(declared[i].name);
    switch (declared[i].role) {
      case ParameterRole::kDelay:
        v[i] = r.Optional(n, key, name.c_str(), Sign::kNonNegative).value_or(0.0);
        break;
      case ParameterRole::kTimeConstant:
        if (first_pole && interchangeable) {
          v[i] = r.Optional(n, key, name.c_str(), Sign::kPositive).value_or(*first_pole);
        } else {
          v[i] = r.Required(n, key, name.c_str(), lag);
          if (!first_pole) first_pole = v[i];
        }
        break;
      case ParameterRole::kDamping:
        v[i] = r.Required(n, key, name.c_str(), Sign::kPositive);
        break;
      default:
        v[i] = r.Required(n, key, name.c_str(), Sign::kAny);
        break;
    }
  }
  return WithParameterValues(like, v);
}

template <typename M>
M ReadModel(const Reader& r, const YAML::Node& n, const std::string& key) {
  return std::get<M>(ReadModelLike(r, n, key, M{}));
}

// The process model of structure s, its parameters zero.
template <std::size_t... I>
ProcessModel ProcessOfStructure(ProcessStructure s, std::index_sequence<I...>) {
  ProcessModel out;
  (
      [&] {
        using M = std::variant_alternative_t<I, ProcessModel>;
        if constexpr (requires { M::kStructure; }) {
          if (M::kStructure == s) out = M{};
        }
      }(),
      ...);
  return out;
}

// One process.NAME section (identify process): its structure, channels and parameters.
ProcessSectionModel ReadProcess(const Reader& r, const YAML::Node& n, const std::string& key) {
  ProcessSectionModel p;
  auto text = [&](const char* k) {
    const YAML::Node v = n[k];
    if (!v || v.IsNull()) r.Fail(key + "." + k, "is missing");
    if (!v.IsScalar() || v.Scalar().empty()) r.Fail(key + "." + k, "must be a name, found " + r.Describe(v));
    return v.Scalar();
  };
  p.structure = text("structure");
  p.input = text("input");
  p.output = text("output");
  const std::optional<ProcessStructure> st = ParseProcessStructure(p.structure, &p.delay);
  if (!st)
    r.Fail(key + ".structure",
           fmt::format("must be {}, found {}", ProcessStructureSyntax(), QuoteForMessage(p.structure)));
  p.model = ReadModelLike(
      r, n, key, ProcessOfStructure(*st, std::make_index_sequence<std::variant_size_v<ProcessModel>>{}));
  p.output_shift = r.Optional(n, key, "output_shift", Sign::kNonNegative).value_or(0.0);
  return p;
}

PidGains ReadPid(const Reader& r, const YAML::Node& n, const std::string& key);

// The loops of a control group (control, control.tuned): each a PID map when present.
void ReadLoops(const Reader& r, const YAML::Node& n, const std::string& prefix, LoopGains* out) {
  for (auto [key, slot] :
       {std::pair{"roll", &out->roll}, std::pair{"pitch", &out->pitch}, std::pair{"heading", &out->heading},
        std::pair{"x", &out->x}, std::pair{"y", &out->y}}) {
    const std::string k = prefix + "." + key;
    if (r.Map(n[key], k)) *slot = ReadPid(r, n[key], k);
  }
}

PidGains ReadPid(const Reader& r, const YAML::Node& n, const std::string& key) {
  return {r.Required(n, key, "kp", Sign::kNonNegative), r.Required(n, key, "kd", Sign::kNonNegative),
          r.Required(n, key, "ki", Sign::kNonNegative)};
}

// Text that is not UTF-8 is refused with its line: yaml-cpp would carry the bytes on silently.
void CheckUtf8(const std::string& text, const std::string& name) {
  std::size_t bad = 0;
  if (IsUtf8(text, &bad)) return;
  const auto line = static_cast<std::size_t>(
                        std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(bad), '\n')) +
                    1;
  throw Error(name, line,
              fmt::format("not UTF-8 text (byte 0x{:02X})", static_cast<unsigned char>(text[bad])));
}

// Walks the parser's events: one document only, and no key twice in one map (yaml-cpp keeps
// the first, PyYAML the last: a file that two tools read differently is refused).
class StructureChecker : public YAML::EventHandler {
 public:
  explicit StructureChecker(const std::string& name) : name_(name) {}
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents_ > 1) {
      throw Error(name_, static_cast<std::size_t>(mark.line + 1),
                  "a second YAML document: a vehicle file holds one (remove the \"---\" and what follows, or "
                  "merge it)");
    }
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { Node(mark, nullptr); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override { Node(mark, nullptr); }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                const std::string& value) override {
    Node(mark, &value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    Node(mark, nullptr);
    stack_.push_back({false, true, {}});
  }
  void OnSequenceEnd() override { stack_.pop_back(); }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    Node(mark, nullptr);
    stack_.push_back({true, true, {}});
  }
  void OnMapEnd() override { stack_.pop_back(); }

 private:
  struct Frame {
    bool is_map;
    bool expect_key;
    std::set<std::string> keys;
  };
  void Node(const YAML::Mark& mark, const std::string* scalar) {
    if (stack_.empty() || !stack_.back().is_map) return;
    Frame& f = stack_.back();
    if (f.expect_key && scalar && !f.keys.insert(*scalar).second) {
      throw Error(name_, static_cast<std::size_t>(mark.line + 1),
                  fmt::format("key {} appears twice in one map", QuoteForMessage(*scalar)));
    }
    f.expect_key = !f.expect_key;
  }
  const std::string& name_;
  int documents_ = 0;
  std::vector<Frame> stack_;
};

// True for the spellings of a non-finite number (yaml's .nan / .inf, C's nan / inf).
bool IsNonFiniteText(std::string t) {
  if (!t.empty() && (t[0] == '+' || t[0] == '-')) t.erase(0, 1);
  if (!t.empty() && t[0] == '.') t.erase(0, 1);
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return t == "nan" || t == "inf" || t == "infinity";
}

// Every number in the tree is finite: the identified sections and every group beside them.
// `source` maps hold file names and times; names are not numbers.
void CheckFinite(const YAML::Node& n, const std::string& key, const std::string& name) {
  if (n.IsScalar()) {
    const auto v = ParseDouble(n.Scalar());
    if ((v && !std::isfinite(*v)) || IsNonFiniteText(n.Scalar())) {
      throw Error(name,
                  fmt::format("{} must be a finite number, found {}", key, QuoteForMessage(n.Scalar())));
    }
  } else if (n.IsMap()) {
    for (const auto& kv : n) {
      const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : "?";
      if (k == "source") continue;
      CheckFinite(kv.second, key.empty() ? k : key + "." + k, name);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) CheckFinite(n[i], fmt::format("{}[{}]", key, i), name);
  }
}

// The vehicle group: mass, arm length, drag, the CG and the inertia (each axis checked; the typed
// view holds the inertia once all three are known).
void ReadVehicleGroup(const Reader& r, const YAML::Node& v, VehicleParams* out_vehicle) {
  VehicleParams& vp = *out_vehicle;
  vp.mass = r.Optional(v, "vehicle", "mass", Sign::kPositive);
  vp.arm_length = r.Optional(v, "vehicle", "arm_length", Sign::kPositive);
  vp.drag = r.Optional(v, "vehicle", "drag", Sign::kNonNegative);
  if (const YAML::Node cg = v["cg"]; r.Map(cg, "vehicle.cg")) {
    Inertia c;  // three lengths, not moments: any sign
    for (const auto& kv : cg) {
      const std::string axis = r.Key(kv.first, "vehicle.cg");
      const double x = r.Number(kv.second, "vehicle.cg." + axis, Sign::kAny);
      if (axis == "x")
        c.Jxx = x;
      else if (axis == "y")
        c.Jyy = x;
      else if (axis == "z")
        c.Jzz = x;
      else
        r.Fail("vehicle.cg." + axis, "is not an axis (x, y or z)");
    }
    vp.cg = std::array<double, 3>{c.Jxx, c.Jyy, c.Jzz};
  }
  if (const YAML::Node j = v["inertia"]; r.Map(j, "vehicle.inertia")) {
    // A rig may have measured only some axes so far: each is checked; the typed view holds
    // the inertia once all three are known.
    for (const char* k : {"Jxx", "Jyy", "Jzz"}) r.Optional(j, "vehicle.inertia", k, Sign::kPositive);
    if (j["Jxx"] && j["Jyy"] && j["Jzz"]) vp.inertia = ReadInertia(r, j, "vehicle.inertia", Sign::kPositive);
    if (const YAML::Node s = j["std"]; r.Map(s, "vehicle.inertia.std")) {
      for (const char* k : {"Jxx", "Jyy", "Jzz"}) r.Optional(s, "vehicle.inertia.std", k, Sign::kNonNegative);
      if (s["Jxx"] && s["Jyy"] && s["Jzz"])
        vp.inertia_std = ReadInertia(r, s, "vehicle.inertia.std", Sign::kNonNegative);
    }
  }
}

void ReadRotor(const Reader& r, const YAML::Node& n, RotorParams* rotor) {
  rotor->K_f = r.Optional(n, "rotor", kThrustGain.c_str(), Sign::kPositive);
  rotor->tau_f = r.Optional(n, "rotor", kThrustLag.c_str(), Sign::kPositive);
  rotor->K_v = r.Optional(n, "rotor", "K_v", Sign::kPositive);
  rotor->K_omega = r.Optional(n, "rotor", "K_omega", Sign::kPositive);
  rotor->d = r.Optional(n, "rotor", kYawCoefficient.c_str(), Sign::kPositive);
  CheckStatistics(r, n, "rotor");
}

void ReadGyro(const Reader& r, const YAML::Node& g, Vehicle* vehicle) {
  Vehicle& out = *vehicle;
  if (const YAML::Node h = g["hover"]; r.Map(h, "gyro.hover")) {
    if (r.Map(h["roll"], "gyro.hover.roll"))
      out.gyro_hover.roll = ReadModel<GyroHover<>>(r, h["roll"], "gyro.hover.roll");
    if (r.Map(h["pitch"], "gyro.hover.pitch"))
      out.gyro_hover.pitch = ReadModel<GyroHover<>>(r, h["pitch"], "gyro.hover.pitch");
    if (r.Map(h["yaw_rate"], "gyro.hover.yaw_rate"))
      out.gyro_hover.yaw_rate = ReadModel<FirstOrderRate<>>(r, h["yaw_rate"], "gyro.hover.yaw_rate");
  }
  if (const YAML::Node c = g["cruise"]; r.Map(c, "gyro.cruise")) {
    if (r.Map(c["roll_rate"], "gyro.cruise.roll_rate"))
      out.gyro_cruise.roll_rate = ReadModel<FirstOrderRate<>>(r, c["roll_rate"], "gyro.cruise.roll_rate");
    if (r.Map(c["pitch_rate"], "gyro.cruise.pitch_rate"))
      out.gyro_cruise.pitch_rate = ReadModel<FirstOrderRate<>>(r, c["pitch_rate"], "gyro.cruise.pitch_rate");
    if (r.Map(c["yaw_rate"], "gyro.cruise.yaw_rate"))
      out.gyro_cruise.yaw_rate = ReadModel<FirstOrderRate<>>(r, c["yaw_rate"], "gyro.cruise.yaw_rate");
  }
}

// The trim: its inputs within -1..1, its attitude, and the other groups identify trim writes.
TrimParams ReadTrim(const Reader& r, const YAML::Node& t, const std::string& name) {
  TrimParams tp;
  if (const YAML::Node i = t["inputs"]; r.Map(i, "trim.inputs")) {
    tp.ua = r.Optional(i, "trim.inputs", "ua", Sign::kAny).value_or(0);
    tp.ue = r.Optional(i, "trim.inputs", "ue", Sign::kAny).value_or(0);
    tp.uth = r.Optional(i, "trim.inputs", "uth", Sign::kAny).value_or(0);
    tp.ur = r.Optional(i, "trim.inputs", "ur", Sign::kAny).value_or(0);
  }
  if (const YAML::Node a = t["attitude"]; r.Map(a, "trim.attitude")) {
    tp.phi = r.Optional(a, "trim.attitude", "phi", Sign::kAny).value_or(0);
    tp.theta = r.Optional(a, "trim.attitude", "theta", Sign::kAny).value_or(0);
    tp.psi = r.Optional(a, "trim.attitude", "psi", Sign::kAny).value_or(0);
  }
  // The other groups identify trim writes: maps of numbers, each checked.
  for (const char* group : {"rates", "velocity", "acceleration", "motors", "std"}) {
    const std::string g = std::string("trim.") + group;
    if (const YAML::Node m = t[group]; r.Map(m, g)) {
      for (const auto& kv : m) r.Number(kv.second, g + "." + r.Key(kv.first, g), Sign::kAny);
    }
  }
  for (const double* v : {&tp.ua, &tp.ue, &tp.uth, &tp.ur}) {
    if (std::abs(*v) > 1) throw Error(name, fmt::format("trim.inputs must lie in -1..1, found {}", *v));
  }
  return tp;
}

ServoParams ReadServo(const Reader& r, const YAML::Node& s, const std::string& name) {
  ServoParams sp;
  if (const YAML::Node ch = s["channels"]; r.Map(ch, "servo.channels")) {
    std::set<int> used;
    for (const auto& kv : ch) {
      const std::string input = r.Key(kv.first, "servo.channels");
      const std::string key = "servo.channels." + input;
      const double v = r.Number(kv.second, key, Sign::kNonNegative);
      if (v != std::floor(v) || v > 23)
        r.Fail(key, fmt::format("must be a servo output 0..23, found {}", r.Describe(kv.second)));
      if (!used.insert(static_cast<int>(v)).second) r.Fail(key, fmt::format("uses output {} twice", v));
      sp.channels[input] = static_cast<int>(v);
    }
  }
  if (const YAML::Node p = s["pulse_us"]; r.Map(p, "servo.pulse_us")) {
    sp.pulse_min_us = r.Optional(p, "servo.pulse_us", "min", Sign::kPositive).value_or(sp.pulse_min_us);
    sp.pulse_center_us =
        r.Optional(p, "servo.pulse_us", "center", Sign::kPositive).value_or(sp.pulse_center_us);
    sp.pulse_max_us = r.Optional(p, "servo.pulse_us", "max", Sign::kPositive).value_or(sp.pulse_max_us);
  }
  if (!(sp.pulse_min_us < sp.pulse_center_us && sp.pulse_center_us < sp.pulse_max_us) ||
      sp.pulse_min_us < 250 || sp.pulse_max_us > 2750) {
    throw Error(name, fmt::format("servo.pulse_us must satisfy 250 <= min < center < max <= 2750 us, found "
                                  "{} {} {}",
                                  sp.pulse_min_us, sp.pulse_center_us, sp.pulse_max_us));
  }
  return sp;
}

}  // namespace

Vehicle ReadVehicle(const YAML::Node& root, const std::string& name) {
  Reader r(name);
  Vehicle out;
  if (!root || root.IsNull()) throw Error(name, "empty vehicle file");
  if (!root.IsMap())
    throw Error(name, "a vehicle file is a YAML map of sections (format, vehicle, rotor, ...)");
  if (const YAML::Node f = root["format"]) {
    if (!f.IsScalar() || f.Scalar() != kFormat) {
      throw Error(name, fmt::format("format must be {}, found {}", kFormat, r.Describe(f)));
    }
  }
  CheckFinite(root, "", name);
  if (const YAML::Node v = root["vehicle"]; r.Map(v, "vehicle")) ReadVehicleGroup(r, v, &out.vehicle);
  if (const YAML::Node n = root["rotor"]; r.Map(n, "rotor")) ReadRotor(r, n, &out.rotor);
  if (const YAML::Node g = root["gyro"]; r.Map(g, "gyro")) ReadGyro(r, g, &out);
  if (const YAML::Node t = root["trim"]; r.Map(t, "trim")) out.trim = ReadTrim(r, t, name);
  if (const YAML::Node c = root["control"]; r.Map(c, "control")) {
    ReadLoops(r, c, "control", &out.control);
    if (const YAML::Node t = c["tuned"]; r.Map(t, "control.tuned"))
      ReadLoops(r, t, "control.tuned", &out.control.tuned);
  }
  if (const YAML::Node s = root["servo"]; r.Map(s, "servo")) out.servo = ReadServo(r, s, name);
  if (const YAML::Node p = root["process"]; r.Map(p, "process")) {
    for (const auto& kv : p) {
      const std::string key = "process." + r.Key(kv.first, "process");
      if (r.Map(kv.second, key)) out.processes[kv.first.Scalar()] = ReadProcess(r, kv.second, key);
    }
  }
  return out;
}

YAML::Node ParseYaml(const std::string& text, const std::string& name) {
  CheckUtf8(text, name);
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    StructureChecker check(name);
    while (parser.HandleNextDocument(check)) {
    }
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error(name, static_cast<std::size_t>(e.mark.line + 1), "not valid YAML: " + e.msg);
  }
}

YAML::Node LoadYamlFile(const std::string& path) {
  return ParseYaml(ReadWholeFile(path, kMaxSmallFileBytes), path);
}

YAML::Node FlowMap() {
  YAML::Node n(YAML::NodeType::Map);
  n.SetStyle(YAML::EmitterStyle::Flow);
  return n;
}

VehicleFile VehicleFile::Parse(const std::string& text, const std::string& name) {
  VehicleFile f;
  f.path = name;
  f.root = ParseYaml(text, name);
  f.params = ReadVehicle(f.root, name);
  return f;
}

VehicleFile VehicleFile::Load(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw Error(path, "no such vehicle file");
  if (S_ISDIR(st.st_mode)) throw Error(path, "is a folder, not a vehicle file");
  return Parse(ReadWholeFile(path, kMaxSmallFileBytes), path);
}

VehicleFile VehicleFile::LoadOrNew(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 && errno == ENOENT)
    return Parse(std::string("format: ") + kFormat + "\n", path);
  return Load(path);
}

double VehicleFile::Require(const std::optional<double>& v, const std::string& key,
                            const std::string& what_to_do) const {
  if (v) return *v;
  throw Error(path, key + " is missing" + (what_to_do.empty() ? "" : ": " + what_to_do));
}

YAML::Node NumberNode(double v) { return YAML::Node(FormatDouble(v)); }

void MergeNode(YAML::Node base, const YAML::Node& update) {
  for (const auto& kv : update) {
    const std::string key = kv.first.as<std::string>();
    if (kv.second.IsMap() && base[key] && base[key].IsMap()) {
      MergeNode(base[key], kv.second);
    } else {
      base[key] = YAML::Clone(kv.second);
    }
  }
}

std::string EmitVehicleYaml(const YAML::Node& root) {
  YAML::Emitter out;
  out.SetIndent(2);
  out << root;
  if (!out.good()) throw Error("cannot write the vehicle YAML: " + out.GetLastError());
  return std::string(out.c_str()) + "\n";
}

std::vector<std::string> SplitDottedKey(const std::string& dotted) {
  std::vector<std::string> parts;
  for (std::size_t a = 0; a <= dotted.size();) {
    const std::size_t b = std::min(dotted.find('.', a), dotted.size());
    parts.push_back(dotted.substr(a, b - a));
    a = b + 1;
  }
  return parts;
}

YAML::Node UpdateAt(const std::string& dotted, const YAML::Node& section) {
  YAML::Node up = section;
  const std::vector<std::string> parts = SplitDottedKey(dotted);
  for (auto it = parts.rbegin(); it != parts.rend(); ++it) {
    YAML::Node parent(YAML::NodeType::Map);
    parent[*it] = up;
    up.reset(parent);
  }
  return up;
}

namespace {

YAML::Node SourceNode(const FitSource& s) {
  YAML::Node n = FlowMap();
  n["log"] = s.log;
  n["t0"] = NumberNode(s.t0);
  n["t1"] = NumberNode(s.t1);
  return n;
}

YAML::Node SourcesNode(const std::vector<FitSource>& sources) {
  if (sources.size() == 1) return SourceNode(sources[0]);
  YAML::Node list(YAML::NodeType::Sequence);
  for (const FitSource& s : sources) list.push_back(SourceNode(s));
  return list;
}

double RoundedFit(double fit) { return std::round(fit * 100) / 100; }

// Every declared parameter of m (its delay only when with_delay) with its std when that is finite:
// the names come from the model's declaration (lib/model/models.h), in its order.
void PutModel(YAML::Node sec, YAML::Node* stds, const ProcessModel& m, const ProcessModel& sd,
              bool with_delay) {
  const std::vector<ParameterInfo> declared = DeclaredParameters(m);
  const std::vector<double> v = ParameterValues(m), s = ParameterValues(sd);
  for (std::size_t i = 0; i < declared.size(); ++i) {
    if (declared[i].role == ParameterRole::kDelay && !with_delay) continue;
    const std::string name(declared[i].name);
    sec[name] = NumberNode(v[i]);
    if (std::isfinite(s[i])) (*stds)[name] = NumberNode(s[i]);
  }
}

}  // namespace

YAML::Node GyroHoverSection(const GyroHover<>& m, const GyroHover<>& sd, const FitRecord& rec) {
  YAML::Node sec = FlowMap(), stds = FlowMap();
  PutModel(sec, &stds, m, sd, true);
  if (stds.size()) sec["std"] = stds;
  sec["fit"] = NumberNode(RoundedFit(rec.fit_percent));
  sec["source"] = SourcesNode(rec.sources);
  return sec;
}

YAML::Node FirstOrderRateSection(const FirstOrderRate<>& m, const FirstOrderRate<>& sd, bool with_delay,
                                 const FitRecord& rec) {
  YAML::Node sec = FlowMap(), stds = FlowMap();
  PutModel(sec, &stds, m, sd, with_delay);
  if (stds.size()) sec["std"] = stds;
  sec["fit"] = NumberNode(RoundedFit(rec.fit_percent));
  sec["source"] = SourcesNode(rec.sources);
  return sec;
}

YAML::Node ProcessSection(const ProcessModel& m, const ProcessModel& sd, bool with_delay,
                          const std::string& structure, const std::string& input, const std::string& output,
                          const FitRecord& rec) {
  YAML::Node sec(YAML::NodeType::Map), stds = FlowMap();
  sec["structure"] = structure;
  sec["input"] = input;
  sec["output"] = output;
  PutModel(sec, &stds, m, sd, with_delay);
  if (stds.size()) sec["std"] = stds;
  sec["fit"] = NumberNode(RoundedFit(rec.fit_percent));
  sec["source"] = SourcesNode(rec.sources);
  return sec;
}

YAML::Node RotorThrustKeys(const RotorThrust<>& m, const RotorThrust<>& sd, bool with_delay,
                           const FitRecord& rec) {
  YAML::Node sec(YAML::NodeType::Map), stds = FlowMap();
  PutModel(sec, &stds, m, sd, with_delay);
  if (stds.size()) sec["std"] = stds;
  sec["fit"]["thrust"] = NumberNode(RoundedFit(rec.fit_percent));
  sec["source"] = SourcesNode(rec.sources);
  return sec;
}

YAML::Node YawTorqueKeys(const YawTorque<>& m, const YawTorque<>& sd, const FitRecord& rec) {
  YAML::Node sec(YAML::NodeType::Map), stds = FlowMap();
  PutModel(sec, &stds, m, sd, false);
  if (stds.size()) sec["std"] = stds;
  sec["fit"]["yaw"] = NumberNode(RoundedFit(rec.fit_percent));
  sec["source_yaw"] = SourcesNode(rec.sources);
  return sec;
}

YAML::Node InertiaUpdate(const std::vector<AxisInertia>& axes) {
  YAML::Node up, j = FlowMap(), sd = FlowMap();
  for (const AxisInertia& a : axes) {
    j["J" + a.axis] = NumberNode(a.J);
    sd["J" + a.axis] = NumberNode(a.std);
  }
  up["vehicle"]["inertia"] = j;
  up["vehicle"]["inertia"]["std"] = sd;
  return up;
}

YAML::Node CgUpdate(const std::string& axis_u, double u, const std::string& axis_v, double v) {
  YAML::Node up, cg = FlowMap();
  cg[axis_u] = NumberNode(u);
  cg[axis_v] = NumberNode(v);
  up["vehicle"]["cg"] = cg;
  return up;
}

YAML::Node StaticRotorUpdate(const StaticRotor& m, const RotorParams& existing) {
  YAML::Node up, st(YAML::NodeType::Map);
  if (m.K_f) {
    st[kThrustGain] = NumberNode(*m.K_f);
    st["r2"]["thrust_input"] = NumberNode(*m.r2_thrust_input);
    if (!existing.K_f) up["rotor"][kThrustGain] = NumberNode(*m.K_f);  // a start for the flight's fit
  }
  if (m.K_omega) {
    st["K_omega"] = NumberNode(*m.K_omega);
    st["K_v"] = NumberNode(*m.K_v);
    st["r2"]["thrust_omega2"] = NumberNode(*m.r2_thrust_omega2);
    st["r2"]["omega_input"] = NumberNode(*m.r2_omega_input);
    up["rotor"]["K_omega"] = NumberNode(*m.K_omega);
    up["rotor"]["K_v"] = NumberNode(*m.K_v);
  }
  if (m.tau_f) {
    st[kThrustLag] = NumberNode(*m.tau_f);
    st["std"][kThrustLag] = NumberNode(*m.tau_f_std);
    if (!existing.tau_f) up["rotor"][kThrustLag] = NumberNode(*m.tau_f);
  }
  up["rotor"]["static"] = st;
  return up;
}

YAML::Node TrimSection(const std::map<std::string, double>& mean, const std::map<std::string, double>& sd,
                       const FitSource& source) {
  YAML::Node trim(YAML::NodeType::Map);
  const auto group = [&](const char* name, std::initializer_list<const char*> keys) {
    YAML::Node g = FlowMap();
    for (const char* k : keys) {
      if (mean.count(k)) g[k] = NumberNode(mean.at(k));
    }
    if (g.size()) trim[name] = g;
  };
  group("inputs", {"ua", "ue", "uth", "ur"});
  group("attitude", {"phi", "theta", "psi"});
  group("rates", {"p", "q", "r"});
  group("velocity", {"u", "v", "w"});
  group("acceleration", {"acx", "acy", "acz"});
  group("motors", {"m1", "m2", "m3", "m4"});
  YAML::Node s = FlowMap();
  for (const auto& [k, v] : sd) s[k] = NumberNode(v);
  trim["std"] = s;
  trim["source"] = SourceNode(source);
  return trim;
}

void MergeIntoVehicleFile(const std::string& path, const YAML::Node& update,
                          const std::vector<std::string>& replace) {
  // Nothing non-finite is ever written, whatever computed it (named by its key).
  CheckFinite(update, "", path);
  // The whole read-merge-replace under one lock: concurrent runs on one file serialise.
  const FileLock lock(path);
  YAML::Node root;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    root = VehicleFile::Load(path).root;
  } else {
    root = YAML::Node(YAML::NodeType::Map);
    root["format"] = kFormat;
  }
  if (!update.IsMap()) throw Error(path, "internal: a vehicle update must be a map of sections");
  for (const std::string& dotted : replace) {
    // Replaced in place (so it keeps its position among its siblings) by the update's section,
    // or removed when the update has none.
    const std::vector<std::string> parts = SplitDottedKey(dotted);
    YAML::Node parent = root, from = update;
    bool found = true;
    for (std::size_t i = 0; i + 1 < parts.size() && found; ++i) {
      found = parent[parts[i]] && parent[parts[i]].IsMap();
      if (found) parent.reset(parent[parts[i]]);
      if (from.IsMap() && from[parts[i]]) {
        from.reset(from[parts[i]]);
      } else {
        from = YAML::Node();
      }
    }
    const std::string& key = parts.back();
    if (!found || !parent.IsMap() || !parent[key]) continue;
    if (from.IsMap() && from[key]) {
      parent[key] = YAML::Clone(from[key]);
    } else {
      parent.remove(key);
    }
  }
  MergeNode(root, update);
  const std::string text = EmitVehicleYaml(root);
  // Check what we are about to write by reading it back: never write a file we cannot read.
  VehicleFile::Parse(text, path);
  WriteFileAtomically(path, text);
}

}  // namespace crossid
