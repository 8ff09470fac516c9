// Drift of a vehicle's identified parameters from flight to flight (docs/fleet.md): control charts on
// each vehicle's series, an EWMA chart and a two-sided CUSUM, their limits from the estimates' own
// standard deviations, the series' flight-to-flight scatter and the fleet's.
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace crossid::fleet {

struct TrendPoint {
  std::string date, log;
  double value = 0;
  double std = 0;  ///< the estimate's own (corrected) standard deviation
};

struct TrendOptions {
  std::size_t baseline = 5;              ///< the first flights, whose mean is the reference level
  double ewma_lambda = 0.2;              ///< the EWMA's weight of the newest flight
  double ewma_limit = 5.0;               ///< L: the EWMA's limits at +-L of its own standard deviation
  double cusum_k = 1.5;                  ///< the CUSUM's allowance, in sigma
  double cusum_h = 6.0;                  ///< the CUSUM's decision interval, in sigma
  std::size_t min_flights = 8;           ///< fewer: the series is charted but raises no alarm
  std::size_t min_scatter_flights = 10;  ///< fewer: no scatter of its own (the fleet's and its std)
};

struct TrendSeries {
  std::string vehicle, parameter;
  std::vector<TrendPoint> points;            ///< by date
  double level = 0;                          ///< the baseline's mean
  double sigma = 0;                          ///< the flight-to-flight standard deviation the charts use
  double sigma_own = 0;                      ///< the median of the estimates' own std
  double sigma_scatter = 0;                  ///< the series' (median successive difference / 0.954)
  double sigma_fleet = 0;                    ///< the fleet's relative scatter times this level
  std::vector<double> ewma, ewma_limit;      ///< EWMA and its half-width about `level`, per flight
  std::vector<double> cusum_up, cusum_down;  ///< in sigma
  std::optional<std::size_t> alarm;          ///< the flight at which the drift became significant
  bool too_few = false;                      ///< fewer flights than TrendOptions::min_flights: no alarm
  std::string alarm_by;                      ///< "ewma", "cusum" or "ewma+cusum"
  std::size_t change_from = 0;  ///< the first flight of the run that raised the alarm (the CUSUM's)
  double shift_sigma = 0;       ///< the last EWMA's distance from the level, in sigma
  double shift_percent = 0;     ///< the same in percent of the level
};

/// One chart per (vehicle, parameter); `series` maps them to their points in flight order.
std::vector<TrendSeries> AnalyseTrends(
    const std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>>& series,
    const TrendOptions& options = {});

}  // namespace crossid::fleet
