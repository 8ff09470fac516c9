#include "common/csv.h"

#include <fmt/format.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>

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

std::string ReadTextMaybeGzip(const std::string& path) {
  const std::string head = ReadFileHead(path, 2);
  if (head.size() < 2 || static_cast<unsigned char>(head[0]) != 0x1f ||
      static_cast<unsigned char>(head[1]) != 0x8b) {
    return ReadWholeFile(path);
  }
  gzFile gz = gzopen(path.c_str(), "rb");
  if (!gz) throw Error(path, std::string("cannot open the gzip file: ") + std::strerror(errno));
  gzbuffer(gz, 1 << 20);
  std::string out;
  std::vector<char> buf(1 << 20);
  // Text of numbers deflates 3 to 10 times; a stream that inflates over 100 times its size (past 64
  // MiB) is a bomb (1 GiB of zeros is 1 MB compressed), refused before it fills memory (issue 34).
  std::error_code ec;
  const auto packed = std::filesystem::file_size(path, ec);
  constexpr std::size_t kMaxRatio = 100, kFloor = std::size_t{64} << 20, kCeiling = std::size_t{4} << 30;
  const std::size_t kLimit =
      std::min(kCeiling, std::max(kFloor, ec ? kCeiling : kMaxRatio * static_cast<std::size_t>(packed)));
  for (;;) {
    const int got = gzread(gz, buf.data(), static_cast<unsigned>(buf.size()));
    if (got < 0) {
      int code = 0;
      const std::string msg = gzerror(gz, &code);
      gzclose(gz);
      throw Error(path, "not a valid gzip file: " + msg);
    }
    if (got == 0) break;
    out.append(buf.data(), static_cast<std::size_t>(got));
    if (out.size() > kLimit) {
      gzclose(gz);
      throw Error(path,
                  fmt::format("decompresses to more than {} MiB from {} bytes (at most {} times its size, "
                              "and 64 MiB, are read): a gzip bomb, or not a log; refused",
                              kLimit >> 20, ec ? 0 : packed, kMaxRatio));
    }
  }
  // A stream that ends before its end (a truncated download or copy): zlib hands out what it had and
  // says so only here (Z_BUF_ERROR, "unexpected end of file"); the rows it held would import as a
  // shorter flight with nothing said.
  int code = Z_OK;
  const std::string msg = gzerror(gz, &code);
  gzclose(gz);
  if (code != Z_OK)
    throw Error(path,
                fmt::format("the gzip stream is cut short ({}) after {} decompressed bytes: a truncated "
                            "file; refused",
                            msg, out.size()));
  return out;
}

CsvTable ParseCsv(const std::string& text, const std::string& name, const CsvOptions& options) {
  CsvTable t;
  std::size_t line = 0, pos = 0;
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string l = text.substr(pos, end - pos);
    pos = end + 1;
    ++line;
    if (!l.empty() && l.back() == '\r') l.pop_back();
    if (l.empty() || l[0] == '#') {
      if (pos > text.size()) break;
      continue;
    }
    std::vector<std::string> f;
    std::size_t a = 0;
    while (true) {
      const std::size_t b = l.find(',', a);
      std::string cell = l.substr(a, b == std::string::npos ? std::string::npos : b - a);
      while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
      while (!cell.empty() && cell.back() == ' ') cell.pop_back();
      f.push_back(cell);
      if (b == std::string::npos) break;
      a = b + 1;
    }
    if (t.names.empty()) {
      t.names = f;
      t.columns.assign(f.size(), {});
      continue;
    }
    if (f.size() != t.names.size()) {
      throw Error(name, line, fmt::format("expected {} fields, found {}", t.names.size(), f.size()));
    }
    for (std::size_t i = 0; i < f.size(); ++i) {
      double v = 0;
      if (!ParseCsvNumber(f[i], &v)) {
        if (!options.allow_text_columns) {
          throw Error(name, line,
                      fmt::format("field {} ({}) is not a number: {}", i + 1, EscapeForTerminal(t.names[i]),
                                  QuoteForMessage(f[i])));
        }
        if (!t.text_columns.count(t.names[i])) t.text_columns[t.names[i]] = f[i];
        v = std::numeric_limits<double>::quiet_NaN();
      }
      t.columns[i].push_back(v);
    }
    if (pos > text.size()) break;
  }
  if (t.names.empty()) throw Error(name, "empty file: a CSV with a header line is needed");
  if (t.columns.empty() || t.columns[0].empty()) throw Error(name, "no data rows under the header");
  return t;
}

CsvTable ReadCsv(const std::string& path, const CsvOptions& options) {
  return ParseCsv(ReadTextMaybeGzip(path), path, options);
}

}  // namespace crossid
