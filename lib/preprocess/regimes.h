// Whether a stretch of flight is the one regime a linear model describes (issue 28): the stretches a
// pilot would cut before identifying, found from the signals themselves.
//
//   - full scale: a body rate (p, q or r, rad/s) at 90 % of its sensor's full scale or beyond (a
//     MEMS rate gyro's is 2000 deg/s on Betaflight, PX4 and ArduPilot alike): a crash or tumble,
//     where the readings are no longer the vehicle's rate and the vehicle no longer flies;
//   - motor limit: a motor (m1..m4, -1..1 as every importer writes them) within 2 % of its maximum
//     for three samples or more: the mixer cannot deliver what the controller asks, so the input is
//     not what the vehicle receives;
//   - idle: the input still (its 1 s moving standard deviation below 1 % of its whole record's) for
//     2 s or more: nothing to identify from, and on the ground or with the throttle cut, not the
//     flying vehicle's response.
//
// Finding a stretch is not a verdict: the estimator sizes each by the share of the fit's residual it
// holds (fit/regime_verdict.h), as the residual tests are sized.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace crossid {

struct IrregularStretch {
  enum class Kind { kFullScale, kMotorLimit, kIdle };
  Kind kind = Kind::kFullScale;
  std::size_t begin = 0, end = 0;  ///< samples [begin, end) of the record
  std::string channel;             ///< the rate's, a motor's or the input's name
  double peak = 0;                 ///< the largest |value| (full scale, motor) or the still input's std
};

/// What a kind is, for messages: "at the gyro's full scale (a crash or tumble)", ...
const char* Describe(IrregularStretch::Kind k);

struct RegimeSignals {
  double h = 0;                   ///< sample interval, s
  std::span<const double> input;  ///< empty: no idle check
  std::string input_name;         ///< for messages; empty: "input"
  /// The body rates (p, q, r in rad/s, when the log has them) and their sensor's full scale: a
  /// crash shows on every axis, whichever the model's output is.
  std::vector<std::span<const double>> rates;
  std::vector<std::string> rate_names;
  double rate_full_scale = 0;  ///< rad/s (kGyroFullScale); 0: no full-scale check
  /// The motors over the same samples (m1..m4, -1..1), when the log has them.
  std::vector<std::span<const double>> motors;
  std::vector<std::string> motor_names;
};

/// 2000 deg/s in rad/s: the full scale rate gyros are run at on Betaflight, PX4 and ArduPilot.
inline constexpr double kGyroFullScale = 34.906585039886593;

/// The record's irregular stretches, in time order within each kind (full scale, motor limit, idle).
/// A full-scale stretch reaches back 0.25 s before its first sample at full scale and on 0.5 s after
/// its last (the crash's onset and its aftermath), to the record's end when within 1 s of it; motor
/// stretches closer than 0.1 s are joined.
std::vector<IrregularStretch> FindIrregularStretches(const RegimeSignals& s);

/// The longest run of samples [begin, end) of a record of n samples that meets none of `cut`.
std::pair<std::size_t, std::size_t> LongestClearRun(std::size_t n, const std::vector<IrregularStretch>& cut);

}  // namespace crossid
