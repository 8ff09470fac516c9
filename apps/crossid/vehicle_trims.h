// The vehicle file's trim section as channel -> value, for --detrend trim.
#pragma once

#include <map>
#include <string>

#include "vehicle/vehicle_file.h"

namespace crossid::cli {

/// Trims of the gyro inputs and the attitude (Table 3.4); empty when the file has none.
inline std::map<std::string, double> TrimMap(const Vehicle& v) {
  std::map<std::string, double> m;
  if (!v.trim) return m;
  const TrimParams& t = *v.trim;
  m = {{"ua", t.ua},   {"ue", t.ue},       {"uth", t.uth}, {"ur", t.ur},
       {"phi", t.phi}, {"theta", t.theta}, {"psi", t.psi}};
  return m;
}

}  // namespace crossid::cli
