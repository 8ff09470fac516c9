#include "controller/thesis_autopilot.h"

#include <fmt/format.h>

#include <utility>

namespace crossid {
namespace {

// x = [attitude, the last rate, integral, the last reference].
class ThesisLoop : public LoopStep {
 public:
  ThesisLoop(double kp, double ki, double kd, double sign, double h)
      : kp_(kp), ki_(ki), kd_(kd), sign_(sign), h_(h) {}
  int states() const override { return 4; }
  int free_states() const override { return 2; }
  std::vector<std::string> free_state_names() const override { return {"integrator0", "attitude0"}; }
  // The state before sample 0 that the first step turns into: the attitude `free[1]` at sample 0, the
  // reference's rate 0 (Autopilot::Update's first step differences nothing), the integral `free[0]`
  // before that step's increment.
  void Start(double r0, double y0, const double* free, double* x) const override {
    x[0] = free[1] - h_ * y0;  // the step adds h (y0 + last) / 2 = h y0
    x[1] = y0;
    x[2] = free[0];
    x[3] = r0;
  }
  double Step(double* x, double r, double y) const override {
    x[0] += h_ * 0.5 * (y + x[1]);
    x[1] = y;
    const double e = r - x[0];
    const double reference_rate = (r - x[3]) / h_;
    x[3] = r;
    x[2] += ki_ * e * h_;
    return sign_ * (kp_ * e + kd_ * (reference_rate - y) + x[2]);
  }

 private:
  double kp_, ki_, kd_, sign_, h_;
};

}  // namespace

LinearLoopController ThesisAttitudeLoop(double kp, double ki, double kd, double sign, double h,
                                        const std::string& description) {
  const ThesisLoop loop(kp, ki, kd, sign < 0 ? -1.0 : 1.0, h);
  return Linearised(loop, h, description);
}

}  // namespace crossid
