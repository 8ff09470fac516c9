// A periodic loop on absolute deadlines (CLOCK_MONOTONIC): each tick sleeps until start + k
// periods, so the loop keeps its rate whatever each tick's work took (the INS replay and the
// hardware-in-the-loop simulation run on it).
#pragma once

namespace crossid {

class DeadlineTicker {
 public:
  /// Starts the clock now; ticks every 1 / rate_hz seconds (rate_hz > 0).
  explicit DeadlineTicker(double rate_hz);

  /// Seconds since the start.
  double Now() const;

  /// Sleeps until the next deadline, but never past `stop_after_s` seconds from the start when
  /// that is > 0. Returns true when the deadline had already passed (the tick was late).
  bool SleepUntilNext(double stop_after_s = 0);

  /// When the last SleepUntilNext returned (the start before the first), seconds since the start.
  double last_wake() const { return last_wake_; }

 private:
  double start_ = 0;  // CLOCK_MONOTONIC seconds
  double period_ = 0;
  long long ticks_ = 0;
  double last_wake_ = 0;
};

}  // namespace crossid
