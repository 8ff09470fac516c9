// The verdict on a fit's regimes (issue 28): each experiment's irregular stretches
// (Experiment::irregular, preprocess/regimes.h) sized by the share of the fit's residual they hold.
// A body rate at the gyro's full scale (a crash) is always a problem: its readings are not the
// vehicle's rate. Saturated motors and an idle input are a problem when together they hold more than
// kRegimeShareBar of an experiment's residual energy (outside its crashes) and their residual per
// sample is more than kRegimeDensityBar times the rest's (the model does not hold there), and a
// warning naming them otherwise (a few punch-outs in a freestyle flight, a stick left centred,
// whose residual is the flight's noise, are left in, as a pilot leaves them). Every message names the
// stretches and the longest range free of the disqualifying ones, as `--range` takes it.
#pragma once

#include <vector>

#include "fit/estimator.h"

namespace crossid {

inline constexpr double kRegimeShareBar = 0.10;
inline constexpr double kRegimeDensityBar = 3.0;

/// The problems (appended; a message names the experiment when there are several) and warnings (each
/// naming its log) of `experiments`' irregular stretches, given each experiment's simulated output
/// (FitResult::simulated, same lengths as their y).
void JudgeRegimes(const std::vector<Experiment>& experiments,
                  const std::vector<std::vector<double>>& simulated, std::vector<FitProblem>* problems,
                  std::vector<FitWarning>* warnings);

}  // namespace crossid
