// Real flight logs in: PX4 ULog, the CSV files PX4's ulog2csv writes, and the CSV Betaflight's
// blackbox_decode writes, mapped onto crossid channels with SI units (docs/import.md).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "dataset/dataset.h"

namespace crossid {

enum class ImportProfile { kAuto, kPx4, kBetaflight };

struct ImportOptions {
  ImportProfile profile = ImportProfile::kAuto;
  double rate_hz = 0;  ///< the common time base; 0: the rate-setpoint (or gyro) topic's own rate
  /// Betaflight's motorOutput range (the decoder's header gives it; its CSV does not).
  double bf_motor_min = 158, bf_motor_max = 2047;
  /// PX4 multi-instance topics: the instance each topic is read from (default 0), e.g. a
  /// second gyro {"sensor_gyro", 1} (crossid import --instance sensor_gyro:1).
  std::map<std::string, int> instances;
};

/// Reads FILES (one ULog, or ulog2csv CSVs of one flight, or one blackbox_decode CSV) into one
/// dataset on one uniform time base: every topic's fields are interpolated linearly (explicitly;
/// NaN outside the topic's own time span). Throws crossid::Error naming the file.
Dataset ImportFlight(const std::vector<std::string>& files, const ImportOptions& options);

/// True when a path is a crossid log (by its content), so readers can dispatch.
bool IsForeignLog(const std::string& path);

}  // namespace crossid
