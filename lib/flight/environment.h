// Wind and sensors of the simulated flight, all seeded.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <deque>
#include <random>

#include "flight/gyro_plant.h"

namespace crossid {

/// Mean wind plus gusts: per axis a first-order Gauss-Markov process (the low-altitude Dryden
/// spectrum's first-order form) of standard deviation `gust_std` and correlation time
/// `gust_time` (s); vertical gusts at half the horizontal strength.
struct WindOptions {
  Eigen::Vector3d mean{0, 0, 0};  ///< NED, m/s
  double gust_std = 0;            ///< m/s
  double gust_time = 3.0;         ///< s
};

class Wind {
 public:
  Wind(const WindOptions& o, std::uint64_t seed) : o_(o), rng_(seed) {}
  /// Advances by dt and returns the wind (NED, m/s).
  Eigen::Vector3d Step(double dt);

 private:
  WindOptions o_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
  Eigen::Vector3d gust_{0, 0, 0};
};

/// The INS as the avionics read it every 20 ms (thesis section 2.3.3): noise, a constant bias
/// per channel, and a latency of whole samples; GPS position noise and a slow random-walk drift.
struct SensorOptions {
  double angle_noise = 0.003;  ///< rad
  double angle_bias = 0.002;   ///< rad, the std of each channel's constant bias
  double rate_noise = 0.01;    ///< rad/s
  double rate_bias = 0.002;    ///< rad/s
  double accel_noise = 0.15;   ///< m/s^2
  double accel_bias = 0.02;    ///< m/s^2
  /// Vibration of the accelerometer (rotors, frame): on each axis a sinusoid of this rms at
  /// vibration_hz whose phase wanders (a narrow band, not a line), sampled at the loop rate and so
  /// aliased when above its Nyquist frequency. 0: none.
  double accel_vibration = 0;    ///< m/s^2 rms
  double vibration_hz = 87;      ///< about 5200 rpm
  double gps_noise = 0.15;       ///< m
  double gps_drift = 0.01;       ///< m/sqrt(s), random walk of the position error
  double velocity_noise = 0.05;  ///< m/s
  double baro_noise = 0.1;       ///< m
  int latency_samples = 0;       ///< measurement delay in control periods (the INS stamps its samples)
  bool noiseless = false;        ///< true: perfect sensors (tests)
};

struct Measurement {
  VehicleState s;
  double baro_alt = 0, gps_alt = 0;
};

class Sensors {
 public:
  Sensors(const SensorOptions& o, std::uint64_t seed);
  /// Samples the true state (once per control period dt) and returns what the INS reports now.
  Measurement Sample(const VehicleState& truth, double dt);

 private:
  SensorOptions o_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
  Eigen::Vector3d angle_bias_, rate_bias_, accel_bias_, gps_walk_{0, 0, 0}, vibration_phase_{0, 0, 0};
  double time_ = 0;
  std::deque<Measurement> pipe_;
};

}  // namespace crossid
