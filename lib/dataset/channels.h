// The channels of the crossid log (spec: docs/log-format.md), with their SI units.
#pragma once

#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace crossid {

struct ChannelSpec {
  std::string_view name;
  std::string_view unit;  ///< SI unit, "1" for normalised, "-" for a code
  std::string_view meaning;
};

/// Every channel the format names, in the order of the spec's table.
std::span<const ChannelSpec> KnownChannels();

/// The spec entry for `name`, or nullptr for an extra (unknown) channel.
const ChannelSpec* FindChannelSpec(std::string_view name);

/// Unit of `name`; "" for an unknown channel.
std::string_view ChannelUnit(std::string_view name);

/// The default layout: columns of a log that has no "# columns:" line.
const std::vector<std::string>& DefaultColumns();

}  // namespace crossid
