#include "log/log_reader.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>

#include "common/error.h"
#include "common/memory.h"
#include "common/numbers.h"
#include "dataset/channels.h"

namespace crossid {
namespace {

constexpr std::size_t kChunk = std::size_t{1} << 20;

// Where the bytes come from: a file read through a fixed buffer, or text in memory.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Appends up to `n` bytes at `dst`; returns the count, 0 at the end.
  virtual std::size_t Read(char* dst, std::size_t n) = 0;
};

class MemorySource : public ByteSource {
 public:
  explicit MemorySource(std::string_view s) : s_(s) {}
  std::size_t Read(char* dst, std::size_t n) override {
    const std::size_t k = std::min(n, s_.size() - pos_);
    std::memcpy(dst, s_.data() + pos_, k);
    pos_ += k;
    return k;
  }

 private:
  std::string_view s_;
  std::size_t pos_ = 0;
};

class FileSource : public ByteSource {
 public:
  FileSource(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  ~FileSource() override { ::close(fd_); }
  std::size_t Read(char* dst, std::size_t n) override {
    for (;;) {
      const ssize_t r = ::read(fd_, dst, n);
      if (r >= 0) return static_cast<std::size_t>(r);
      if (errno == EINTR) continue;
      throw Error(name_, std::string("read failed: ") + std::strerror(errno));
    }
  }

 private:
  int fd_;
  std::string name_;
};

// Splits a byte stream into lines through a fixed buffer of max_line + kChunk bytes.
class LineSplitter {
 public:
  struct Line {
    std::string_view text;  // without the '\n'
    bool terminated;        // ended by '\n' (false: the file's last bytes)
    bool overlong;          // longer than max_line: text is only its first bytes
    std::size_t length;     // full length in bytes
  };

  LineSplitter(ByteSource& src, std::size_t max_line)
      : src_(src), max_line_(max_line), cap_(max_line + kChunk), buf_(new char[cap_ + kPad]) {
    std::memset(buf_.get(), 0, kPad);
  }

  // Bytes after the data's end that are always readable, and zero: the number scanner reads 8
  // bytes at a time (ScanSimpleDecimalPadded). Only they are cleared, not the whole buffer (whose
  // untouched pages then cost nothing).
  static constexpr std::size_t kPad = 16;

  bool Next(Line* out) {
    for (;;) {
      const char* nl = static_cast<const char*>(std::memchr(buf_.get() + begin_, '\n', end_ - begin_));
      if (nl) {
        const std::size_t len = static_cast<std::size_t>(nl - (buf_.get() + begin_));
        if (discarding_) {
          *out = {std::string_view(buf_.get() + begin_, 0), true, true, discarded_ + len};
          discarding_ = false;
        } else if (len > max_line_) {
          *out = {std::string_view(buf_.get() + begin_, 64), true, true, len};
        } else {
          *out = {std::string_view(buf_.get() + begin_, len), true, false, len};
        }
        begin_ += len + 1;
        return true;
      }
      if (eof_) {
        if (begin_ == end_ && !discarding_) return false;
        const std::size_t len = end_ - begin_;
        if (discarding_) {
          *out = {std::string_view(buf_.get() + begin_, 0), false, true, discarded_ + len};
          discarding_ = false;
        } else {
          *out = {std::string_view(buf_.get() + begin_, len), false, len > max_line_, len};
        }
        begin_ = end_;
        return true;
      }
      // No newline in the buffer: make room and read more.
      if (end_ - begin_ > max_line_) {
        // An overlong line: drop what we hold and keep reading until its end.
        if (!discarding_) {
          discarding_ = true;
          discarded_ = 0;
        }
        discarded_ += end_ - begin_;
        begin_ = end_ = 0;
      } else if (begin_ > 0) {
        std::memmove(buf_.get(), buf_.get() + begin_, end_ - begin_);
        end_ -= begin_;
        begin_ = 0;
      }
      const std::size_t got = src_.Read(buf_.get() + end_, std::min(kChunk, cap_ - end_));
      if (got == 0) eof_ = true;
      if (first_read_) {
        first_read_ = false;
        first_bytes_ = std::string_view(buf_.get(), std::min<std::size_t>(got, 4096));
        saw_first_ = true;
        first_read_bytes_ = got;
        first_read_newlines_ = static_cast<std::size_t>(std::count(buf_.get(), buf_.get() + got, '\n'));
      }
      end_ += got;
      std::memset(buf_.get() + end_, 0, kPad);
    }
  }

