// A log's own page (crossid view): its channels over time and their power spectra in one
// interactive report (report/page.h), with each channel's unit, range and spread, and what the log
// says of itself (its metadata: the firmware, its rates, PIDs and filters when an import kept them).
// For any log crossid reads or imports: the time axes of the figures are linked, so zooming one
// shows the same stretch of every channel.
#pragma once

#include <string>
#include <vector>

#include "dataset/dataset.h"

namespace crossid {

struct LogViewOptions {
  /// The channels to show, in panels; empty: the log's, at most `max_channels` of them (in the log's
  /// order; the rest are listed).
  std::vector<std::string> channels;
  std::size_t max_channels = 16;
  int per_panel = 4;  ///< channels of one unit share a panel, at most this many
};

struct LogViewResult {
  std::string index;                ///< DIR/index.html
  std::vector<std::string> shown;   ///< channels drawn
  std::vector<std::string> left;    ///< channels of the log not drawn (over max_channels)
  std::vector<std::string> silent;  ///< channels without a finite sample (listed, not drawn)
};

/// Writes DIR/index.html for `log` (read from `path`, named in the page and in errors). Creates
/// DIR. Throws crossid::Error naming `path` for a channel the log lacks, and for a log of fewer than
/// two samples.
LogViewResult WriteLogView(const std::string& dir, const std::string& path, const Dataset& log,
                           const LogViewOptions& options);

}  // namespace crossid
