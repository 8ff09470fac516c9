// Writes a seeded synthetic identification log for the CLI tests and the benchmarks:
//   make_synthetic_log MODEL OUT [--duration S] [--rate HZ] [--noise X] [--seed N] [--delay S] [--tau S]
// MODEL: hover-roll | cruise-roll | hover-yaw | thrust | yaw | hover (a quiet hover) |
// closed-loop-roll (the cruise roll rate, eq. 3.27, under a proportional rate controller from a
// swept setpoint sp_p, with a coloured torque disturbance the controller answers: ua is the
// controller's output, held over each sample).
// The process models are integrated with RK4 at 1 kHz on a pilot-like chirp (tests/unit/
// synthetic.h), every default column is written, the unexcited ones at the hover trim.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <string>

#include "../unit/synthetic.h"
#include "log/log_writer.h"
#include "model/models.h"

using namespace crossid;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: make_synthetic_log MODEL OUT [--duration S] [--rate HZ] [--noise X] [--seed N] "
                 "[--delay S] [--tau S]\n");
    return 2;
  }
  const std::string model = argv[1], out = argv[2];
  double duration = 100, rate = 50, noise = -1, delay = 0, tau = 0.033855;
  std::uint64_t seed = 1;
  for (int i = 3; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--duration")
      duration = std::atof(argv[i + 1]);
    else if (k == "--rate")
      rate = std::atof(argv[i + 1]);
    else if (k == "--noise")
      noise = std::atof(argv[i + 1]);
    else if (k == "--delay")
      delay = std::atof(argv[i + 1]);  // cruise-roll: the rate's delay behind the stick, s
    else if (k == "--tau")
      tau = std::atof(argv[i + 1]);  // cruise-roll: its time constant, s (eq. 3.27's 33.9 ms by default)
    else if (k == "--seed")
      seed = std::strtoull(argv[i + 1], nullptr, 10);
  }
  test::SweepInput in;
  in.lead = 5;
  in.duration = duration - 10;
  const std::size_t n = static_cast<std::size_t>(duration * rate) + 1;
  std::string input = "ua", output = "phi", mode = "hover";
  Experiment e;
  if (model == "hover-roll" || model == "hover") {
    e = test::HoverRollFlight(rate, duration, noise < 0 ? 0.01 : noise, seed, model == "hover" ? 0.0 : 0.1);
  } else if (model == "cruise-roll") {
    e = test::CruiseRollFlight(rate, duration, noise < 0 ? 0.03 : noise, seed, delay, tau);
    input = "ua";
    output = "p";
    mode = "cruise";
  } else if (model == "hover-yaw") {
    Eigen::Matrix<double, 1, 1> A, B1;
    FirstOrderRate<>{-4.8121, 0.37029, 0.0}.StateSpace(&A, &B1);
    Eigen::Matrix<double, 1, Eigen::Dynamic> B = B1;
    in.offset = -0.013;
    in.f1 = 1.5;
    e = test::Synthesize<1>(A, B, in, nullptr, 0, rate, duration, noise < 0 ? 0.03 : noise, seed,
                            Eigen::Matrix<double, 1, 1>(0.0), 0.0);
    input = "ur";
    output = "r";
    mode = "hover";
  } else if (model == "closed-loop-roll") {
    // p' = (K ua - p) / tau + d, ua = Kp (sp_p - p_measured) at each sample; d low-passed white noise
    // (1 Hz), 1 ms integration steps.
    const double K = -2.3167, tau = 0.033855, Kp = -0.8, sigma = noise < 0 ? 0.02 : noise;
    in.offset = 0;
    in.amplitude = 0.5;
    in.f1 = 8.0;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g(0.0, 1.0);
    const double h = 1.0 / rate;
    const int sub = std::max(1, static_cast<int>(std::lround(h / 1e-3)));
    const double dt = h / sub, a = std::exp(-2 * 3.14159265358979 * 1.0 * dt);
    double x = 0, dist = 0;
    e.h = h;
    for (std::size_t k = 0; k < n; ++k) {
      const double tk = static_cast<double>(k) * h, ym = x + sigma * g(rng), r = in(tk);
      const double u = Kp * (r - ym);
      e.w.Mutable().push_back(r);  // the setpoint, written as sp_p
      e.u.Mutable().push_back(u);
      e.y.Mutable().push_back(ym);
      for (int j = 0; j < sub; ++j) {
        dist = a * dist + std::sqrt(1 - a * a) * 8.0 * g(rng);
        x += dt * ((K * u - x) / tau + dist);
      }
    }
    input = "ua";
    output = "p";
    mode = "cruise";
  } else {
    std::fprintf(stderr, "unknown model %s\n", model.c_str());
    return 2;
  }
  Dataset d(out);
  d.metadata().Set("rate_hz", std::to_string(static_cast<int>(rate)));
  d.metadata().Set("gyro_mode", mode);
  d.metadata().Set("note", "synthetic " + model + " flight (tests/tools/make_synthetic_log.cc), seed " +
                               std::to_string(seed));
  for (std::size_t k = 0; k < n && k < e.y.size(); ++k)
    d.mutable_t().push_back(static_cast<double>(k) / rate);
  const std::size_t m = d.size();
  const std::map<std::string, double> trim = {
      {"ua", 0.066},     {"ue", 0.066},    {"uth", 0.18}, {"ur", -0.013}, {"phi", -0.0381},
      {"theta", 0.0035}, {"psi", -0.0288}, {"z", -2.3},   {"m1", 0.18},   {"m2", 0.18},
      {"m3", 0.18},      {"m4", 0.18},     {"mode", 0}};
  for (const char* c : {"x",   "y",   "z",   "u",  "v",  "w",   "phi", "theta", "psi", "p",  "q",  "r",
                        "acx", "acy", "acz", "ua", "ue", "uth", "ur",  "m1",    "m2",  "m3", "m4", "mode"}) {
    std::vector<double> v(m, trim.count(c) ? trim.at(c) : 0.0);
    if (c == input) v.assign(e.u.begin(), e.u.begin() + static_cast<std::ptrdiff_t>(m));
    if (c == output) v.assign(e.y.begin(), e.y.begin() + static_cast<std::ptrdiff_t>(m));
    d.AddChannel(c, v);
  }
  if (model == "closed-loop-roll") d.AddChannel("sp_p", e.w.Sub(0, m));
  WriteLogFile(d, out);
  return 0;
}
