#include "dataset/dataset.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "common/numbers.h"
#include "common/suggest.h"

namespace crossid {

void Metadata::Set(const std::string& key, const std::string& value) {
  for (auto& [k, v] : entries_) {
    if (k == key) {
      v = value;
      return;
    }
  }
  entries_.emplace_back(key, value);
}

const std::string* Metadata::Find(std::string_view key) const {
  for (const auto& [k, v] : entries_) {
    if (k == key) return &v;
  }
  return nullptr;
}

bool Dataset::Has(std::string_view name) const {
  if (name == "t") return true;
  return std::any_of(channels_.begin(), channels_.end(), [&](const Channel& c) { return c.name == name; });
}

const Samples& Dataset::Get(std::string_view name) const { return const_cast<Dataset*>(this)->Find(name); }

Samples& Dataset::Find(std::string_view name) {
  if (name == "t") return t_;
  for (auto& c : channels_) {
    if (c.name == name) return c.values;
  }
  std::string have;
  std::vector<std::string> names;
  for (const auto& c : channels_) {
    if (!have.empty()) have += ' ';
    have += c.name;
    names.push_back(c.name);
  }
  throw Error(source_.empty() ? "dataset" : source_,
              fmt::format("no channel {}{} (the log has: t {})", name, DidYouMean(name, names), have));
}

void Dataset::AddChannel(std::string name, Samples values) {
  if (Has(name)) throw Error(source_, fmt::format("channel {} is already present", name));
  if (values.size() != t_.size()) {
    throw Error(source_,
                fmt::format("channel {} has {} values for {} samples", name, values.size(), t_.size()));
  }
  channels_.push_back({std::move(name), std::move(values)});
}

void Dataset::SetChannel(const std::string& name, Samples values) {
  if (Has(name) && name != "t") {
    if (values.size() != t_.size()) {
      throw Error(source_,
                  fmt::format("channel {} has {} values for {} samples", name, values.size(), t_.size()));
    }
    Find(name) = std::move(values);
  } else {
    AddChannel(name, std::move(values));
  }
}

std::vector<std::string> Dataset::ColumnNames() const {
  std::vector<std::string> names{"t"};
  for (const auto& c : channels_) names.push_back(c.name);
  return names;
}

double Dataset::Duration() const { return t_.size() < 2 ? 0.0 : t_.back() - t_.front(); }

double Dataset::NominalRate() const {
  if (const std::string* r = metadata_.Find("rate_hz")) {
    if (auto v = ParseDouble(*r); v && std::isfinite(*v) && *v > 0) return *v;
  }
  if (t_.size() < 2) return 0.0;
  const double step = MedianStep(t_);
  return step > 0 ? 1.0 / step : 0.0;
}

double MedianStep(std::span<const double> t) {
  if (t.size() < 2) return 0.0;
  const std::size_t n = t.size() - 1, mid = n / 2;
  const auto step = [&](std::size_t i) { return t[i + 1] - t[i]; };
  // A candidate, the median of at most 1024 steps spread over the record; it is the median when
  // fewer than `mid + 1` steps lie below it and at least that many at or below it.
  std::vector<double> sample;
  const std::size_t stride = std::max<std::size_t>(1, n / 1024);
  for (std::size_t i = 0; i < n; i += stride) sample.push_back(step(i));
  std::nth_element(sample.begin(), sample.begin() + static_cast<std::ptrdiff_t>(sample.size() / 2),
                   sample.end());
  const double c = sample[sample.size() / 2];
  std::size_t below = 0, equal = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = step(i);
    below += d < c;
    equal += d == c;
  }
  if (below <= mid && mid < below + equal) return c;
  std::vector<double> dt(n);
  for (std::size_t i = 0; i < n; ++i) dt[i] = step(i);
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(mid), dt.end());
  return dt[mid];
}

Dataset Dataset::SliceIndex(std::size_t first, std::size_t last) const {
  last = std::min(last, t_.size());
  first = std::min(first, last);
  Dataset out(source_);
  out.metadata_ = metadata_;
  out.t_ = t_.Sub(first, last - first);
  out.channels_.reserve(channels_.size());
  for (const auto& c : channels_) out.channels_.push_back({c.name, c.values.Sub(first, last - first)});
  return out;
}

Dataset Dataset::Slice(double t0, double t1) const {
  const std::string where = source_.empty() ? "dataset" : source_;
  if (!(t0 < t1)) {
    throw Error(where, fmt::format("time range {}:{} is empty or inverted", t0, t1));
  }
  if (t_.empty()) throw Error(where, "no samples to cut");
  const auto first = std::lower_bound(t_.begin(), t_.end(), t0) - t_.begin();
  const auto last = std::upper_bound(t_.begin(), t_.end(), t1) - t_.begin();
  if (last - first < 2) {
    throw Error(where, fmt::format("time range {}:{} holds fewer than two samples (the log "
                                   "covers {}:{})",
                                   t0, t1, t_.front(), t_.back()));
  }
  return SliceIndex(static_cast<std::size_t>(first), static_cast<std::size_t>(last));
}

std::size_t Dataset::StorageBytes() const {
  std::size_t bytes = t_.StorageBytes();
  for (const auto& c : channels_) bytes += c.values.StorageBytes();
  return bytes;
}

std::pair<double, double> ParseTimeRange(std::string_view text) {
  const auto colon = text.find(':');
  if (colon == std::string_view::npos || text.find(':', colon + 1) != std::string_view::npos) {
    throw Error(fmt::format("time range \"{}\" must be T0:T1 (seconds, e.g. 12.0:58.0)", text));
  }
  double t0 = -std::numeric_limits<double>::infinity();
  double t1 = std::numeric_limits<double>::infinity();
  const auto a = text.substr(0, colon);
  const auto b = text.substr(colon + 1);
  if (!a.empty()) {
    auto v = ParseDouble(a);
    if (!v || std::isnan(*v)) throw Error(fmt::format("time range \"{}\": \"{}\" is not a number", text, a));
    t0 = *v;
  }
  if (!b.empty()) {
    auto v = ParseDouble(b);
    if (!v || std::isnan(*v)) throw Error(fmt::format("time range \"{}\": \"{}\" is not a number", text, b));
    t1 = *v;
  }
  if (!(t0 < t1)) throw Error(fmt::format("time range \"{}\" is empty: T0 must be below T1", text));
  return {t0, t1};
}

}  // namespace crossid
