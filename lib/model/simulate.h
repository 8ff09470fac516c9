// A model's response from rest to an input sampled on a uniform grid: what a user's simulation of
// an identified model is (the Python module's Model.simulate, docs/python.md). The fit's own
// simulations (lib/fit) estimate initial states and offsets; this one starts every state at zero.
#pragma once

#include <span>
#include <vector>

#include "model/models.h"

namespace crossid {

/// y[k] for inputs u[k] at t = k h, every state zero at t = 0 and the input zero before it. Between
/// samples the input is linear (first-order hold) or held (`zero_order_hold`), as the estimator takes
/// it; the model's delay shifts the input by linear interpolation between samples. `w` is the yaw
/// model's second input (p q, eq. 3.23), empty for every other model. Throws std::invalid_argument
/// for h <= 0 or a `w` of the wrong size.
std::vector<double> SimulateFromRest(const ProcessModel& m, std::span<const double> u, double h,
                                     std::span<const double> w = {}, bool zero_order_hold = false);

}  // namespace crossid
