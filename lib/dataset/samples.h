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
      : owned_(std::make_shared<std::vector<double>>(std::move(values))),
        data_(owned_->data()),
        size_(owned_->size()) {}
  // A copy or a move reads the values' place once; reads then cost what a vector's cost (no
  // indirection: the fit reads its input and output a sample at a time).
  Samples(const Samples& o) : owned_(o.owned_), keep_(o.keep_), data_(o.data()), size_(o.size()) {}
  Samples(Samples&& o) noexcept
      : owned_(std::move(o.owned_)), keep_(std::move(o.keep_)), data_(o.data_), size_(o.size_) {
    if (o.written_) data_ = owned_->data(), size_ = owned_->size();
    o.Clear();
  }
  Samples& operator=(const Samples& o) {
    if (this != &o) *this = Samples(o);
    return *this;
  }
  Samples& operator=(Samples&& o) noexcept {
    if (this != &o) {
      owned_ = std::move(o.owned_);
      keep_ = std::move(o.keep_);
      data_ = o.written_ ? owned_->data() : o.data_;
      size_ = o.written_ ? owned_->size() : o.size_;
      written_ = false;
      o.Clear();
    }
    return *this;
  }
  ~Samples() = default;
  Samples(std::initializer_list<double> values) : Samples(std::vector<double>(values)) {}
  /// Refers to `values`, which `owner` keeps alive (its deleter runs when the last Samples referring
  /// to them is gone). The values must not change while they are referred to: they are read as they
  /// are, from any thread.
  static Samples Borrow(std::span<const double> values, std::shared_ptr<const void> owner);

  std::size_t size() const { return written_ ? owned_->size() : size_; }
  bool empty() const { return size() == 0; }
  const double* data() const { return written_ ? owned_->data() : data_; }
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
  /// made now that they then hold. The reference is to values these samples alone hold until they are
  /// next copied: write through it before (a copy made after sees later writes and not a resize).
  std::vector<double>& Mutable();
  /// Heap bytes these samples hold: their vector's capacity, or a borrowed range's size.
  std::size_t StorageBytes() const { return (owned_ ? owned_->capacity() : size()) * sizeof(double); }
  /// Whether these samples share their memory with other samples or borrow it (a write copies).
  bool IsShared() const;

  /// Equal values (a NaN equals nothing, as with std::vector).
  bool operator==(const Samples& other) const;
  bool operator==(const std::vector<double>& other) const { return *this == Samples::View(other); }

 private:
  // A non-owning reference to `v` for the comparison above.
  static Samples View(const std::vector<double>& v);

  void Clear() {
    owned_.reset();
    keep_.reset();
    data_ = nullptr;
    size_ = 0;
    written_ = false;
  }

  // Either owned_ (the whole vector, shared by copies of these samples) or memory that keep_ keeps
  // alive (a borrowed array, or a range of another Samples' vector); data_/size_ is where the values
  // are, except after Mutable() (written_), when the vector may have moved or grown: then it is read
  // from owned_ until the samples are next copied or moved.
  std::shared_ptr<std::vector<double>> owned_;
  std::shared_ptr<const void> keep_;
  const double* data_ = nullptr;
  std::size_t size_ = 0;
  bool written_ = false;
};

}  // namespace crossid