  // The size of the first read, and its newlines (the lines per byte of the stream's start).
  std::size_t FirstReadBytes() const { return first_read_bytes_; }
  std::size_t FirstReadNewlines() const { return first_read_newlines_; }

  // The first bytes of the stream (valid only until the next Next()).
  bool LooksBinary() const {
    return saw_first_ && std::memchr(first_bytes_.data(), '\0', first_bytes_.size()) != nullptr;
  }

 private:
  ByteSource& src_;
  std::size_t max_line_;
  std::size_t cap_;
  std::unique_ptr<char[]> buf_;
  std::size_t begin_ = 0, end_ = 0;
  bool eof_ = false;
  bool discarding_ = false;
  std::size_t discarded_ = 0;
  std::size_t first_read_bytes_ = 0, first_read_newlines_ = 0;
  bool first_read_ = true;
  bool saw_first_ = false;
  std::string_view first_bytes_;
};

// Field separators (and the '\r' of CRLF files), as a table: one load per byte.
struct BlankTable {
  bool blank[256] = {};
  constexpr BlankTable() { blank[' '] = blank['\t'] = blank['\r'] = true; }
};
constexpr BlankTable kBlanks;
inline bool IsBlank(char c) { return kBlanks.blank[static_cast<unsigned char>(c)]; }

// The end of the field at p: its first separator, or `end`. Eight bytes at a time: every
// separator is below 0x21, and the bytes below 0x21 of a word are found as "has a zero byte" finds
// zeros (Hacker's Delight 6-1; a borrow can only flag bytes after the first true one). The line's
// buffer is readable past its end (its '\n', or LineSplitter::kPad zero bytes).
inline const char* SkipField(const char* p, const char* end) {
  if constexpr (std::endian::native == std::endian::little) {
    constexpr std::uint64_t kOnes = 0x0101010101010101ull, kHigh = 0x8080808080808080ull;
    while (p < end) {
      const std::uint64_t w = detail::Load8(p);
      const std::uint64_t low = (w - 0x21 * kOnes) & ~w & kHigh;
      if (low == 0) {
        p += 8;
        continue;
      }
      const char* q = p + (std::countr_zero(low) >> 3);
      if (q >= end) return end;
      if (IsBlank(*q)) return q;
      p = q + 1;  // a control byte inside the field, not a separator
    }
    return end;
  }
  while (p < end && !IsBlank(*p)) ++p;
  return p;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (IsBlank(s.front()))) s.remove_prefix(1);
  while (!s.empty() && (IsBlank(s.back()))) s.remove_suffix(1);
  return s;
}

// A bad data line: either thrown or, when skipping, counted.
struct LineError {
  std::string message;
};

class Parser {
 public:
  // expected_lines: how many lines to reserve the columns for (at most what `bytes` can hold);
  // kEstimateLines: from the lines per byte of the stream's first read, for a stream of `bytes`.
  static constexpr std::size_t kEstimateLines = 0;
  Parser(const std::string& name, const LogReadOptions& opt, std::size_t expected_lines, std::size_t bytes)
      : name_(name), opt_(opt), expected_lines_(expected_lines), bytes_(bytes) {
    result_.data.set_source(name);
  }

