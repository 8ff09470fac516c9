// Size limits every stage applies before it allocates: a number in an option or in a file
// never sizes a buffer unchecked (docs/architecture.md, "Limits").
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace crossid {

/// The most samples one time grid (a resampled log, a chirp profile, a simulated flight) may
/// hold: 50 M samples, 40 times a 10-minute 2 kHz log. Each channel of such a grid is 400 MB.
inline constexpr std::size_t kMaxGridSamples = 50'000'000;

/// The most values (samples x columns) one resampled dataset may hold: 200 M doubles, 1.6 GB.
inline constexpr std::size_t kMaxGridValues = 200'000'000;

/// The largest small text file read whole (vehicle, rig and photo files): 16 MiB.
inline constexpr std::uint64_t kMaxSmallFileBytes = 16ull << 20;

/// The number of samples of a uniform grid over `span_s` seconds at `rate_hz`, both ends
/// included: floor(span * rate) + 1. Returns 0 and sets *why (naming the count it would need)
/// when the span or the rate is not a finite positive number, or the grid would exceed
/// kMaxGridSamples, or its `columns` channels together kMaxGridValues.
std::size_t GridSamples(double span_s, double rate_hz, std::size_t columns, std::string* why);

}  // namespace crossid
