// Reader of the crossid text log (format: docs/log-format.md, ../shared/spec/log-format.md).
//
// The reader streams the file through a fixed buffer: memory is the parsed doubles (one
// vector per column, reserved from a first counting pass over the file) plus a small
// constant, whatever the file's size. Numbers are parsed with std::from_chars, with no
// allocation per field.
//
// Errors name the file, the line and what is wrong ("flight.log:212: expected 25 fields,
// found 22") and are thrown as crossid::Error. With `skip_bad_lines`, a malformed data line
// is counted and reported instead; header errors always stop the read. A cut-off last line
// (no final newline and incomplete: the logger lost power mid-write) is dropped with a
// warning in every mode.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "dataset/dataset.h"

namespace crossid {

struct LogReadOptions {
  /// Skip malformed data lines (wrong field count, not a number, t not increasing, overlong
  /// line) instead of failing; each is counted and listed in the report.
  bool skip_bad_lines = false;
  /// A line longer than this is malformed (a log line is a few hundred bytes).
  std::size_t max_line_bytes = std::size_t{1} << 20;
  /// Only these columns (and t) are parsed and kept; empty: all. Every data line's fields are
  /// still counted, but a column not asked for is only skipped over, so a malformed number in it
  /// is not an error (a command reading two channels of a 25-column log parses three numbers a
  /// line instead of 25). Names the log does not have are left for the caller to report.
  std::vector<std::string> columns;
  /// A file at least this big is read by up to min(cores, 8) threads: the first reads the header
  /// and its part, each other parses the data lines of its part (a byte range cut at a line
  /// boundary) into columns of its own, and the parts are joined in order. A part holding
  /// anything but data lines (a header line, a malformed or overlong line) or whose first time
  /// does not follow the part before it is read again by the first thread, so that the result,
  /// the report and every error are those of the one-thread read. Files only: ParseLog is
  /// always one thread.
  std::size_t parallel_min_bytes = std::size_t{16} << 20;
  /// The parts (threads) of such a read; 0: the machine's cores. At most 8 either way.
  std::size_t read_threads = 0;

  /// Returns false and sets *why when the options make no sense.
  bool IsValid(std::string* why) const;
};

struct LogLineIssue {
  std::size_t line;     ///< 1-based line number
  std::string message;  ///< what is wrong, without the file:line prefix
};

struct LogReadReport {
  std::size_t lines = 0;       ///< lines in the file
  std::size_t data_lines = 0;  ///< samples kept
  std::size_t skipped_count = 0;
  std::vector<LogLineIssue> skipped;   ///< the first kMaxListed skipped lines
  std::vector<LogLineIssue> warnings;  ///< e.g. the cut-off last line
  bool default_layout = false;         ///< no "# columns:" line: the spec's default layout
  /// Every column the file holds, in its order (t among them), whichever LogReadOptions::columns
  /// kept: what a message about a missing channel can name.
  std::vector<std::string> columns;
  static constexpr std::size_t kMaxListed = 100;
};

struct LogReadResult {
  Dataset data;
  LogReadReport report;
};

/// True for a `# key: value` metadata key: letters, digits, `_ - .`, starting with a letter or `_`.
bool IsMetadataKey(std::string_view key);

/// Reads the log at `path`. Throws crossid::Error naming the file (and line).
LogReadResult ReadLog(const std::string& path, const LogReadOptions& options = {});

/// Logs held in memory (the Python module's datasets, docs/python.md): while an object of this
/// class lives, ReadLog of a registered name reads that dataset instead of a file, as a file of it
/// would read (LogReadOptions::columns kept, the report's columns every channel), so that every
/// command and stage reads a dataset in memory exactly as it reads a log on disk. Only the asked-for
/// columns are copied (the model's two or three channels of a wide log). One registry per process,
/// replaced by a nested object and restored when it ends; the datasets must outlive it.
class MemoryLogs {
 public:
  explicit MemoryLogs(std::vector<std::pair<std::string, const Dataset*>> logs);
  ~MemoryLogs();
  MemoryLogs(const MemoryLogs&) = delete;
  MemoryLogs& operator=(const MemoryLogs&) = delete;
  /// The dataset registered under `name`, or nullptr.
  static const Dataset* Find(const std::string& name);

 private:
  std::vector<std::pair<std::string, const Dataset*>> logs_;
  const MemoryLogs* previous_ = nullptr;
};

/// Parses log text held in memory; `name` stands for the file in messages.
LogReadResult ParseLog(std::string_view text, const std::string& name, const LogReadOptions& options = {});

}  // namespace crossid
