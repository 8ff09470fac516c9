// A channel's values: held by the channel, shared with other channels and datasets (a copy of a
// dataset, a cut of it), or borrowed from memory someone else owns (a NumPy array in the Python
// module) and kept alive for as long as any of them refers to it. Read as a contiguous span; written
// through Mutable(), which copies first only when the values are shared or borrowed (copy on write).
//
// Why: a dataset flows log -> preprocess -> experiment -> fit, and every stage that only reads a
// channel (a cut, a model's input and output, the regime check) now passes the same samples on
// instead of copying them; identifying from arrays already in memory reads the arrays themselves.
#pragma once

#include <cstddef>
#include <initializer_list>
#include <memory>
#include <span>
#include <vector>

namespace crossid {

class Samples {
 public:
  using value_type = double;
  using const_iterator = const double*;
  using iterator = const double*;

  Samples() = default;
  /// Holds `values` (implicit: a vector is a channel's values).
  Samples(std::vector<double> values)  // NOLINT(google-explicit-constructor)
      : owned_(std::make_shared<std::vector<double>>(std::move(values))) {}
  Samples(std::initializer_list<double> values) : Samples(std::vector<double>(values)) {}
  /// Refers to `values`, which `owner` keeps alive (its deleter runs when the last Samples referring
  /// to them is gone). The values must not change while they are referred to: they are read as they
  /// are, from any thread.
  static Samples Borrow(std::span<const double> values, std::shared_ptr<const void> owner);

  std::size_t size() const { return owned_ ? owned_->size() : size_; }
  bool empty() const { return size() == 0; }
  const double* data() const { return owned_ ? owned_->data() : data_; }
  const double* begin() const { return data(); }
  const double* end() const { return data() + size(); }
  const double& operator[](std::size_t i) const { return data()[i]; }
  const double& front() const { return data()[0]; }
  const double& back() const { return data()[size() - 1]; }
  std::span<const double> span() const { return {data(), size()}; }
  operator std::span<const double>() const { return span(); }  // NOLINT(google-explicit-constructor)

  /// Samples [first, first + count) sharing these values (no copy).
  Samples Sub(std::size_t first, std::size_t count) const;
  /// The values as a vector of their own (a copy).
  std::vector<double> ToVector() const { return {begin(), end()}; }
  /// The values to change: these samples' own vector when nobody else refers to it, otherwise a copy
  /// made now that they then hold.
  std::vector<double>& Mutable();
  /// Heap bytes these samples hold: their vector's capacity, or a borrowed range's size.
  std::size_t StorageBytes() const { return (owned_ ? owned_->capacity() : size_) * sizeof(double); }
  /// Whether these samples share their memory with other samples or borrow it (a write copies).
  bool IsShared() const;

  /// Equal values (a NaN equals nothing, as with std::vector).
  bool operator==(const Samples& other) const;
  bool operator==(const std::vector<double>& other) const { return *this == Samples::View(other); }

 private:
  // A non-owning reference to `v` for the comparison above.
  static Samples View(const std::vector<double>& v);

  // Either owned_ (the whole vector, shared by copies of these samples) or a range data_/size_ of
  // memory that keep_ keeps alive (a borrowed array, or a range of another Samples' vector).
  std::shared_ptr<std::vector<double>> owned_;
  std::shared_ptr<const void> keep_;
  const double* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace crossid
