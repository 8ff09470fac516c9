// A firmware's rate loop as a tuning problem, and the tune written back for the firmware (issue 30):
// ArduPilot's AC_PID, Betaflight 4.2's PID and PX4's rate controller (lib/controller, the models the
// closed-loop identification and the replays use) with an identified process model as the plant.
//
// The loop is linear in the gains the tune moves (P, I, D; every filter, rate and feed-forward as the
// log's parameters set them), so its responses are sums of the firmware's own linearised controller
// with one gain at 1 and the others at 0 (controller/loop.h's Linearised of the firmware's step): one
// description of each controller, the firmware's. The feed-forward the log flies is a fixed fourth
// term. The command's noise is the gyro's (white, `rate_noise` rad/s rms) through the controller.
//
// Each firmware's parameters, from its sources:
//   ArduPilot (AC_PID, AC_AttitudeControl_Multi): ATC_RAT_{RLL,PIT,YAW}_{P,I,D,FF,D_FF,IMAX,FLTT,FLTE,FLTD}
//     in the units the controller uses (the mixer's -1..1 per rad/s); a .param file of NAME,VALUE lines
//     (Mission Planner's and MAVProxy's format), values as float32 stores them.
//   PX4 (mc_rate_control, RateControl.cpp): MC_{ROLL,PITCH,YAW}RATE_{P,I,D,FF,K}, MC_{RR,PR,YR}_INT_LIM;
//     QGroundControl's parameter file: "vehicle<TAB>component<TAB>NAME<TAB>VALUE<TAB>type", type 9 (float).
//   Betaflight 4.2 (pid.c, its CLI): p_roll, i_roll, d_roll, f_roll, d_min_roll (and _pitch, _yaw), the
//     integers the PID scales (PTERM_SCALE 0.032029, ITERM_SCALE 0.244381, DTERM_SCALE 0.000529 to the
//     PID sum / 1000 per deg/s); "set NAME = VALUE" lines for the CLI. The tuned D is the D at its base:
//     d_min where d_min is on (0 < d_min < D; the boost to D keeps its ratio), D otherwise.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "controller/ardupilot_rate.h"
#include "controller/betaflight_rate.h"
#include "controller/px4_rate.h"
#include "dataset/dataset.h"
#include "model/models.h"
#include "tune/design.h"

namespace crossid {

enum class Firmware { kArduPilot, kBetaflight, kPx4 };
const char* FirmwareName(Firmware f);
/// "ardupilot", "betaflight", "px4"; throws crossid::Error otherwise.
Firmware ParseFirmware(const std::string& name);

using FirmwareParameters = std::vector<std::pair<std::string, double>>;

/// One axis's rate loop as its firmware runs it, from a log's parameters.
struct FirmwareRateLoop {
  Firmware firmware = Firmware::kArduPilot;
  int axis = 0;                ///< 0 roll, 1 pitch, 2 yaw
  double h = 0;                ///< the interval the loop's model runs at, s
  bool attitude_loop = false;  ///< the reference an attitude target: the attitude P in front (ArduPilot, PX4)
  std::vector<double> start;   ///< P, I, D as the log flies them (firmware units; Betaflight's D at its base)
  double output_limit = 1;     ///< the command's range, +-
  std::string source;          ///< the log
  std::string description;     ///< the controller as the log flies it, one line
  // The firmware's whole configuration from the log (what the gains are substituted into).
  ArduPilotRateGains ardupilot;
  Px4RateGains px4;
  FirmwareParameters parameters;  ///< ArduPilot's / PX4's from the log's header
  BetaflightRateConfig betaflight;
  double mixer_throttle = 0.5, rc_throttle = 1500;  ///< Betaflight's operating point (TPA, dynamic lowpass)

  /// The loop with P, I, D replaced (`feed_forward` false: every feed-forward term at 0 too).
  LinearLoopController Controller(const std::vector<double>& pid, bool feed_forward = true) const;
  /// The firmware's parameters that carry P, I, D for this axis, with `pid` (Betaflight's rounded to its
  /// integers, its D boost kept in ratio), in the firmware's names.
  FirmwareParameters Export(const std::vector<double>& pid) const;
  /// The loop the firmware flies after `exported` is loaded on top of the log's configuration (the
  /// round trip: the parameters read back through the firmware's own reader of them).
  LinearLoopController ReadBack(const FirmwareParameters& exported) const;
};

/// The rate loop of `axis` the log carries (ArduPilot's ATC_ parameters, Betaflight 4.2's header or PX4's
/// MC_ parameters, as crossid import keeps them), at the log's interval `h` (PX4 at its gyro's rate where
/// that is a whole number of loops a sample, as the closed-loop fit runs it). Throws crossid::Error naming
/// the log when it carries none.
FirmwareRateLoop FirmwareRateLoopOf(const Dataset& log, int axis, double h, bool attitude_loop = false);

/// The tuning problem: the loop around `plant` (its parameters' standard deviations `plant_std`, in
/// ParameterNames' order), the gyro's noise `rate_noise` (rad/s rms).
TuneProblem FirmwareTuneProblem(const FirmwareRateLoop& loop, const ProcessModel& plant,
                                const std::vector<double>& plant_std, double rate_noise,
                                const std::string& name);

/// A white-noise level of a logged rate: the rms of its first differences over sqrt 2 (the motion's
/// own increments at the log's rate are far below a gyro's noise; an upper bound otherwise).
double WhiteNoiseLevel(std::span<const double> x);

/// The firmware's file: ArduPilot .param (NAME,VALUE), PX4's QGroundControl parameter file, Betaflight
/// CLI (set NAME = VALUE). `comment` goes on the first lines in the format's comment syntax.
std::string FirmwareFile(Firmware f, const FirmwareParameters& p, const std::string& comment);
/// Its lines read back. Throws crossid::Error "NAME:LINE: ..." for a line that is none of the format's.
FirmwareParameters ParseFirmwareFile(Firmware f, const std::string& text, const std::string& name);

}  // namespace crossid
