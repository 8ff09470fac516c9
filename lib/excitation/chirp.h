// Excitation profiles for the pilot's sweeps (thesis section 3.3.2.2, eq. 3.21).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>

#include "dataset/dataset.h"

namespace crossid {

struct ChirpOptions {
  double f0_hz = 0.2;        ///< start frequency
  double f1_hz = 2.0;        ///< end frequency
  double duration_s = 30;    ///< one sweep, dwell included
  double amplitude = 0.1;    ///< A_chirp, normalised input units
  double rate_hz = 50;       ///< sample rate of the profile
  int dwell_cycles = 0;      ///< whole cycles at f0 before the sweep ("two long-period sinusoids first")
  bool logarithmic = false;  ///< exponential sweep instead of eq. 3.21's linear one
  double fade_s = 0;         ///< raised-cosine fade in and out of each sweep
  double wander = 0;         ///< relative amplitude wander, e.g. 0.15 for +-15 % (section 3.3.2.2)
  std::uint64_t seed = 1;    ///< seed of the wander
  int repeat = 1;            ///< sweeps in the profile
  double gap_s = 0;          ///< hover (u = 0) before, between and after sweeps

  /// False with a reason for nonsense: f1 <= f0, f0 <= 0, a duration not longer than the
  /// dwell, a rate below 2 f1, fades longer than half a sweep, ... The reason is in the
  /// profile's own terms; `field` receives the member that is wrong ("f1_hz"), for the caller to
  /// name its option.
  bool IsValid(std::string* why, std::string* field = nullptr) const;
  /// Time of the dwell (dwell_cycles / f0).
  double DwellTime() const { return dwell_cycles > 0 ? dwell_cycles / f0_hz : 0.0; }
  /// Sweep rate k of eq. 3.21 (Hz/s): (f1 - f0) / (duration - dwell).
  double SweepRate() const { return (f1_hz - f0_hz) / (duration_s - DwellTime()); }
};

/// Phase (rad) and instantaneous frequency (Hz) of one sweep at time tau since its start:
/// dwell at f0, then eq. 3.21: u = A sin(2 pi (f0 + k/2 t) t), f = f0 + k t (linear), or
/// f = f0 (f1/f0)^(t/T) (logarithmic).
void ChirpPhase(const ChirpOptions& o, double tau, double* phase, double* freq_hz);

/// The profile as a crossid log with columns `t u` and its settings as metadata
/// (chirp_f0, chirp_f1, ...; rate_hz). Throws crossid::Error when !IsValid().
Dataset MakeChirp(const ChirpOptions& options);

/// The ArduPilot SystemID mode (ArduCopter mode 25) parameters that fly the sweep of `options` on
/// SID_AXIS `axis` (1 to 19: 10 is mixer roll): SID_F_START_HZ f0, SID_F_STOP_HZ f1, SID_T_REC the
/// sweep's duration, SID_MAGNITUDE the amplitude, SID_T_FADE_IN / OUT the fade. ArduPilot holds
/// its start frequency for two cycles, then sweeps exponentially (Tischler's recommended sweep),
/// not linearly as eq. 3.21: the band, duration and amplitude are the profile's. Empty with a
/// reason in `why` when ArduPilot cannot fly it (no dwell, a fixed 2-cycle one; repeats; the two
/// start cycles and the fades longer than the sweep; the axis outside 1..19; a stop frequency at or
/// above the loop's Nyquist frequency, `loop_rate_hz` / 2 (SCHED_LOOP_RATE, 400 Hz by default); a
/// mixer axis' magnitude, a fraction of the mixer's range, above 1).
std::vector<std::pair<std::string, double>> SystemIdParameters(const ChirpOptions& options, int axis,
                                                               std::string* why, double loop_rate_hz = 400);

/// Reads a profile's settings back from its metadata (for `simulate --profile` and
/// `chirp --fit --profile`). Throws crossid::Error naming the file when one is missing.
ChirpOptions ChirpOptionsFromMetadata(const Dataset& profile);

/// The band a log's input was designed to excite, from its metadata: an ArduPilot SystemID sweep's
/// (`sid_f_start_hz`, `sid_f_stop_hz`: SID_F_START_HZ and SID_F_STOP_HZ, which `crossid import
/// --systemid` writes) or a crossid chirp profile's (`chirp_f0`, `chirp_f1`); none when it says
/// neither (or not two positive, increasing frequencies).
std::optional<std::pair<double, double>> ExcitationBand(const Metadata& metadata);

}  // namespace crossid
