// Text checks shared by the readers: what is UTF-8 and what is not.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace crossid {

/// True when `s` is well-formed UTF-8 (no overlong forms, no surrogates, nothing past
/// U+10FFFF). Otherwise false, with *bad (when given) the offset of the first bad byte.
bool IsUtf8(std::string_view s, std::size_t* bad = nullptr);

/// `s` safe for a terminal: control bytes and bytes that are not UTF-8 become \xNN, the rest
/// (printable ASCII and well-formed UTF-8) is kept; text past `max_chars` bytes is cut with "...".
std::string EscapeForTerminal(std::string_view s, std::size_t max_chars = 200);

}  // namespace crossid
