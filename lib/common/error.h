// Errors in three kinds (see docs/architecture.md): a broken invariant is a bug (assert);
// bad input is a crossid::Error whose message names the file (and line) and what is wrong;
// the CLI catches at the top and turns it into one line and an exit status.
#pragma once

#include <cstddef>
#include <new>
#include <stdexcept>
#include <string>

namespace crossid {

/// Bad input or a failed operation on a user's file. what() is the whole one-line
/// message, already prefixed with "file:" or "file:line:" when a file is known.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message);
  /// "file: message"
  Error(const std::string& file, const std::string& message);
  /// "file:line: message" (line counts from 1)
  Error(const std::string& file, std::size_t line, const std::string& message);

  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }
  /// The message without the "file:line:" prefix.
  const std::string& reason() const { return reason_; }

 private:
  std::string file_;
  std::size_t line_ = 0;
  std::string reason_;
};

/// Runs `read` (a reader of the file at `path`) and turns running out of memory in it into a
/// crossid::Error naming the file: "FILE: out of memory reading it (the file is N bytes; ...)".
[[noreturn]] void ThrowOutOfMemory(const std::string& path);
template <typename Read>
auto NamingOutOfMemory(const std::string& path, Read&& read) -> decltype(read()) {
  try {
    return read();
  } catch (const std::bad_alloc&) {
    ThrowOutOfMemory(path);
  }
}

/// Quote a short piece of user text for an error message: printable ASCII is kept,
/// anything else is escaped as \xNN, and long text is cut with "...".
std::string QuoteForMessage(const char* data, std::size_t size, std::size_t max_chars = 40);
inline std::string QuoteForMessage(const std::string& s, std::size_t max_chars = 40) {
  return QuoteForMessage(s.data(), s.size(), max_chars);
}

}  // namespace crossid