  LogReadResult Run(ByteSource& src) {
    LineSplitter split(src, opt_.max_line_bytes);
    split_ = &split;
    LineSplitter::Line line{};
    bool any_bytes = false;
    while (split.Next(&line)) {
      ++lineno_;
      if (lineno_ == 1 && split.LooksBinary()) {
        throw Error(name_, 1, "binary data (NUL bytes): not a crossid text log");
      }
      any_bytes = any_bytes || line.length > 0 || line.terminated;
      HandleLine(line);
    }
    result_.report.lines = lineno_;
    if (!any_bytes) throw Error(name_, "empty file: no header and no samples");
    if (!columns_set_) SetColumns(DefaultColumns(), 0);
    if (result_.data.empty()) {
      throw Error(name_,
                  result_.report.skipped_count
                      ? fmt::format("no valid samples ({} bad lines skipped)", result_.report.skipped_count)
                      : std::string("no samples: the log has a header but no data lines"));
    }
    result_.report.data_lines = result_.data.size();
    return std::move(result_);
  }

 private:
  void HandleLine(const LineSplitter::Line& line) {
    if (line.overlong) {
      BadLine(line, fmt::format("line is {} bytes long, over the limit of {} bytes: not a log line",
                                line.length, opt_.max_line_bytes));
      return;
    }
    std::string_view s = line.text;
    std::size_t i = 0;
    while (i < s.size() && IsBlank(s[i])) ++i;
    if (i == s.size()) return;  // blank line
    if (s[i] == '#') {
      HandleHeader(s.substr(i + 1));
      return;
    }
    if (!columns_set_) SetColumns(DefaultColumns(), 0);
    HandleData(line, s.substr(i));
  }

  void HandleHeader(std::string_view body) {
    if (std::memchr(body.data(), '\0', body.size())) {
      throw Error(name_, lineno_, "binary data (NUL byte) in a header line: not a crossid text log");
    }
    body = Trim(body);
    if (body.substr(0, 11) == "crossid-log" && (body.size() == 11 || IsBlank(body[11]))) {
      const auto ver = Trim(body.substr(11));
      if (ver != "1") {
        throw Error(name_, lineno_,
                    fmt::format("unsupported log version {} (this crossid reads version 1)",
                                QuoteForMessage(ver.data(), ver.size())));
      }
      return;
    }
    const auto colon = body.find(':');
    if (colon == std::string_view::npos) return;  // a comment
    const auto key = Trim(body.substr(0, colon));
    if (!IsMetadataKey(key)) return;  // a comment that happens to hold a colon
    const auto value = Trim(body.substr(colon + 1));
    if (key == "columns") {
      if (columns_set_) {
        throw Error(name_, lineno_,
                    columns_line_
                        ? fmt::format("a second \"# columns:\" line (the first is line {})", columns_line_)
                        : std::string("\"# columns:\" after the first data line: the "
                                      "header must come before the samples"));
      }
      std::vector<std::string> names;
      std::size_t p = 0;
      while (p < value.size()) {
        while (p < value.size() && IsBlank(value[p])) ++p;
        std::size_t q = p;
        while (q < value.size() && !IsBlank(value[q])) ++q;
        if (q > p) names.emplace_back(value.substr(p, q - p));
        p = q;
      }
      SetColumns(names, lineno_);
      return;
    }
    std::string v(value);
    if (key == "rate_hz") {
      const auto r = ParseDouble(value);
      if (!r || !std::isfinite(*r) || *r <= 0) {
        throw Error(name_, lineno_,
                    fmt::format("rate_hz must be a positive number, found {}", QuoteForMessage(v)));
      }
    } else if (key == "gyro_mode") {
      if (value != "hover" && value != "cruise") {
        throw Error(name_, lineno_,
                    fmt::format("gyro_mode must be hover or cruise, found {}", QuoteForMessage(v)));
      }
    }
    result_.data.metadata().Set(std::string(key), v);
  }

