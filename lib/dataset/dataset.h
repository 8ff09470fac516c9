// A flight as every later stage consumes it: named channels sampled on one time base.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dataset/samples.h"

namespace crossid {

/// Ordered `key: value` metadata (order is kept so a log round-trips exactly).
class Metadata {
 public:
  /// Sets `key`, replacing an earlier value in place or appending a new key.
  void Set(const std::string& key, const std::string& value);
  /// The value of `key`, or nullptr.
  const std::string* Find(std::string_view key) const;
  const std::vector<std::pair<std::string, std::string>>& entries() const { return entries_; }
  bool empty() const { return entries_.empty(); }
  bool operator==(const Metadata&) const = default;

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
};

struct Channel {
  std::string name;
  Samples values;  ///< one per sample, NaN where missing (shared by copies of the dataset)
  bool operator==(const Channel&) const = default;
};

/// Channels by name on one strictly increasing time base `t` (seconds).
/// Invariant: every channel has exactly t().size() values.
/// A copy of a dataset, a cut of it (Slice) and a channel given to another dataset share their samples
/// (lib/dataset/samples.h): a write through mutable_t() or GetMutable() copies them first when shared.
class Dataset {
 public:
  Dataset() = default;
  /// `source` names where the data came from (a file name), for error messages.
  explicit Dataset(std::string source) : source_(std::move(source)) {}

  const std::string& source() const { return source_; }
  void set_source(std::string s) { source_ = std::move(s); }

  Metadata& metadata() { return metadata_; }
  const Metadata& metadata() const { return metadata_; }

  std::size_t size() const { return t_.size(); }
  bool empty() const { return t_.empty(); }
  const Samples& t() const { return t_; }
  /// The time base to change (copied first when it is shared; the reference as GetMutable's).
  std::vector<double>& mutable_t() { return t_.Mutable(); }
  /// Sets the time base; the channels must then be set to its size.
  void set_t(Samples t) { t_ = std::move(t); }

  /// Channels other than t, in file order.
  const std::vector<Channel>& channels() const { return channels_; }
  std::vector<Channel>& mutable_channels() { return channels_; }

  bool Has(std::string_view name) const;
  /// Values of channel `name`; throws crossid::Error "SOURCE: no channel NAME (the log has
  /// ...)" when the dataset lacks it. `name` "t" returns the time base.
  const Samples& Get(std::string_view name) const;
  /// The channel's values to change (copied first when they are shared). The reference is to values
  /// this dataset alone holds until it (or the channel) is next copied: write through it before.
  std::vector<double>& GetMutable(std::string_view name) { return Find(name).Mutable(); }
  /// Moves the channel's values out (no copy), leaving it empty: for a dataset about to be dropped.
  Samples Take(std::string_view name) { return std::move(Find(name)); }

  /// Adds a channel (its size must equal size()); throws when the name exists already.
  void AddChannel(std::string name, Samples values);
  /// Adds the channel or replaces its values.
  void SetChannel(const std::string& name, Samples values);

  /// Column names as in a log: "t" first, then every channel.
  std::vector<std::string> ColumnNames() const;

  /// Duration t.back() - t.front() (0 for fewer than two samples).
  double Duration() const;

  /// Nominal sample rate: the `rate_hz` metadata when present and valid, otherwise the
  /// rate implied by the median sample interval; 0 when it cannot be told.
  double NominalRate() const;

  /// Samples with t0 <= t <= t1. Throws crossid::Error when the range is empty, inverted or
  /// outside the data.
  Dataset Slice(double t0, double t1) const;

  /// Samples [first, last). Both share this dataset's samples (no copy).
  Dataset SliceIndex(std::size_t first, std::size_t last) const;

  /// Heap bytes held by the sample storage (the capacity of the vectors it holds; borrowed or
  /// shared ranges count their size), for memory accounting.
  std::size_t StorageBytes() const;

  bool operator==(const Dataset&) const = default;

 private:
  Samples& Find(std::string_view name);

  std::string source_;
  Metadata metadata_;
  Samples t_;
  std::vector<Channel> channels_;
};

/// Parses "T0:T1" (either side may be empty for the start / end of the data).
/// Throws crossid::Error for anything else.
std::pair<double, double> ParseTimeRange(std::string_view text);

/// The median of the steps t[i] - t[i-1] (the upper median of an even count, as std::nth_element
/// at size / 2 picks it); 0 for fewer than two times. Exact; without a sort or a copy of the steps
/// when most of them are equal (a logger's clock), which a 10-minute 2 kHz log made 20 ms.
double MedianStep(std::span<const double> t);

}  // namespace crossid
