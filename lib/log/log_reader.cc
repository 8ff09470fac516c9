#include "log/log_reader.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <atomic>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <thread>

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

// The bytes [begin, end) of an open file, read with pread (several sources share one descriptor).
class FileSource : public ByteSource {
 public:
  FileSource(int fd, const std::string& name, std::size_t begin, std::size_t end)
      : fd_(fd), name_(name), pos_(begin), end_(end) {}
  std::size_t Read(char* dst, std::size_t n) override {
    n = std::min(n, end_ - pos_);
    if (n == 0) return 0;
    for (;;) {
      const ssize_t r = ::pread(fd_, dst, n, static_cast<off_t>(pos_));
      if (r >= 0) {
        pos_ += static_cast<std::size_t>(r);
        if (r == 0) end_ = pos_;  // the file shrank under us: its end is here
        return static_cast<std::size_t>(r);
      }
      if (errno == EINTR) continue;
      throw Error(name_, std::string("read failed: ") + std::strerror(errno));
    }
  }

 private:
  int fd_;
  const std::string& name_;
  std::size_t pos_, end_;
};

// Closes a descriptor when it goes out of scope.
struct FdCloser {
  int fd;
  ~FdCloser() { ::close(fd); }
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

// The set bits of every byte value.
struct BitCounts {
  unsigned char n[256] = {};
  constexpr BitCounts() {
    for (int i = 1; i < 256; ++i) n[i] = static_cast<unsigned char>(n[i / 2] + (i & 1));
  }
  constexpr unsigned char operator[](unsigned i) const { return n[i]; }
};
constexpr BitCounts kBits;

// From p, at a field's first byte, past `n` fields: returns the first byte of the field after them
// (or `end`), and in *passed how many were passed (fewer than n only at the line's end). Sixteen
// bytes at a time where SSE2 is (every x86-64): the separators' mask, and a field begins where a
// separator is followed by another byte.
inline const char* SkipFields(const char* p, const char* end, std::size_t n, std::size_t* passed) {
  std::size_t want = n + 1;  // the field starts to find: this one, then n more
#if defined(__SSE2__)
  unsigned carry = 1;  // the byte before p is taken as a separator: p starts a field
  while (end - p >= 16) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const __m128i sep = _mm_or_si128(
        _mm_or_si128(_mm_cmpeq_epi8(v, _mm_set1_epi8(' ')), _mm_cmpeq_epi8(v, _mm_set1_epi8('\t'))),
        _mm_cmpeq_epi8(v, _mm_set1_epi8('\r')));
    const auto blank = static_cast<unsigned>(_mm_movemask_epi8(sep));
    unsigned starts = ~blank & ((blank << 1) | carry) & 0xFFFFu;
    const std::size_t c = kBits[starts & 0xFFu] + kBits[starts >> 8];  // (baseline x86-64 has no popcnt)
    if (c >= want) {
      while (--want) starts &= starts - 1;
      *passed = n;
      return p + std::countr_zero(starts);
    }
    want -= c;
    carry = blank >> 15;
    p += 16;
  }
  // The last bytes one at a time (carry: whether the byte before p is a separator).
  bool prev_blank = carry != 0;
  for (; p < end; ++p) {
    const bool b = IsBlank(*p);
    if (!b && prev_blank && --want == 0) {
      *passed = n;
      return p;
    }
    prev_blank = b;
  }
  *passed = n + 1 - want;
  return end;
#else
  std::size_t k = 0;
  while (k < n && p < end) {
    p = SkipField(p, end);
    ++k;
    while (p < end && IsBlank(*p)) ++p;
  }
  *passed = k;
  return p;
#endif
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
    Feed(src);
    return Finish();
  }

  // Parses every line of `src`, continuing from the lines fed before.
  void Feed(ByteSource& src) {
    LineSplitter split(src, opt_.max_line_bytes);
    split_ = &split;
    LineSplitter::Line line{};
    while (split.Next(&line)) {
      ++lineno_;
      if (lineno_ == 1 && !fragment_ && split.LooksBinary()) {
        throw Error(name_, 1, "binary data (NUL bytes): not a crossid text log");
      }
      any_bytes_ = any_bytes_ || line.length > 0 || line.terminated;
      if (fragment_ && cancel_ && (lineno_ & 4095) == 0 && cancel_->load(std::memory_order_relaxed)) {
        throw FragmentAbort{};
      }
      HandleLine(line);
    }
    split_ = nullptr;
  }

  LogReadResult Finish() {
    result_.report.lines = lineno_;
    if (!any_bytes_) throw Error(name_, "empty file: no header and no samples");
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

  // A part of a file read by another thread (ReadInParts): data lines only, in the columns `names`
  // the header set; anything else (a header line, a malformed line, `cancel` raised) throws
  // FragmentAbort.
  struct FragmentAbort {};
  void BecomeFragment(const std::vector<std::string>& names, const std::atomic<bool>* cancel) {
    fragment_ = true;
    cancel_ = cancel;
    SetColumns(names, 1);
  }
  const std::vector<std::string>& Names() const { return names_; }
  // Of the columns' reserved storage, only the first `fraction` is mapped at once (ReserveLarge);
  // the parts read by other threads map the rest (MapShare), each its own share.
  void MapOnlyFirst(double fraction) { mapped_fraction_ = fraction; }
  // The columns' reserved storage (taken when the columns are set, in this thread: another may
  // then map its pages while this one fills them; were a column to grow and move, mapping the old
  // storage's pages would change nothing).
  struct Storage {
    double* data;
    std::size_t capacity;
  };
  std::vector<Storage> ColumnStorage() {
    std::vector<Storage> out;
    for (std::vector<double>* v : targets_)
      if (v) out.push_back({v->data(), v->capacity()});
    return out;
  }
  // The lines `bytes` more of the stream may hold, from the lines per byte of its first read (a
  // tenth more).
  std::size_t LinesFor(std::size_t bytes) const {
    return static_cast<std::size_t>(1.1 * lines_per_byte_ * static_cast<double>(bytes)) + 64;
  }
  // Called once, when the columns are set (the parts of a file can then start).
  std::function<void()> on_columns;

  // Takes `part`, the fragment read after the lines fed so far, when it follows them: its first
  // time after the last one. Returns false (and takes nothing) otherwise.
  bool Append(Parser& part) {
    const auto& t = result_.data.t();
    const auto& pt = part.result_.data.t();
    if (!t.empty() && !pt.empty() && !(pt.front() > t.back())) return false;
    for (std::size_t i = 0; i < ncols_; ++i) {
      if (!targets_[i]) continue;
      targets_[i]->insert(targets_[i]->end(), part.targets_[i]->begin(), part.targets_[i]->end());
    }
    if (part.last_data_line_) last_data_line_ = lineno_ + part.last_data_line_;
    lineno_ += part.lineno_;
    any_bytes_ = any_bytes_ || part.any_bytes_;
    return true;
  }

 private:
  void HandleLine(const LineSplitter::Line& line) {
    if (line.overlong) {
      if (fragment_) throw FragmentAbort{};
      BadLine(line, fmt::format("line is {} bytes long, over the limit of {} bytes: not a log line",
                                line.length, opt_.max_line_bytes));
      return;
    }
    std::string_view s = line.text;
    std::size_t i = 0;
    while (i < s.size() && IsBlank(s[i])) ++i;
    if (i == s.size()) return;  // blank line
    if (s[i] == '#') {
      if (fragment_) throw FragmentAbort{};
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
    result_.report.columns = names;
    ncols_ = names.size();
    t_index_ = static_cast<std::size_t>(t_index);
    row_.assign(ncols_, 0.0);
    auto& data = result_.data;
    // A sample line holds ncols values of at least one byte and their separators: never reserve
    // more samples than the bytes can hold (blank lines or a short-lined head would otherwise
    // size the columns).
    std::size_t lines = expected_lines_;
    if (lines == kEstimateLines && split_) {
      // The first read's lines per byte, a tenth more (a file of shorter lines further on grows
      // its columns); exact when that read was the whole stream.
      const std::size_t got = split_->FirstReadBytes(), newlines = split_->FirstReadNewlines();
      lines = newlines + 1;
      if (got > 0) lines_per_byte_ = static_cast<double>(newlines + 1) / static_cast<double>(got);
      if (got > 0 && got < bytes_) lines = LinesFor(bytes_);
    } else if (lines == kEstimateLines) {
      lines = 1;  // no line read (an empty stream): nothing to reserve for
    }
    const std::size_t reserve = std::min(lines, bytes_ / (2 * ncols_) + 1);
    Reserve(data.mutable_t(), reserve);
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
      Reserve(chans.back().values.Mutable(), reserve);
    }
    targets_[t_index_] = &data.mutable_t();
    std::size_t c = 0;
    for (std::size_t i = 0; i < ncols_; ++i) {
      if (i != t_index_ && wanted_[i]) targets_[i] = &chans[c++].values.Mutable();
    }
    kept_.clear();
    for (std::size_t i = 0; i < ncols_; ++i)
      if (targets_[i]) kept_.push_back({i, targets_[i]});
    all_wanted_ = opt_.columns.empty();
    unwanted_run_.assign(ncols_ + 1, 0);
    for (std::size_t i = ncols_; i-- > 0;) unwanted_run_[i] = wanted_[i] ? 0 : unwanted_run_[i + 1] + 1;
    names_ = names;
    if (on_columns) on_columns();
  }

  // The column's storage for n values, the pages of its first share mapped (MapOnlyFirst).
  void Reserve(std::vector<double>& v, std::size_t n) const {
    ReserveLarge(v, n, static_cast<std::size_t>(mapped_fraction_ * static_cast<double>(n)) + 512);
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
        // The columns not asked for up to the next one asked for: counted, not parsed.
        std::size_t passed = 0;
        p = SkipFields(p, end, unwanted_run_[k], &passed);
        k += passed;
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
      const char* q = SkipField(p, end);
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
    for (const auto& [i, column] : kept_) column->push_back(row_[i]);
    last_data_line_ = lineno_;
  }

  const std::string& ColumnName(std::size_t col) const { return names_[col]; }

  void BadLine(const LineSplitter::Line& line, std::string message) {
    if (fragment_) throw FragmentAbort{};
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
  std::vector<std::vector<double>*> targets_;                       // null for a column not asked for
  std::vector<std::pair<std::size_t, std::vector<double>*>> kept_;  // the others, and their fields
  std::vector<bool> wanted_;
  std::vector<std::size_t> unwanted_run_;  // from each column, how many in a row are not asked for
  bool all_wanted_ = true;
  std::vector<std::string> names_;
  std::size_t last_data_line_ = 0;
  bool any_bytes_ = false;
  double lines_per_byte_ = 0;
  double mapped_fraction_ = 1;
  bool fragment_ = false;
  const std::atomic<bool>* cancel_ = nullptr;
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

namespace {

// How many threads read a file of `size` bytes (LogReadOptions::parallel_min_bytes, read_threads).
std::size_t ReadThreads(std::size_t size, const LogReadOptions& o) {
  if (size < o.parallel_min_bytes) return 1;
  const std::size_t cores = o.read_threads ? o.read_threads : std::thread::hardware_concurrency();
  return std::clamp<std::size_t>(cores, 1, 8);
}

// Where the parts of a file of `size` bytes begin: the first at 0, each other just after the first
// newline at or after an equal cut; fewer parts where no newline is found within a line's length.
std::vector<std::size_t> PartStarts(int fd, const std::string& name, std::size_t size, std::size_t parts,
                                    const LogReadOptions& o) {
  std::vector<std::size_t> starts{0};
  std::vector<char> buf(std::size_t{1} << 16);
  for (std::size_t k = 1; k < parts; ++k) {
    std::size_t at = std::max(size * k / parts, starts.back() + 1) - 1;  // look from the byte before
    bool found = false;
    FileSource src(fd, name, at, std::min(size, at + o.max_line_bytes + 1));
    while (!found) {
      const std::size_t got = src.Read(buf.data(), buf.size());
      if (got == 0) break;
      if (const void* nl = std::memchr(buf.data(), '\n', got)) {
        at += static_cast<std::size_t>(static_cast<const char*>(nl) - buf.data()) + 1;
        found = true;
      } else {
        at += got;
      }
    }
    if (!found || at >= size) break;
    starts.push_back(at);
  }
  return starts;
}

// Maps the pages of [begin, end) (fractions) of a column's storage, and a page beyond.
void MapShare(const Parser::Storage& c, double begin, double end) {
  const auto at = [&](double f) { return static_cast<std::size_t>(f * static_cast<double>(c.capacity)); };
  const std::size_t b = at(begin), e = std::min(c.capacity, at(end) + 512);
  if (e > b) PopulatePages(c.data + b, (e - b) * sizeof(double));
}

// Reads a file of `threads` * 4 parts with `threads` threads. This one reads the first part (the
// header's); once the header has set the columns, the others are shared out (each thread takes the
// next part not yet taken, so a slower thread takes fewer) and each is parsed as a fragment
// (Parser::BecomeFragment) into columns of its own; then they are joined in order, and any part
// not taken is read again here, after the ones before it.
LogReadResult ReadInParts(int fd, const std::string& path, const LogReadOptions& o, std::size_t size,
                          std::size_t threads) {
  const std::vector<std::size_t> starts = PartStarts(fd, path, size, 4 * threads, o);
  const std::size_t n = starts.size();
  const auto end_of = [&](std::size_t k) { return k + 1 < n ? starts[k + 1] : size; };
  const auto share = [&](std::size_t at) { return static_cast<double>(at) / static_cast<double>(size); };
  Parser head(path, o, Parser::kEstimateLines, size);
  head.MapOnlyFirst(share(end_of(0)));  // the others map their shares of the head's columns
  std::atomic<bool> cancel{false};
  std::atomic<std::size_t> next{1};
  std::vector<std::unique_ptr<Parser>> parts(n);
  // Each part's state: 0 not read yet, 1 read whole, 2 not taken (its slots written by the thread
  // that took it alone, then published by this flag).
  std::vector<std::atomic<char>> state(n);
  std::vector<std::string> names;
  std::vector<Parser::Storage> storage;
  const auto parse = [&](std::size_t k) {
    char result = 2;
    try {
      for (const Parser::Storage& c : storage) MapShare(c, share(starts[k]), share(end_of(k)));
      const std::size_t bytes = end_of(k) - starts[k];
      parts[k] = std::make_unique<Parser>(path, o, head.LinesFor(bytes), bytes);
      parts[k]->BecomeFragment(names, &cancel);
      FileSource src(fd, path, starts[k], end_of(k));
      parts[k]->Feed(src);
      result = 1;
    } catch (...) {
      // not taken: read again by the first thread, which reports what is wrong
    }
    state[k].store(result);
    state[k].notify_one();
  };
  // The other threads take the parts in order until none is left.
  const auto work = [&] {
    for (std::size_t k = next++; k < n; k = next++) parse(k);
  };
  std::vector<std::thread> pool;
  struct Joiner {
    std::atomic<bool>& cancel;
    std::vector<std::thread>& pool;
    void Join() {
      for (std::thread& t : pool) t.join();
      pool.clear();
    }
    ~Joiner() {
      cancel = true;  // an error here: the parts stop at their next check
      Join();
    }
  } joiner{cancel, pool};
  bool first = true;
  head.on_columns = [&] {
    if (!first) return;
    names = head.Names();
    storage = head.ColumnStorage();
    for (std::size_t k = 1; k < threads && k < n; ++k) pool.emplace_back(work);
  };
  {
    FileSource src(fd, path, 0, end_of(0));
    head.Feed(src);
  }
  first = false;
  // Then the parts in order: each taken as soon as it is read and its columns freed (only the
  // parts being read, or read ahead, are held beside the head's columns).
  const bool shared = !pool.empty();
  for (std::size_t k = 1; k < n; ++k) {
    if (shared) {
      if (std::size_t free = k; next.compare_exchange_strong(free, k + 1)) parse(k);
      // While another thread reads it, this one reads the next part nobody has begun.
      while (state[k].load() == 0) {
        if (const std::size_t j = next++; j < n) {
          parse(j);
        } else {
          state[k].wait(0);
        }
      }
    }
    if (!(state[k].load() == 1 && head.Append(*parts[k]))) {
      FileSource src(fd, path, starts[k], end_of(k));
      head.Feed(src);
    }
    parts[k].reset();
  }
  joiner.Join();
  return head.Finish();
}

}  // namespace

namespace {
const MemoryLogs* g_memory_logs = nullptr;

// A registered dataset as ReadLog of a file of it reads it: the asked-for columns (all without a
// list) copied, the report's columns every channel.
LogReadResult FromMemory(const Dataset& d, const std::string& name, const LogReadOptions& o) {
  LogReadResult r;
  r.data = Dataset(name);
  r.data.metadata() = d.metadata();
  r.data.set_t(d.t());
  r.report.columns.push_back("t");
  for (const Channel& c : d.channels()) {
    r.report.columns.push_back(c.name);
    if (o.columns.empty() || std::find(o.columns.begin(), o.columns.end(), c.name) != o.columns.end())
      r.data.AddChannel(c.name, c.values);
  }
  r.report.lines = r.report.data_lines = d.size();
  return r;
}
}  // namespace

MemoryLogs::MemoryLogs(std::vector<std::pair<std::string, const Dataset*>> logs)
    : logs_(std::move(logs)), previous_(g_memory_logs) {
  g_memory_logs = this;
}

MemoryLogs::~MemoryLogs() { g_memory_logs = previous_; }

const Dataset* MemoryLogs::Find(const std::string& name) {
  if (!g_memory_logs) return nullptr;
  for (const auto& [n, d] : g_memory_logs->logs_)
    if (n == name) return d;
  return nullptr;
}

LogReadResult ReadLog(const std::string& path, const LogReadOptions& options) {
  CheckOptions(options);
  if (const Dataset* d = MemoryLogs::Find(path)) return FromMemory(*d, path, options);
  // O_NONBLOCK: a FIFO without a writer must not hang before the check below.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw Error(path, std::string("cannot open: ") + std::strerror(errno));
  const FdCloser closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISDIR(st.st_mode)) throw Error(path, "is a folder, not a log file");
  if (!S_ISREG(st.st_mode)) {
    throw Error(path,
                "is not a regular file (a device, FIFO or socket): the reader needs a file of known size");
  }
  if (const int flags = ::fcntl(fd, F_GETFL); flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  const auto size = static_cast<std::size_t>(std::max<off_t>(st.st_size, 0));
  // A big file in parts, one thread each (LogReadOptions::parallel_min_bytes).
  if (const std::size_t threads = ReadThreads(size, options); threads > 1)
    return NamingOutOfMemory(path, [&] { return ReadInParts(fd, path, options, size, threads); });
  // One pass. The columns are reserved once from the lines per byte of the first read (1 MiB,
  // into the parse's own buffer: no copy of it, no second buffer to fault in), a tenth more
  // than the estimate, their pages mapped at once; a file of shorter lines further on grows its
  // columns. Counting the lines first meant reading the file twice, a third of the read's time
  // on these machines; reading it whole into one buffer costs its page faults.
  FileSource src(fd, path, 0, std::numeric_limits<std::size_t>::max());
  return NamingOutOfMemory(path,
                           [&] { return Parser(path, options, Parser::kEstimateLines, size).Run(src); });
}

}  // namespace crossid
