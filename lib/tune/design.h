// The robust design of one loop's gains against targets a user states (issue 30): a phase margin, a
// gain margin, a sensitivity peak and the command's noise (and, when asked, an overshoot and a
// crossover) that hold on every corner of the plant's uncertainty box (its parameters at +-sigma
// standard deviations, an unmodelled delay added to the upper corner), checked after on Monte Carlo
// draws from the same spread.
//
// Within the targets the design takes the most integral action (Astrom, Panagopoulos and Hagglund's
// MIGO, 1998: maximise ki under a robustness bound; the best rejection of a load disturbance), by
// Ceres' Levenberg-Marquardt on the gains' logarithms with the targets as hinge residuals (zero where
// a target holds) and a weak 1 / ki; the crossover kept in the search range (below its end: a
// cascade's loops apart) or where asked. Starts spread over the range; the feasible solution with
// the largest ki wins, and the targets with the least room at it are the ones that bind.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tune/loop_responses.h"

namespace crossid {

struct TuneTargets {
  double phase_margin_deg = 45;
  double gain_margin_db = 6;
  double max_sensitivity_db = 6;  ///< 20 log10 max |S| (6 dB: Ms 2)
  double crossover_hz = NAN;      ///< fixed; NaN: the highest the targets allow in the search range
  double min_disturbance_bandwidth_hz = NAN;  ///< |S| through -3 dB at or above this, on every corner
  double max_overshoot_percent = 25;          ///< of the reference step on every corner (NaN: no bound)
  /// The command's rms from the sensors' noise, as a fraction of the loop's output limit, on every
  /// corner (actuator use: 0.1 leaves nine tenths of the range to the loop's work).
  double max_command_noise = 0.1;
  double command_noise_limit = NAN;  ///< Tune sets it: max_command_noise times the loop's output limit
  double sigma = 3;                  ///< the uncertainty box: estimate +- sigma standard deviations
  int monte_carlo = 200;             ///< draws for the check after the design
};

/// One loop to tune.
struct TuneProblem {
  std::string name;                     ///< "roll", "x", ...
  std::vector<std::string> gain_names;  ///< "kp", "kd", "ki"
  std::vector<double> start;            ///< the gains flown now (the "before")
  std::vector<bool> free;               ///< the gains the design moves (others kept as in start)
  int proportional = 0, derivative = 1, integral = 2;  ///< the PID's gains' indices (-1: none)
  std::vector<std::string> plant_names;
  std::vector<double> plant, plant_std;  ///< the estimate and its standard deviations (0: exact)
  std::vector<double> plant_min;         ///< each parameter's lowest physical value (a delay's 0)
  std::vector<double> plant_extra;       ///< added on its upper corner (an unmodelled delay), >= 0
  /// A plant sample from its parameters, named for messages.
  std::function<LoopSample(const std::vector<double>& plant, const std::string& name)> make;
  double f_min_hz = 0.01, f_max_hz = 1;  ///< the crossover's search range
  double output_limit = 1;               ///< the controller's output limit (its units)
  std::string f_max_reason;              ///< why the range ends there (said when it binds)
};

/// The worst of each figure over a set of samples, and where.
struct WorstFigures {
  int samples = 0, met = 0;  ///< how many, and how many meet every target
  double phase_margin_deg = NAN, gain_margin_db = NAN, max_sensitivity_db = NAN;
  double overshoot_percent = NAN, noise_gain_db = NAN, command_noise = NAN, crossover_min_hz = NAN,
         crossover_max_hz = NAN;
  std::string phase_margin_at, gain_margin_at, max_sensitivity_at;
  bool all_stable = true;
};

struct TuneOutcome {
  std::string name;
  std::vector<std::string> gain_names;
  std::vector<double> before_gains, gains;
  LoopFigures before, after;               ///< at the estimate, with the time responses
  WorstFigures before_worst, after_worst;  ///< over the uncertainty box's corners
  WorstFigures monte_carlo;                ///< the design's gains on Monte Carlo draws
  bool met = false;
  std::string binding;               ///< what stops a higher crossover (or why the asked one fails)
  std::vector<std::string> reasons;  ///< why the targets are not met, when not
  double crossover_target_hz = NAN;  ///< the design's crossover at the estimate
  std::string objective;             ///< the gain maximised (ki: MIGO)
  int solves = 0;                    ///< Ceres problems solved
  std::vector<std::string> corner_names;
};

/// Throws crossid::Error for a problem that cannot be posed (no free gain, a start without a
/// crossover-capable gain, mismatched sizes). Targets that cannot be met are an outcome (met false,
/// reasons), not an error.
TuneOutcome Tune(const TuneProblem& problem, const TuneTargets& targets, std::uint64_t seed = 1);

/// The design's plant samples: the estimate first, then the uncertainty box's corners.
std::vector<LoopSample> UncertaintySamples(const TuneProblem& problem, double sigma);

/// Whether `f` meets the targets (to the design's tolerance), and if not the first reason.
bool MeetsTargets(const LoopFigures& f, const TuneTargets& t, std::string* why = nullptr);

}  // namespace crossid
