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
  /// ArduPilot: cut the log to SystemID sweep N (1-based, as crossid segment --systemid lists them)
  /// on the SIDD rate's time base; 0: the whole log.
  int systemid = 0;
  /// Betaflight blackbox: the log of the file (1-based, as blackbox_decode --index); 0: the only one
  /// (a file of several logs then needs it).
  int log = 0;
};

/// One SystemID sweep of an ArduPilot log (mode 25): its SIDS declaration (the SID_* parameters as
/// flown) and where the chirp really is in its SIDD rows.
struct SystemIdSweep {
  int index = 0;  ///< 1-based
  int axis = 0;   ///< SID_AXIS
  std::string axis_name;
  double magnitude = 0, f_start_hz = 0, f_stop_hz = 0;
  double fade_in_s = 0, const_freq_s = 0, record_s = 0, fade_out_s = 0;
  double declared_s = 0;      ///< the SIDS message, s of the log (TimeUS / 1e6)
  double t0 = 0, t1 = 0;      ///< the chirp: the first and last SIDD row with a non-zero target
  double left_s = 0;          ///< the last SIDD row of the run (the pilot left the mode after it)
  std::size_t rows = 0;       ///< SIDD rows from t0 to t1
  double rate_hz = 0;         ///< SIDD's rate
  std::string input, output;  ///< the natural model's channels (crossid import names)
};

/// The sweeps of an ArduPilot DataFlash log, in time order; none when it has no SIDD rows.
/// Throws crossid::Error naming the file when it is not a DataFlash log.
std::vector<SystemIdSweep> SystemIdSweeps(const std::string& path);

/// Reads FILES (one ULog, or ulog2csv CSVs of one flight, or one blackbox_decode CSV) into one
/// dataset on one uniform time base: every topic's fields are interpolated linearly (explicitly;
/// NaN outside the topic's own time span). Throws crossid::Error naming the file.
Dataset ImportFlight(const std::vector<std::string>& files, const ImportOptions& options);

/// True when a path is a crossid log (by its content), so readers can dispatch.
bool IsForeignLog(const std::string& path);

}  // namespace crossid
