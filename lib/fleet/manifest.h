// A fleet's manifest: which identifications to run on which flight of which vehicle
// (docs/fleet.md). CSV with a header (vehicle, date, log, jobs, base) or YAML (flights: a list
// of the same fields, with file-wide defaults). Paths are relative to the manifest's folder.
// A job is the words after `crossid identify`: a model and its options ("thrust",
// "gyro --mode hover --axis roll --delay"); a row's `jobs` holds one or more, separated by ';'.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace crossid::fleet {

/// One identification of one flight: a row's job.
struct ManifestJob {
  std::size_t index = 0;  ///< in manifest order (rows, then each row's jobs): the shard split's key
  std::size_t line = 0;   ///< the manifest's line (CSV) or the flight's line (YAML), from 1
  std::string vehicle;
  std::string date;  ///< ISO 8601: YYYY-MM-DD, or with THH:MM[:SS]
  std::string log;   ///< as resolved against the manifest's folder
  std::string base;  ///< the vehicle file the identification reads (mass, inertia, ...); resolved
  /// Both as the manifest writes them (relative to its folder): what the results database stores and
  /// what a job is run with, from the manifest's folder, so that a job's row is the same wherever the
  /// batch was started.
  std::string log_text, base_text;
  std::string model;                 ///< "thrust", "gyro", "process", ...
  std::vector<std::string> options;  ///< the model's options, as words
  /// The job as one canonical line: the model and its options, one space apart ("gyro --mode hover").
  std::string Canonical() const;
};

struct Manifest {
  std::string path;
  std::string folder;  ///< the manifest's folder, absolute
  std::vector<ManifestJob> jobs;
};

/// Checks one job's model and options ("" when they are good, else the reason: an unknown model, an
/// option the model does not have); the CLI checks them against its own command table.
using JobChecker =
    std::function<std::string(const std::string& model, const std::vector<std::string>& options)>;

/// Reads and checks the manifest: every log and base file exists, dates are ISO 8601, no job appears
/// twice (the same vehicle, log and job), every job passes `check`. Throws crossid::Error
/// "MANIFEST:LINE: ..." naming the row.
Manifest ReadManifest(const std::string& path, const JobChecker& check = {});

/// The words of an option string, split at blanks; "..." and '...' quote, as a shell does.
/// Throws crossid::Error (without a file) on an unterminated quote.
std::vector<std::string> SplitWords(const std::string& text);

/// Whether `date` is ISO 8601 as the manifest takes it (YYYY-MM-DD[THH:MM[:SS]], or a blank for T).
bool IsIsoDate(const std::string& date);

}  // namespace crossid::fleet
