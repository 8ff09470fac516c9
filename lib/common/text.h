// Text checks shared by the readers (what is UTF-8 and what is not) and the writers' quoting.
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

/// A CSV field as RFC 4180 writes it (and Python's csv module, which DFReader users write with):
/// enclosed in double quotes, each quote doubled, when it holds a comma, a quote or a line break;
/// as it is otherwise.
std::string CsvField(std::string_view text);

}  // namespace crossid
