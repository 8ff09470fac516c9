#include "common/csv.h"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <limits>
#include <optional>
#include <string_view>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "common/text.h"

namespace crossid {

const std::vector<double>* CsvTable::Find(const std::string& n) const {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == n) return &columns[i];
  }
  return nullptr;
}

bool ParseCsvNumber(const std::string& cell, double* out) {
  if (const auto v = ParseDouble(cell)) {
    *out = *v;
    return true;
  }
  std::string t = cell;
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const bool neg = !t.empty() && t[0] == '-';
  if (!t.empty() && (t[0] == '-' || t[0] == '+')) t.erase(0, 1);
  if (t == "inf" || t == "infinity") {
    *out = neg ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return true;
  }
  if (t == "nan") {
    *out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  return false;
}

namespace {

bool IsGzip(const std::string& path) {
  const std::string head = ReadFileHead(path, 2);
  return head.size() == 2 && static_cast<unsigned char>(head[0]) == 0x1f &&
         static_cast<unsigned char>(head[1]) == 0x8b;
}

// The bytes of a file, through zlib as they are read when it is gzip. Inflation stops past 100 times
// the compressed size (and 64 MiB): text of numbers deflates 3 to 10 times; 1 GiB of zeros is 1 MB
// compressed (issue 34). The trailer (CRC-32 and length) is checked by zlib at the end.
class TextStream {
 public:
  explicit TextStream(const std::string& path) : path_(path) {
    if (!IsGzip(path)) {
      file_.emplace(path);
      return;
    }
    FileReader probe(path);  // a regular file, checked as every read checks it
    packed_ = probe.size();
    gz_ = gzopen(path.c_str(), "rb");
    if (!gz_) throw Error(path, std::string("cannot open the gzip file: ") + std::strerror(errno));
    gzbuffer(gz_, 1 << 20);
    constexpr std::uint64_t kMaxRatio = 100, kFloor = std::uint64_t{64} << 20,
                            kCeiling = std::uint64_t{4} << 30;
    limit_ = std::min(kCeiling, std::max(kFloor, kMaxRatio * packed_));
  }
  ~TextStream() {
    if (gz_) gzclose(gz_);
  }
  TextStream(const TextStream&) = delete;
  TextStream& operator=(const TextStream&) = delete;

  // Up to n bytes; 0 at the end.
  std::size_t Read(char* out, std::size_t n) {
    if (file_) return file_->Read(out, n);
    const int got = gzread(gz_, out, static_cast<unsigned>(std::min<std::size_t>(n, 1u << 30)));
    if (got < 0) {
      int code = 0;
      throw Error(path_, std::string("not a valid gzip file: ") + gzerror(gz_, &code));
    }
    inflated_ += static_cast<std::uint64_t>(got);
    if (inflated_ > limit_) {
      throw Error(path_, fmt::format("decompresses to more than {} MiB from {} bytes (at most 100 times its "
                                     "size, and 64 MiB, are read): a gzip bomb, or not a log; refused",
                                     limit_ >> 20, packed_));
    }
    if (got == 0) {
      // A stream that ends before its end (a truncated download or copy): zlib hands out what it had
      // and says so only here (Z_BUF_ERROR, "unexpected end of file"); the rows it held would import
      // as a shorter flight with nothing said.
      int code = Z_OK;
      const std::string msg = gzerror(gz_, &code);
      if (code != Z_OK)
        throw Error(path_, fmt::format("the gzip stream is cut short ({}) after {} decompressed bytes: a "
                                       "truncated file; refused",
                                       msg, inflated_));
    }
    return static_cast<std::size_t>(got);
  }

 private:
  std::string path_;
  std::optional<FileReader> file_;
  gzFile gz_ = nullptr;
  std::uint64_t packed_ = 0, limit_ = 0, inflated_ = 0;
};

// Lines of a stream through a 1 MiB window; a line longer than the window is refused (a CSV row is
// a few hundred bytes; a file of one endless line is not a table).
template <typename Fill>
class Lines {
 public:
  Lines(const std::string& name, Fill fill) : name_(name), fill_(std::move(fill)), buf_(kWindow, '\0') {}
  // The next line without its '\n' (and '\r'); false at the end.
  bool Next(std::string_view* line) {
    for (;;) {
      if (const void* nl = std::memchr(buf_.data() + lo_, '\n', hi_ - lo_)) {
        const auto at = static_cast<std::size_t>(static_cast<const char*>(nl) - buf_.data());
        Take(lo_, at, line);
        lo_ = at + 1;
        return true;
      }
      if (eof_) {
        if (lo_ == hi_) return false;
        Take(lo_, hi_, line);
        lo_ = hi_;
        return true;
      }
      std::memmove(buf_.data(), buf_.data() + lo_, hi_ - lo_);
      hi_ -= lo_;
      lo_ = 0;
      if (hi_ == buf_.size())
        throw Error(name_, number_ + 1,
                    fmt::format("a line longer than {} MiB: not a CSV table", kWindow >> 20));
      const std::size_t got = fill_(buf_.data() + hi_, buf_.size() - hi_);
      if (got == 0) eof_ = true;
      hi_ += got;
    }
  }
  std::size_t number() const { return number_; }

 private:
  static constexpr std::size_t kWindow = std::size_t{1} << 20;
  void Take(std::size_t a, std::size_t b, std::string_view* line) {
    ++number_;
    if (b > a && buf_[b - 1] == '\r') --b;
    *line = std::string_view(buf_.data() + a, b - a);
  }
  std::string name_;
  Fill fill_;
  std::string buf_;
  std::size_t lo_ = 0, hi_ = 0, number_ = 0;
  bool eof_ = false;
};

std::string_view TrimBlanks(std::string_view c) {
  while (!c.empty() && c.front() == ' ') c.remove_prefix(1);
  while (!c.empty() && c.back() == ' ') c.remove_suffix(1);
  return c;
}

template <typename Fill>
CsvTable ParseLines(Lines<Fill>& lines, const std::string& name, const CsvOptions& options) {
  CsvTable t;
  std::string_view l;
  std::vector<std::string> f;
  while (lines.Next(&l)) {
    if (l.empty() || l[0] == '#') continue;
    f.clear();
    for (std::size_t a = 0;;) {
      const std::size_t b = l.find(',', a);
      f.emplace_back(TrimBlanks(l.substr(a, b == std::string_view::npos ? std::string_view::npos : b - a)));
      if (b == std::string_view::npos) break;
      a = b + 1;
    }
    if (t.names.empty()) {
      t.names = f;
      t.columns.assign(f.size(), {});
      continue;
    }
    if (f.size() != t.names.size()) {
      throw Error(name, lines.number(),
                  fmt::format("expected {} fields, found {}", t.names.size(), f.size()));
    }
    for (std::size_t i = 0; i < f.size(); ++i) {
      double v = 0;
      if (!ParseCsvNumber(f[i], &v)) {
        if (!options.allow_text_columns) {
          throw Error(name, lines.number(),
                      fmt::format("field {} ({}) is not a number: {}", i + 1, EscapeForTerminal(t.names[i]),
                                  QuoteForMessage(f[i])));
        }
        if (!t.text_columns.count(t.names[i])) t.text_columns[t.names[i]] = f[i];
        v = std::numeric_limits<double>::quiet_NaN();
      }
      t.columns[i].push_back(v);
    }
  }
  if (t.names.empty()) throw Error(name, "empty file: a CSV with a header line is needed");
  if (t.columns.empty() || t.columns[0].empty()) throw Error(name, "no data rows under the header");
  return t;
}

}  // namespace

std::string ReadTextMaybeGzip(const std::string& path) {
  if (!IsGzip(path)) return ReadWholeFile(path);
  TextStream in(path);
  std::string out;
  std::vector<char> buf(1 << 20);
  while (const std::size_t got = in.Read(buf.data(), buf.size())) out.append(buf.data(), got);
  return out;
}

CsvTable ParseCsv(const std::string& text, const std::string& name, const CsvOptions& options) {
  std::size_t at = 0;
  Lines lines(name, [&](char* out, std::size_t n) {
    const std::size_t k = std::min(n, text.size() - at);
    std::memcpy(out, text.data() + at, k);
    at += k;
    return k;
  });
  return ParseLines(lines, name, options);
}

CsvTable ReadCsv(const std::string& path, const CsvOptions& options) {
  // Streamed: a gzip file inflated as it is parsed, a plain one read through the window; memory is
  // the table's numbers.
  TextStream in(path);
  Lines lines(path, [&](char* out, std::size_t n) { return in.Read(out, n); });
  return NamingOutOfMemory(path, [&] { return ParseLines(lines, path, options); });
}

}  // namespace crossid
