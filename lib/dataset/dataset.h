// A flight as every later stage consumes it: named channels sampled on one time base.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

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
  std::vector<double> values;  ///< one per sample, NaN where missing
  bool operator==(const Channel&) const = default;
};

/// Channels by name on one strictly increasing time base `t` (seconds).
/// Invariant: every channel has exactly t().size() values.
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
  const std::vector<double>& t() const { return t_; }
  std::vector<double>& mutable_t() { return t_; }

  /// Channels other than t, in file order.
  const std::vector<Channel>& channels() const { return channels_; }
  std::vector<Channel>& mutable_channels() { return channels_; }

  bool Has(std::string_view name) const;
  /// Values of channel `name`; throws crossid::Error "SOURCE: no channel NAME (the log has
  /// ...)" when the dataset lacks it. `name` "t" returns the time base.
  const std::vector<double>& Get(std::string_view name) const;
  std::vector<double>& GetMutable(std::string_view name);

  /// Adds a channel (its size must equal size()); throws when the name exists already.
  void AddChannel(std::string name, std::vector<double> values);
  /// Adds the channel or replaces its values.
  void SetChannel(const std::string& name, std::vector<double> values);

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

  /// Samples [first, last).
  Dataset SliceIndex(std::size_t first, std::size_t last) const;

  /// Heap bytes held by the sample storage (capacity), for memory accounting.
  std::size_t StorageBytes() const;

  bool operator==(const Dataset&) const = default;

 private:
  std::string source_;
  Metadata metadata_;
  std::vector<double> t_;
  std::vector<Channel> channels_;
};

/// Parses "T0:T1" (either side may be empty for the start / end of the data).
/// Throws crossid::Error for anything else.
std::pair<double, double> ParseTimeRange(std::string_view text);

/// The median of the steps t[i] - t[i-1] (the upper median of an even count, as std::nth_element
/// at size / 2 picks it); 0 for fewer than two times. Exact; without a sort or a copy of the steps
/// when most of them are equal (a logger's clock), which a 10-minute 2 kHz log made 20 ms.
double MedianStep(const std::vector<double>& t);

}  // namespace crossid
