// The tune's report (crossid tune --report DIR): for each loop, the broken loop's Bode figure and the
// reference and disturbance step responses before and after, each with the band the uncertainty
// box's corners span, the figures' table and the flight core's verification (docs/tune.md).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "tune/design.h"
#include "tune/verify.h"

namespace crossid {

struct TuneReportLoop {
  TuneOutcome outcome;
  TuneProblem problem;  ///< to draw the corners' responses
  std::optional<FlightCheck> check;
};

/// Writes DIR/index.html and DIR/tune_<loop>_bode, _step figures. Creates DIR. Returns false with
/// `message` when gnuplot could not draw (the page and the figures' data written anyway).
bool WriteTuneReport(const std::string& dir, const std::string& vehicle_path,
                     const std::vector<TuneReportLoop>& loops, const TuneTargets& targets,
                     const std::optional<HoldScore>& hold_before, const std::optional<HoldScore>& hold_after,
                     std::string* message);

}  // namespace crossid