  void SetColumns(const std::vector<std::string>& names, std::size_t line) {
    if (names.empty()) throw Error(name_, line, "\"# columns:\" names no columns");
    int t_index = -1;
    for (std::size_t i = 0; i < names.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        if (names[j] == names[i]) {
          throw Error(name_, line,
                      fmt::format("column {} is named twice (columns {} and {})", names[i], j + 1, i + 1));
        }
      }
      if (names[i] == "t") t_index = static_cast<int>(i);
    }
    if (t_index < 0) throw Error(name_, line, "\"# columns:\" has no t column: every sample needs a time");
    columns_set_ = true;
    columns_line_ = line;
    result_.report.default_layout = (line == 0);
    ncols_ = names.size();
    t_index_ = static_cast<std::size_t>(t_index);
    row_.assign(ncols_, 0.0);
    auto& data = result_.data;
    // A sample line holds ncols values of at least one byte and their separators: never reserve
    // more samples than the bytes can hold (blank lines or a short-lined head would otherwise
    // size the columns).
    std::size_t lines = expected_lines_;
    if (lines == kEstimateLines) {
      // The first read's lines per byte, a tenth more (a file of shorter lines further on grows
      // its columns); exact when that read was the whole stream.
      const std::size_t got = split_->FirstReadBytes(), newlines = split_->FirstReadNewlines();
      lines = newlines + 1;
      if (got > 0 && got < bytes_) {
        const double per_byte = static_cast<double>(newlines + 1) / static_cast<double>(got);
        lines = static_cast<std::size_t>(1.1 * per_byte * static_cast<double>(bytes_)) + 64;
      }
    }
    const std::size_t reserve = std::min(lines, bytes_ / (2 * ncols_) + 1);
    ReserveLarge(data.mutable_t(), reserve);
    targets_.assign(ncols_, nullptr);
    wanted_.assign(ncols_, opt_.columns.empty());
    wanted_[t_index_] = true;
    for (const std::string& c : opt_.columns)
      for (std::size_t i = 0; i < ncols_; ++i)
        if (names[i] == c) wanted_[i] = true;
    auto& chans = data.mutable_channels();
    chans.reserve(static_cast<std::size_t>(std::count(wanted_.begin(), wanted_.end(), true)) - 1);
    for (std::size_t i = 0; i < ncols_; ++i) {
      if (i == t_index_ || !wanted_[i]) continue;
      chans.push_back({names[i], {}});
      ReserveLarge(chans.back().values, reserve);
    }
    targets_[t_index_] = &data.mutable_t();
    std::size_t c = 0;
    for (std::size_t i = 0; i < ncols_; ++i) {
      if (i != t_index_ && wanted_[i]) targets_[i] = &chans[c++].values;
    }
    all_wanted_ = opt_.columns.empty();
    names_ = names;
  }

  void HandleData(const LineSplitter::Line& line, std::string_view s) {
    const char* p = s.data();
    const char* end = s.data() + s.size();
    std::size_t k = 0;
    std::size_t bad_field = 0;  // 1-based, 0 = none
    std::string_view bad_text;
    while (true) {
      while (p < end && IsBlank(*p)) ++p;
      if (p == end) break;
      if (!all_wanted_ && k < ncols_ && !wanted_[k]) {
        p = SkipField(p, end);  // a column not asked for: counted, not parsed
        ++k;
        continue;
      }
      if (k < ncols_ && bad_field == 0) {
        // The common case in one scan: a plain decimal followed by a separator (numbers.h).
        const char* q = ScanSimpleDecimalPadded(p, end, &row_[k]);
        if (q && (q == end || IsBlank(*q))) {
          ++k;
          p = q;
          continue;
        }
      }
      const char* q = p;
      while (q < end && !IsBlank(*q)) ++q;
      if (k < ncols_ && bad_field == 0) {
        if (double v = 0; [&] {
              const auto r = std::from_chars(p, q, v);
              return r.ptr == q && r.ec == std::errc() && std::isfinite(v);
            }()) {
          row_[k] = v;
        } else if (auto slow = ParseDouble(std::string_view(p, static_cast<std::size_t>(q - p)))) {
          row_[k] = *slow;  // "+1.0" or a plain nan
        } else {
          bad_field = k + 1;
          bad_text = std::string_view(p, static_cast<std::size_t>(q - p));
        }
      }
      ++k;
      p = q;
    }
    if (k != ncols_) {
      BadLine(line, fmt::format("expected {} fields, found {}", ncols_, k));
      return;
    }
    if (bad_field) {
      const std::string& col = ColumnName(bad_field - 1);
      BadLine(line, fmt::format("field {} ({}) is not a number: {}", bad_field, col,
                                QuoteForMessage(bad_text.data(), bad_text.size())));
      return;
    }
    const double t = row_[t_index_];
    if (std::isnan(t)) {
      BadLine(line, "t is nan: every sample needs a time");
      return;
    }
    const auto& tv = result_.data.t();
    if (!tv.empty() && !(t > tv.back())) {
      BadLine(line, fmt::format("t = {} does not increase (the previous sample, line {}, has t = {})", t,
                                last_data_line_, tv.back()));
      return;
    }
    for (std::size_t i = 0; i < ncols_; ++i)
      if (targets_[i]) targets_[i]->push_back(row_[i]);
    last_data_line_ = lineno_;
  }

