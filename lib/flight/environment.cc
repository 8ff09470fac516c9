#include "flight/environment.h"

#include <cmath>
#include <numbers>

namespace crossid {

Eigen::Vector3d Wind::Step(double dt) {
  if (o_.gust_std > 0) {
    const double a = std::exp(-dt / o_.gust_time);
    const double s = o_.gust_std * std::sqrt(1 - a * a);
    for (int i = 0; i < 3; ++i) gust_(i) = a * gust_(i) + s * (i == 2 ? 0.5 : 1.0) * n_(rng_);
  }
  return o_.mean + gust_;
}

Sensors::Sensors(const SensorOptions& o, std::uint64_t seed) : o_(o), rng_(seed) {
  for (int i = 0; i < 3; ++i) {
    angle_bias_(i) = o_.noiseless ? 0 : o_.angle_bias * n_(rng_);
    rate_bias_(i) = o_.noiseless ? 0 : o_.rate_bias * n_(rng_);
    accel_bias_(i) = o_.noiseless ? 0 : o_.accel_bias * n_(rng_);
    vibration_phase_(i) = 2.0 * std::numbers::pi * i / 3.0;
  }
}

Measurement Sensors::Sample(const VehicleState& truth, double dt) {
  Measurement m;
  m.s = truth;
  m.baro_alt = -truth.pos(2);
  m.gps_alt = -truth.pos(2);
  if (!o_.noiseless) {
    for (int i = 0; i < 3; ++i) {
      gps_walk_(i) += o_.gps_drift * std::sqrt(dt) * n_(rng_);
      m.s.eul(i) += angle_bias_(i) + o_.angle_noise * n_(rng_);
      m.s.rate(i) += rate_bias_(i) + o_.rate_noise * n_(rng_);
      m.s.accel(i) += accel_bias_(i) + o_.accel_noise * n_(rng_);
      m.s.pos(i) += gps_walk_(i) + o_.gps_noise * n_(rng_);
      m.s.vel_ned(i) += o_.velocity_noise * n_(rng_);
      m.s.vel_body(i) += o_.velocity_noise * n_(rng_);
    }
    m.baro_alt += o_.baro_noise * n_(rng_);
    m.gps_alt = -m.s.pos(2);
    if (o_.accel_vibration > 0) {
      // Amplitude sqrt(2) rms; the phase a random walk of 2 rad/sqrt(s) (a band of about 0.3 Hz).
      for (int i = 0; i < 3; ++i) {
        vibration_phase_(i) += 2.0 * std::sqrt(dt) * n_(rng_);
        m.s.accel(i) += std::sqrt(2.0) * o_.accel_vibration *
                        std::sin(2.0 * std::numbers::pi * o_.vibration_hz * time_ + vibration_phase_(i));
      }
    }
  }
  time_ += dt;
  pipe_.push_back(m);
  while (static_cast<int>(pipe_.size()) > o_.latency_samples + 1) pipe_.pop_front();
  return pipe_.front();
}

}  // namespace crossid
