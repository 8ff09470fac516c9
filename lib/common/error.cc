#include "common/error.h"

#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/stat.h>

namespace crossid {

void ThrowOutOfMemory(const std::string& path) {
  std::string facts;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) facts = fmt::format("the file is {} bytes", st.st_size);
  struct rlimit as {};
  if (::getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY)
    facts += fmt::format("{}this process may use {} MiB of memory (ulimit -v)", facts.empty() ? "" : "; ",
                         as.rlim_cur >> 20);
  throw Error(path,
              fmt::format("out of memory reading it{}: read a shorter log, or give the process more memory",
                          facts.empty() ? "" : " (" + facts + ")"));
}

Error::Error(const std::string& message) : std::runtime_error(message), reason_(message) {}

Error::Error(const std::string& file, const std::string& message)
    : std::runtime_error(fmt::format("{}: {}", file, message)), file_(file), reason_(message) {}

Error::Error(const std::string& file, std::size_t line, const std::string& message)
    : std::runtime_error(fmt::format("{}:{}: {}", file, line, message)),
      file_(file),
      line_(line),
      reason_(message) {}

std::string QuoteForMessage(const char* data, std::size_t size, std::size_t max_chars) {
  std::string out = "\"";
  const std::size_t n = size < max_chars ? size : max_chars;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(data[i]);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      out += fmt::format("\\x{:02x}", c);
    }
  }
  if (size > n) out += "...";
  out += '"';
  return out;
}

}  // namespace crossid
