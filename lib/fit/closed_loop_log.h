// A closed-loop record from a crossid log (fit/closed_loop.h): the loop's signals by their channel
// names, and the log's own controller (ArduPilot's AC_PID from the `ap_ATC_...` header lines crossid
// import keeps). What `identify process --closed-loop`, `validate --closed-loop` and `margins --model`
// share.
#pragma once

#include <optional>
#include <string>

#include "controller/ardupilot_rate.h"
#include "controller/betaflight_rate.h"
#include "dataset/dataset.h"
#include "fit/closed_loop.h"
#include "fit/experiments.h"

namespace crossid {

/// The body axis (0 roll, 1 pitch, 2 yaw) of a process model's channels: the mixer's command (ctl_roll,
/// ...) or the body rate (p, sid_p, ...); -1 for neither.
int ProcessAxis(const std::string& input, const std::string& output);
/// An attitude target (ref_phi, ref_theta, ref_psi): a loop reference that closes the attitude loop.
bool IsAttitudeTarget(const std::string& channel);
/// Whether the log is an ArduPilot SystemID sweep of `axis`'s mixer (SID_AXIS 10, 11, 12, as the
/// import's `systemid` line says), whose chirp (sid_targ) is added to the rate controller's command.
bool MixerSweepOf(const Metadata& md, int axis);

/// The loop's signals: the reference and the injection ("" for none).
struct ClosedLoopSignals {
  std::string setpoint, injection;
  bool attitude_loop() const { return IsAttitudeTarget(setpoint); }
};
/// The signals of `spec`'s axis on this log: `setpoint` as given or the axis's rate target (sp_p, sp_q,
/// sp_r); `injection` as given ("none": none) or sid_targ on a SystemID sweep of the axis's mixer.
/// Throws crossid::Error when the channels' axis is not known, or a signal is the model's input or
/// output.
ClosedLoopSignals ClosedLoopSignalsOf(const Dataset& log, const ModelSpec& spec,
                                      const std::optional<std::string>& setpoint,
                                      const std::optional<std::string>& injection);

/// The channels a closed-loop record of `spec` reads of a log (ChannelsRead's, the setpoint as given or
/// the axis's rate target, the injection as given or sid_targ, and the throttles Betaflight's operating
/// point reads): a log read with only these (LogReadOptions::columns) gives the same record. Names the
/// log lacks are left for the caller to report.
std::vector<std::string> ClosedLoopChannelsRead(const ModelSpec& spec, const ExperimentOptions& options,
                                                const std::optional<std::string>& setpoint,
                                                const std::optional<std::string>& injection);

/// The record: MakeExperiment's, with the reference and injection cut and shifted as its input.
ClosedLoopExperiment MakeClosedLoopExperiment(const Dataset& log, const ModelSpec& spec,
                                              const ExperimentOptions& options, const ClosedLoopSignals& s);

/// The median of a channel's finite samples, `fallback` when the log lacks it or has none (the
/// operating point of Betaflight's TPA and dynamic lowpass: the flight's median throttles).
double MedianOf(const Dataset& log, const char* channel, double fallback);

/// The ArduPilot rate controller of `axis` the log carries (its `ap_ATC_...` header lines). Throws
/// crossid::Error naming the log when it has no ATC_RAT_ gains for the axis.
ArduPilotRateGains LogRateGains(const Dataset& log, int axis);
/// The rate controller of `spec`'s axis the log carries, as the closed-loop fit takes it: ArduPilot's
/// AC_PID at interval h (the log's; with the attitude loop when the setpoint is an attitude target), or
/// Betaflight 4.2's PID at its PID rate from the header lines crossid import keeps (`bf_...`), TPA and
/// the dynamic D-term lowpass at the flight's median throttles (BetaflightRateLoop). Throws
/// crossid::Error naming the log when it carries neither, or for Betaflight's level modes.
LinearLoopController LogLoopController(const Dataset& log, const ModelSpec& spec, double h,
                                       const ClosedLoopSignals& s);

}  // namespace crossid
