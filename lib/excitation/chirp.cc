#include "excitation/chirp.h"

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/error.h"
#include "common/limits.h"
#include "common/numbers.h"

namespace crossid {
namespace {}

bool ChirpOptions::IsValid(std::string* why, std::string* field) const {
  auto fail = [&](const char* f, std::string m) {
    if (why) *why = std::move(m);
    if (field) *field = f;
    return false;
  };
  for (auto [name, v] :
       {std::pair{"f0_hz", f0_hz}, std::pair{"f1_hz", f1_hz}, std::pair{"duration_s", duration_s},
        std::pair{"amplitude", amplitude}, std::pair{"rate_hz", rate_hz}, std::pair{"fade_s", fade_s},
        std::pair{"wander", wander}, std::pair{"gap_s", gap_s}}) {
    if (!std::isfinite(v)) return fail(name, "chirp settings must be finite numbers");
  }
  // In eq. 3.21's terms: f0 the start, f1 the end frequency, T the duration.
  if (f0_hz < 0) return fail("f0_hz", fmt::format("the start frequency f0 must be >= 0 Hz, found {}", f0_hz));
  if (!(f1_hz > f0_hz)) {
    return fail("f1_hz", fmt::format("the end frequency f1 ({} Hz) must be above f0 ({} Hz): a sweep rises",
                                     f1_hz, f0_hz));
  }
  if (logarithmic && !(f0_hz > 0))
    return fail("f0_hz", "a logarithmic sweep needs a start frequency f0 above 0 Hz");
  if (dwell_cycles < 0) return fail("dwell_cycles", "the dwell must be a whole number of cycles >= 0");
  if (dwell_cycles > 0 && !(f0_hz > 0)) return fail("f0_hz", "a dwell at f0 needs f0 above 0 Hz");
  if (!(duration_s > 0))
    return fail("duration_s", fmt::format("the duration must be positive, found {}", duration_s));
  if (!(duration_s > DwellTime())) {
    return fail("duration_s",
                fmt::format("the duration {} s is not longer than the dwell ({} cycles at {} Hz = {} s)",
                            duration_s, dwell_cycles, f0_hz, DwellTime()));
  }
  if (!(amplitude > 0))
    return fail("amplitude", fmt::format("the amplitude must be positive, found {}", amplitude));
  if (!(rate_hz >= 2 * f1_hz)) {
    return fail("rate_hz",
                fmt::format("the sample rate {} Hz is below twice f1 ({} Hz): the sweep's top would alias",
                            rate_hz, 2 * f1_hz));
  }
  if (fade_s < 0 || 2 * fade_s > duration_s)
    return fail("fade_s", "the fade must be between 0 and half the duration");
  if (wander < 0 || wander >= 1)
    return fail("wander", fmt::format("the wander must be in [0, 1), found {}", wander));
  if (repeat < 1) return fail("repeat", "the sweep must be flown at least once");
  if (gap_s < 0) return fail("gap_s", "the gap between sweeps must be >= 0 s");
  // The profile's length is checked before anything is allocated.
  std::string grid_why;
  if (GridSamples(gap_s + repeat * (duration_s + gap_s), rate_hz, 2, &grid_why) == 0) {
    return fail("duration_s", "the profile is too long: " + grid_why);
  }
  return true;
}

void ChirpPhase(const ChirpOptions& o, double tau, double* phase, double* freq) {
  const double td = o.DwellTime();
  if (tau < td) {
    *phase = 2 * std::numbers::pi * o.f0_hz * tau;
    *freq = o.f0_hz;
    return;
  }
  const double t = tau - td;
  const double dwell_phase =
      2 * std::numbers::pi * o.dwell_cycles;  // whole cycles: the sweep starts at phase 0
  if (o.logarithmic) {
    const double T = o.duration_s - td;
    const double ratio = o.f1_hz / o.f0_hz;
    const double lr = std::log(ratio);
    *phase = dwell_phase + 2 * std::numbers::pi * o.f0_hz * T / lr * (std::pow(ratio, t / T) - 1.0);
    *freq = o.f0_hz * std::pow(ratio, t / T);
  } else {
    const double k = o.SweepRate();
    *phase = dwell_phase + 2 * std::numbers::pi * (o.f0_hz + 0.5 * k * t) * t;  // eq. 3.21
    *freq = o.f0_hz + k * t;
  }
}

Dataset MakeChirp(const ChirpOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw Error(why);
  const double dt = 1.0 / o.rate_hz;
  const double period = o.duration_s + o.gap_s;
  const double total = o.gap_s + o.repeat * period;
  const auto n = static_cast<std::size_t>(std::floor(total / dt + 1e-9)) + 1;
  // Amplitude wander: a smooth random multiplier 1 + wander w(t), |w| <= 1, made of a few
  // slow sinusoids with seeded phases (periods 3-20 s, as a pilot's hand drifts).
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  struct Wave {
    double f, ph;
  };
  std::vector<Wave> waves;
  for (int i = 0; i < 4; ++i) waves.push_back({0.05 + 0.28 * uni(rng), 2 * std::numbers::pi * uni(rng)});
  Dataset d("chirp");
  d.mutable_t().resize(n);
  std::vector<double> u(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    d.mutable_t()[i] = t;
    const double rel = t - o.gap_s;
    if (rel < 0) continue;
    const int which = static_cast<int>(std::floor(rel / period));
    if (which >= o.repeat) continue;
    const double tau = rel - which * period;
    if (tau > o.duration_s) continue;  // the hover gap after a sweep
    double ph, f;
    ChirpPhase(o, tau, &ph, &f);
    double amp = o.amplitude;
    if (o.fade_s > 0) {
      const double edge = std::min(tau, o.duration_s - tau);
      if (edge < o.fade_s) amp *= 0.5 - 0.5 * std::cos(std::numbers::pi * edge / o.fade_s);
    }
    if (o.wander > 0) {
      double w = 0;
      for (const Wave& wv : waves) w += std::sin(2 * std::numbers::pi * wv.f * t + wv.ph);
      amp *= 1.0 + o.wander * w / static_cast<double>(waves.size());
    }
    u[i] = amp * std::sin(ph);
  }
  d.AddChannel("u", std::move(u));
  auto& m = d.metadata();
  m.Set("rate_hz", FormatDouble(o.rate_hz));
  m.Set("note", fmt::format("{} chirp {}-{} Hz, amplitude {}", o.logarithmic ? "logarithmic" : "linear",
                            FormatDouble(o.f0_hz), FormatDouble(o.f1_hz), FormatDouble(o.amplitude)));
  m.Set("chirp_kind", o.logarithmic ? "log" : "linear");
  m.Set("chirp_f0", FormatDouble(o.f0_hz));
  m.Set("chirp_f1", FormatDouble(o.f1_hz));
  m.Set("chirp_duration", FormatDouble(o.duration_s));
  m.Set("chirp_amplitude", FormatDouble(o.amplitude));
  m.Set("chirp_dwell", std::to_string(o.dwell_cycles));
  m.Set("chirp_fade", FormatDouble(o.fade_s));
  m.Set("chirp_wander", FormatDouble(o.wander));
  m.Set("chirp_seed", std::to_string(o.seed));
  m.Set("chirp_repeat", std::to_string(o.repeat));
  m.Set("chirp_gap", FormatDouble(o.gap_s));
  return d;
}

ChirpOptions ChirpOptionsFromMetadata(const Dataset& p) {
  const std::string where = p.source().empty() ? "profile" : p.source();
  auto num = [&](const char* key) {
    const std::string* v = p.metadata().Find(key);
    if (!v) throw Error(where, fmt::format("not a crossid chirp profile: no {} metadata", key));
    const auto x = ParseDouble(*v);
    if (!x || std::isnan(*x)) throw Error(where, fmt::format("{} must be a number, found \"{}\"", key, *v));
    return *x;
  };
  ChirpOptions o;
  o.f0_hz = num("chirp_f0");
  o.f1_hz = num("chirp_f1");
  o.duration_s = num("chirp_duration");
  o.amplitude = num("chirp_amplitude");
  o.rate_hz = p.NominalRate();
  o.dwell_cycles = static_cast<int>(num("chirp_dwell"));
  o.fade_s = num("chirp_fade");
  o.wander = num("chirp_wander");
  o.seed = static_cast<std::uint64_t>(num("chirp_seed"));
  o.repeat = static_cast<int>(num("chirp_repeat"));
  o.gap_s = num("chirp_gap");
  const std::string* kind = p.metadata().Find("chirp_kind");
  o.logarithmic = kind && *kind == "log";
  std::string why;
  if (!o.IsValid(&why)) throw Error(where, "profile settings: " + why);
  return o;
}

std::vector<std::pair<std::string, double>> SystemIdParameters(const ChirpOptions& o, int axis,
                                                               std::string* why, double loop_rate_hz) {
  std::string reason;
  if (!o.IsValid(&reason)) {
    *why = reason;
    return {};
  }
  if (axis < 1 || axis > 19) {
    *why = fmt::format("SID_AXIS must be 1 to 19 (10 is mixer roll, 7 rate roll), found {}", axis);
    return {};
  }
  if (!(loop_rate_hz > 0) || !std::isfinite(loop_rate_hz)) {
    *why = fmt::format("the loop rate must be a positive number of Hz, found {:g}", loop_rate_hz);
    return {};
  }
  // The sweep is sampled at the loop's rate: at or above its Nyquist frequency it aliases (issue 31).
  if (o.f1_hz >= loop_rate_hz / 2) {
    *why = fmt::format(
        "the stop frequency {:g} Hz is at or above the {:g} Hz loop's Nyquist frequency {:g} Hz: the sweep "
        "would alias (lower --f1, or give the vehicle's SCHED_LOOP_RATE as --loop-rate)",
        o.f1_hz, loop_rate_hz, loop_rate_hz / 2);
    return {};
  }
  // SID_AXIS 10-13 sweep the mixer's input, whose range is -1..1 (thrust 0..1): a magnitude over 1
  // saturates it the whole sweep.
  if (axis >= 10 && axis <= 13 && o.amplitude > 1) {
    *why = fmt::format(
        "SID_AXIS {} sweeps the mixer, whose input spans -1..1: a magnitude of {:g} ({:g} % of it) saturates "
        "it "
        "(mixer sweeps are flown at 0.05-0.2)",
        axis, o.amplitude, 100 * o.amplitude);
    return {};
  }
  if (o.repeat != 1 || o.gap_s != 0) {
    *why = "ArduPilot flies one sweep per SystemID engagement: give no --repeat or --gap";
    return {};
  }
  if (o.dwell_cycles != 0) {
    *why = "ArduPilot holds the start frequency for two cycles of its own: give no --dwell";
    return {};
  }
  if (2.0 / o.f0_hz + 2 * o.fade_s >= o.duration_s) {
    *why = fmt::format(
        "ArduPilot's two cycles at the start frequency ({:g} s) and the fades ({:g} s each) leave no time to "
        "sweep "
        "in {:g} s: lengthen --duration or raise --f0",
        2.0 / o.f0_hz, o.fade_s, o.duration_s);
    return {};
  }
  return {{"SID_AXIS", axis},          {"SID_MAGNITUDE", o.amplitude}, {"SID_F_START_HZ", o.f0_hz},
          {"SID_F_STOP_HZ", o.f1_hz},  {"SID_T_FADE_IN", o.fade_s},    {"SID_T_REC", o.duration_s},
          {"SID_T_FADE_OUT", o.fade_s}};
}

std::optional<std::pair<double, double>> ExcitationBand(const Metadata& m) {
  for (const auto& [lo, hi] :
       {std::pair{"sid_f_start_hz", "sid_f_stop_hz"}, std::pair{"chirp_f0", "chirp_f1"}}) {
    const std::string *a = m.Find(lo), *b = m.Find(hi);
    if (!a || !b) continue;
    const auto f0 = ParseDouble(*a), f1 = ParseDouble(*b);
    if (f0 && f1 && *f0 > 0 && *f1 > *f0 && std::isfinite(*f1)) return std::pair{*f0, *f1};
  }
  return std::nullopt;
}

}  // namespace crossid
