#include "dataset/samples.h"

#include <algorithm>

namespace crossid {

Samples Samples::Borrow(std::span<const double> values, std::shared_ptr<const void> owner) {
  Samples s;
  s.keep_ = std::move(owner);
  s.data_ = values.data();
  s.size_ = values.size();
  return s;
}

Samples Samples::View(const std::vector<double>& v) {
  Samples s;
  s.data_ = v.data();
  s.size_ = v.size();
  return s;
}

Samples Samples::Sub(std::size_t first, std::size_t count) const {
  const std::size_t n = size();
  first = std::min(first, n);
  count = std::min(count, n - first);
  if (first == 0 && count == n) return *this;
  Samples s;
  s.keep_ = owned_ ? std::shared_ptr<const void>(owned_) : keep_;
  s.data_ = data() + first;
  s.size_ = count;
  return s;
}

std::vector<double>& Samples::Mutable() {
  if (!owned_ || owned_.use_count() > 1) {
    auto own = std::make_shared<std::vector<double>>(begin(), end());
    owned_ = std::move(own);
    keep_.reset();
  }
  written_ = true;
  return *owned_;
}

bool Samples::IsShared() const { return owned_ ? owned_.use_count() > 1 : static_cast<bool>(keep_); }

bool Samples::operator==(const Samples& other) const {
  return std::equal(begin(), end(), other.begin(), other.end());
}

}  // namespace crossid
