// Text checks shared by the readers: what is UTF-8 and what is not.
#pragma once

#include <cstddef>
#include <string_view>

namespace crossid {

/// True when `s` is well-formed UTF-8 (no overlong forms, no surrogates, nothing past
/// U+10FFFF). Otherwise false, with *bad (when given) the offset of the first bad byte.
bool IsUtf8(std::string_view s, std::size_t* bad = nullptr);

}  // namespace crossid
