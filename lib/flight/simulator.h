// The flight core's simulator: a plant (the gyro-in-the-loop models, or the full model driven
// by a gyro emulation), the INS, the wind, a pilot and the autopilot, stepped at the 50 Hz of
// the avionics, written as a crossid log (docs/flight-core.md).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "dataset/dataset.h"
#include "excitation/chirp.h"
#include "flight/control.h"
#include "flight/environment.h"
#include "flight/full_model.h"
#include "flight/gyro_plant.h"
#include "vehicle/vehicle_file.h"

namespace crossid {

enum class Scenario {
  kTrimHover,
  kChirpRoll,
  kChirpPitch,
  kChirpYaw,
  kChirpThrottle,
  kAttitudeRegulation,
  kAttitudeTracking,
  kAttitudeSweep,
  kPositionHold,
  kPositionSweep,
};

/// "trim-hover", "chirp-roll", ...; throws crossid::Error listing the names otherwise.
Scenario ParseScenario(const std::string& name);
std::string ScenarioName(Scenario s);

enum class PlantKind { kGyro, kFull };

/// The longest simulated flight (about 40 columns of doubles each: 640 MB) and the fastest
/// avionics loop the simulator runs.
inline constexpr std::size_t kMaxSimSamples = 2'000'000;
inline constexpr double kMaxSimRateHz = 2000;

/// The gyro emulation that drives the full model: rate (cruise) or angle + rate (hover)
/// stabilisation loops and the cross mixer, run at every integration substep.
struct GyroEmulationGains {
  double rate_roll = 0.05, rate_pitch = 0.05, rate_yaw = 0.5;  ///< mixer units per rad/s of rate error
  double angle = 3.0;                                          ///< hover mode: rad/s of rate per rad
};

struct SimOptions {
  Scenario scenario = Scenario::kTrimHover;
  GyroMode gyro_mode = GyroMode::kHover;
  PlantKind plant = PlantKind::kGyro;
  double duration = 0;  ///< s; 0 = the scenario's own length
  double rate_hz = 50;  ///< the avionics' loop (20 ms)
  std::uint64_t seed = 1;
  WindOptions wind;  ///< set by DefaultWind unless given
  SensorOptions sensors;
  bool tuned_gains = true;              ///< false: Table 4.1 as printed, position loops included
  std::optional<ChirpOptions> profile;  ///< the pilot flies this profile ...
  std::string profile_axis;             ///< ... on this input (ua, ue, uth, ur)
  GyroEmulationGains emulation;
  double field_radius = 8.0;  ///< m: the pilot corrects only beyond this
  /// The loop a sweep scenario measures: attitude-sweep roll (default), pitch or heading (the sweep
  /// added to ctl_ua, ctl_ue or ctl_ur); position-sweep x (default) or y (added to the position
  /// loop's north or east acceleration command, ctl_an or ctl_ae).
  std::string sweep_loop;
  /// The sweep's amplitude (normalised input, or m/s^2 for a position loop); 0: 0.05 (1 m/s^2).
  double sweep_amplitude = 0;
  /// Hardware in the loop: called once per control tick with the inputs just decided (after the
  /// controllers ran); it sends them to the servos and waits for the tick's absolute deadline,
  /// reporting the tick's period and compute time (s) and whether the deadline was missed. The
  /// log then has loop_dt, loop_compute and loop_missed columns.
  std::function<void(std::size_t tick, const GyroInputs& u, double* period, double* compute, bool* missed)>
      tick_hook;
};

/// The wind of the thesis's outdoor flights: 1.5 m/s mean from the south-west, 0.6 m/s gusts.
WindOptions DefaultWind();

/// What a closed-loop scenario achieved (for the tests and the summary line).
struct SimSummary {
  double duration = 0;
  double period_jitter_rms = 0, period_max = 0, compute_max = 0;  ///< HIL loop timing, s
  std::size_t missed_deadlines = 0;
  double max_attitude_error_deg = 0, rms_attitude_error_deg = 0;  ///< autopilot phases
  double max_position_error_m = 0, rms_position_error_m = 0;
  double max_tilt_deg = 0;
  bool diverged = false;
};

struct SimResult {
  Dataset log;
  SimSummary summary;
};

/// The plant parameters and constants from a vehicle file (its gyro, rotor, trim sections).
/// Throws crossid::Error naming the missing key.
GyroPlantParams GyroParamsFromVehicle(const VehicleFile& v);
FullModelConstants FullConstantsFromVehicle(const VehicleFile& v);

/// Flies the scenario. Deterministic for a given seed.
SimResult Simulate(const VehicleFile& vehicle, const SimOptions& options);

/// The full model with its gyro emulation, as a plant with the gyro plant's interface.
class FullPlant {
 public:
  FullPlant(const FullModelConstants& c, const GyroPlantParams& gyro, GyroMode mode,
            const GyroEmulationGains& g);
  void Reset(const Eigen::Vector3d& pos, double psi);
  void Step(const GyroInputs& in, double dt, const Eigen::Vector3d& wind, double max_substep = 0.005,
            const GyroPlant::InputSignal& signal = nullptr);
  const VehicleState& state() const { return out_; }
  const FullState<double>& x() const { return x_; }
  /// The motor inputs the gyro emulation gives now for the inputs `in` (what a PWM board logs).
  Eigen::Vector4d MotorsNow(const GyroInputs& in) const;

 private:
  Eigen::Vector4d Emulate(const FullState<double>& x, const GyroInputs& in) const;
  FullModelConstants c_;
  GyroPlantParams gp_;
  GyroMode mode_;
  GyroEmulationGains g_;
  FullState<double> x_;
  double t_ = 0;
  VehicleState out_;
};

}  // namespace crossid