  const std::string& ColumnName(std::size_t col) const { return names_[col]; }

  void BadLine(const LineSplitter::Line& line, std::string message) {
    if (!line.terminated) {
      // The last bytes of the file, not ended by a newline: a write cut off by a power loss.
      result_.report.warnings.push_back(
          {lineno_, fmt::format("cut-off last line dropped ({}; no final newline: the logger "
                                "stopped mid-write?)",
                                message)});
      return;
    }
    if (!opt_.skip_bad_lines) throw Error(name_, lineno_, message);
    ++result_.report.skipped_count;
    if (result_.report.skipped.size() < LogReadReport::kMaxListed) {
      result_.report.skipped.push_back({lineno_, std::move(message)});
    }
  }

  const std::string& name_;
  const LogReadOptions& opt_;
  std::size_t expected_lines_;
  std::size_t bytes_;
  const LineSplitter* split_ = nullptr;
  LogReadResult result_;
  std::size_t lineno_ = 0;
  bool columns_set_ = false;
  std::size_t columns_line_ = 0;
  std::size_t ncols_ = 0;
  std::size_t t_index_ = 0;
  std::vector<double> row_;
  std::vector<std::vector<double>*> targets_;  // null for a column not asked for
  std::vector<bool> wanted_;
  bool all_wanted_ = true;
  std::vector<std::string> names_;
  std::size_t last_data_line_ = 0;
};

void CheckOptions(const LogReadOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw Error("log reader: " + why);
}

}  // namespace

bool IsMetadataKey(std::string_view k) {
  if (k.empty()) return false;
  if (!(std::isalpha(static_cast<unsigned char>(k[0])) || k[0] == '_')) return false;
  for (char c : k) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) return false;
  }
  return true;
}

bool LogReadOptions::IsValid(std::string* why) const {
  if (max_line_bytes < 64 || max_line_bytes > (std::size_t{1} << 28)) {
    if (why) *why = "max_line_bytes must be between 64 B and 256 MiB";
    return false;
  }
  return true;
}

LogReadResult ParseLog(std::string_view text, const std::string& name, const LogReadOptions& options) {
  CheckOptions(options);
  const std::size_t lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1;
  MemorySource src(text);
  return Parser(name, options, lines, text.size()).Run(src);
}

LogReadResult ReadLog(const std::string& path, const LogReadOptions& options) {
  CheckOptions(options);
  // O_NONBLOCK: a FIFO without a writer must not hang before the check below.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw Error(path, std::string("cannot open: ") + std::strerror(errno));
  FileSource src(fd, path);
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode)) throw Error(path, "is a folder, not a log file");
  if (!S_ISREG(st.st_mode)) {
    throw Error(path,
                "is not a regular file (a device, FIFO or socket): the reader needs a file of known size");
  }
  if (const int flags = ::fcntl(fd, F_GETFL); flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  // One pass. The columns are reserved once from the lines per byte of the first read (1 MiB,
  // into the parse's own buffer: no copy of it, no second buffer to fault in), a tenth more
  // than the estimate, their pages mapped at once; a file of shorter lines further on grows its
  // columns. Counting the lines first meant reading the file twice, a third of the read's time
  // on these machines; reading it whole into one buffer costs its page faults.
  return Parser(path, options, Parser::kEstimateLines,
                static_cast<std::size_t>(std::max<off_t>(st.st_size, 0)))
      .Run(src);
}

}  // namespace crossid
