#include "common/ticker.h"

#include <time.h>

#include <cerrno>
#include <cmath>

namespace crossid {
namespace {

double MonotonicSeconds() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

void SleepUntil(double t) {
  timespec wake{};
  const double whole = std::floor(t);
  wake.tv_sec = static_cast<time_t>(whole);
  wake.tv_nsec = std::min(999999999L, static_cast<long>(std::lround((t - whole) * 1e9)));
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
    // A signal (SIGINT ends replay cleanly) wakes us: the caller's loop checks its flag.
    return;
  }
}

}  // namespace

DeadlineTicker::DeadlineTicker(double rate_hz) : start_(MonotonicSeconds()), period_(1.0 / rate_hz) {}

double DeadlineTicker::Now() const { return MonotonicSeconds() - start_; }

bool DeadlineTicker::SleepUntilNext(double stop_after_s) {
  ++ticks_;
  double deadline = static_cast<double>(ticks_) * period_;  // absolute: no drift from late ticks
  const bool late = Now() > deadline;
  if (stop_after_s > 0) deadline = std::min(deadline, stop_after_s);
  SleepUntil(start_ + deadline);
  last_wake_ = Now();
  return late;
}

}  // namespace crossid
