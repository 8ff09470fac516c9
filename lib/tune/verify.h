// A tune verified in the flight core, not only on paper (issue 30): the tuned gains fly the loop's
// sweep in the simulator with the identified parameters (attitude-sweep or position-sweep: a
// logarithmic sweep added to the loop's controller output, sensors and wind on), the loop's margins
// are measured on that flight as `crossid margins` measures them on any flight (the loop broken at
// the plant's input, L = -H(d -> controller output) / H(d -> plant input), composite windows) and
// compared with the design's prediction within the measurement's random error.
#pragma once

#include <string>

#include "flight/simulator.h"
#include "frequency/margins.h"
#include "tune/autopilot_loops.h"
#include "tune/loop_responses.h"

namespace crossid {

struct FlightCheckOptions {
  GyroMode mode = GyroMode::kCruise;
  PlantKind plant = PlantKind::kGyro;
  double rate_hz = 50;
  std::uint64_t seed = 1;
  double min_coherence = 0.6;
};

struct FlightCheck {
  std::string scenario;  ///< "attitude-sweep --loop pitch"
  LoopMargins measured, predicted;
  bool agree = false;
  std::string why;  ///< what disagrees (or the figures compared)
  bool diverged = false;
};

/// Flies the loop's sweep with `gains` (every loop's, SI) and compares the measured margins with
/// `predicted`: the crossover within 3 of its random errors and 10 %, the phase margin within 3
/// random errors and 5 degrees, the gain margin (where both have one in the coherent band) within 3
/// random errors and 2 dB.
/// The sweep's amplitude: five times the command's predicted noise (`command_noise_rms`), so that the
/// injection stands above what the loop's sensors put into the command, within 0.05 .. 0.25 of the
/// loop's output limit.
FlightCheck CheckInFlightCore(const VehicleFile& vehicle, const ControlGains& gains, AutopilotLoop loop,
                              const LoopFigures& predicted, const FlightCheckOptions& options);

/// The loop broken at the plant's input measured on a flight: the controller's output `u` and the
/// plant's input `v` = u + injection (composite windows up to `f_max_hz`).
FrequencyResponseEstimate MeasureLoopAtPlantInput(std::span<const double> u, std::span<const double> v,
                                                  double rate_hz, double f_max_hz);

/// A position hold in wind flown with `gains`: its maximum and rms position error (m).
struct HoldScore {
  double max_m = 0, rms_m = 0;
  bool diverged = false;
  std::vector<double> t, north_m, east_m;  ///< the INS's position about the reference, every 0.1 s
  /// The share of the autopilot's ticks at which a roll or pitch PID's output sits at its +-0.5 limit.
  double saturated = 0;
};
HoldScore FlyPositionHold(const VehicleFile& vehicle, const ControlGains& gains, GyroMode mode,
                          PlantKind plant, std::uint64_t seed, double wind_ms = 1.5);

/// `vehicle` flying `gains`: its control.tuned gains replaced (in memory).
VehicleFile WithGains(const VehicleFile& vehicle, const ControlGains& gains);

}  // namespace crossid
