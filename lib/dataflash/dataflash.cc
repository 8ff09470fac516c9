#include "dataflash/dataflash.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/memory.h"
#include "common/numbers.h"
#include "common/text.h"

namespace crossid {
namespace {

constexpr unsigned char kHead1 = 0xA3, kHead2 = 0x95;
constexpr int kFmtId = 128;  // the FMT message describes itself as type 128, format BBnNZ
constexpr int kFmtLength = 89;

template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::string CString(const char* p, std::size_t n) {
  std::size_t k = 0;
  while (k < n && p[k] != '\0') ++k;
  return std::string(p, k);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

// Lays out the columns of a type: offsets, whether its format fits its length.
void Layout(DataflashType* t, std::vector<std::string>* warnings) {
  t->offsets.clear();
  int at = 0;
  bool known = true;
  for (char c : t->format) {
    const int size = DataflashFieldSize(c);
    if (size == 0) known = false;
    t->offsets.push_back(at);
    at += size;
  }
  t->decodable = known && at + 3 <= t->length && t->columns.size() == t->format.size();
  if (!known) {
    warnings->push_back(
        fmt::format("type {} ({}): unknown format character in \"{}\": its messages are "
                    "framed but not decoded",
                    t->name, t->id, t->format));
  } else if (at + 3 != t->length) {
    warnings->push_back(fmt::format("type {} ({}): its FMT says {} bytes, its format \"{}\" needs {}{}",
                                    t->name, t->id, t->length, t->format, at + 3,
                                    at + 3 > t->length ? ": not decoded" : " (the rest ignored)"));
  } else if (t->columns.size() != t->format.size()) {
    warnings->push_back(fmt::format("type {} ({}): {} columns for {} format characters: not decoded", t->name,
                                    t->id, t->columns.size(), t->format.size()));
  }
}

}  // namespace

int DataflashFieldSize(char c) {
  switch (c) {
    case 'b':
    case 'B':
    case 'M':
      return 1;
    case 'h':
    case 'H':
    case 'c':
    case 'C':
      return 2;
    case 'i':
    case 'I':
    case 'f':
    case 'e':
    case 'E':
    case 'L':
    case 'n':
      return 4;
    case 'd':
    case 'q':
    case 'Q':
      return 8;
    case 'N':
      return 16;
    case 'Z':
      return 64;
    case 'a':
      return 64;  // int16[32]
    default:
      return 0;
  }
}

int DataflashType::Column(const std::string& n) const {
  for (std::size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == n) return static_cast<int>(i);
  return -1;
}

const DataflashType* DataflashLog::Find(const std::string& name) const {
  for (const auto& t : types)
    if (t.name == name) return &t;
  return nullptr;
}

double DataflashLog::Value(const DataflashType& t, std::size_t row, int column, bool apply_units) const {
  const char* p = t.Payload(row) + t.offsets[static_cast<std::size_t>(column)];
  const char c = t.format[static_cast<std::size_t>(column)];
  double v;
  switch (c) {
    case 'b':
      v = Get<std::int8_t>(p);
      break;
    case 'B':
    case 'M':
      v = Get<std::uint8_t>(p);
      break;
    case 'h':
      v = Get<std::int16_t>(p);
      break;
    case 'H':
      v = Get<std::uint16_t>(p);
      break;
    case 'i':
      v = Get<std::int32_t>(p);
      break;
    case 'I':
      v = Get<std::uint32_t>(p);
      break;
    case 'f':
      v = Get<float>(p);
      break;
    case 'd':
      v = Get<double>(p);
      break;
    case 'q':
      v = static_cast<double>(Get<std::int64_t>(p));
      break;
    case 'Q':
      v = static_cast<double>(Get<std::uint64_t>(p));
      break;
    case 'c':
      v = Get<std::int16_t>(p) / 100.0;
      break;
    case 'C':
      v = Get<std::uint16_t>(p) / 100.0;
      break;
    case 'e':
      v = Get<std::int32_t>(p) / 100.0;
      break;
    case 'E':
      v = Get<std::uint32_t>(p) / 100.0;
      break;
    case 'L':
      v = Get<std::int32_t>(p) / 1e7;
      break;
    default:
      return std::numeric_limits<double>::quiet_NaN();
  }
  if (apply_units && static_cast<std::size_t>(column) < t.multipliers.size()) {
    const double m = t.multipliers[static_cast<std::size_t>(column)];
    if (std::isfinite(m)) v *= m;
  }
  return v;
}

std::string DataflashLog::Text(const DataflashType& t, std::size_t row, int column) const {
  const char* p = t.Payload(row) + t.offsets[static_cast<std::size_t>(column)];
  const char c = t.format[static_cast<std::size_t>(column)];
  if (c == 'n' || c == 'N' || c == 'Z') return CString(p, static_cast<std::size_t>(DataflashFieldSize(c)));
  if (c == 'a') {
    std::string s = "[";
    for (int i = 0; i < 32; ++i) s += fmt::format("{}{}", i ? ", " : "", Get<std::int16_t>(p + 2 * i));
    return s + "]";
  }
  std::string s;
  const double v = Value(t, row, column);
  if (c == 'f' || c == 'd' || c == 'c' || c == 'C' || c == 'e' || c == 'E' || c == 'L') {
    AppendShortestFloat(s, v);
  } else if (c == 'q') {
    s = fmt::format("{}", Get<std::int64_t>(p));
  } else if (c == 'Q') {
    s = fmt::format("{}", Get<std::uint64_t>(p));
  } else {
    s = fmt::format("{}", static_cast<long long>(v));
  }
  return s;
}

namespace {

// The FMT type, which describes itself (a log's own FMT of FMT replaces it).
DataflashType FmtOfFmt(std::vector<std::string>* warnings) {
  DataflashType f;
  f.id = kFmtId;
  f.length = kFmtLength;
  f.name = "FMT";
  f.format = "BBnNZ";
  f.columns = {"Type", "Length", "Name", "Format", "Columns"};
  Layout(&f, warnings);
  return f;
}

// Whether a type's messages are held: the asked-for types, and those the reader itself reads.
bool Kept(const std::string& name, const DataflashReadOptions& o) {
  if (o.types.empty()) return true;
  for (const char* meta : {"FMT", "FMTU", "UNIT", "MULT", "PARM"})
    if (name == meta) return true;
  return std::find(o.types.begin(), o.types.end(), name) != o.types.end();
}

// A FMT message's type, declared for the messages after it (the same FMT again, a restarted log,
// keeps one type).
void DeclareType(const char* payload, const DataflashReadOptions& o, DataflashLog* out) {
  DataflashLog& log = *out;
  DataflashType nt;
  nt.id = Get<std::uint8_t>(payload);
  nt.length = Get<std::uint8_t>(payload + 1);
  nt.name = CString(payload + 2, 4);
  nt.format = CString(payload + 6, 16);
  const std::string cols = CString(payload + 22, 64);
  if (!cols.empty()) nt.columns = Split(cols, ',');
  if (nt.id != kFmtId) {
    Layout(&nt, &log.warnings);
    const int old = log.by_id[static_cast<std::size_t>(nt.id)];
    if (old >= 0 && log.types[static_cast<std::size_t>(old)].name == nt.name &&
        log.types[static_cast<std::size_t>(old)].format == nt.format &&
        log.types[static_cast<std::size_t>(old)].length == nt.length) {
      // The same FMT again (a log restarted): keep the messages under one type.
    } else {
      log.by_id[static_cast<std::size_t>(nt.id)] = static_cast<int>(log.types.size());
      nt.kept = Kept(nt.name, o);
      log.types.push_back(std::move(nt));
    }
  }
}

// What FMTU, UNIT and MULT messages say, applied once all are read (a FMTU may come before its
// UNIT); PARM values go to the log's parameters.
struct UnitTables {
  std::map<char, std::string> unit_names;
  std::map<char, double> mult_values;
  std::vector<std::pair<int, std::pair<std::string, std::string>>> fmtu;  // type index -> unit, mult ids

  void Read(const DataflashType& t, DataflashLog* out) {
    DataflashLog& log = *out;
    if (!t.decodable) return;
    if (t.name == "FMTU") {
      const int ft = t.Column("FmtType"), ui = t.Column("UnitIds"), mi = t.Column("MultIds");
      const std::size_t row = t.count - 1;
      // It describes the type that holds the id now (a FMTU before its type's FMT describes nothing).
      const double ftype = ft >= 0 ? log.Value(t, row, ft) : -1;  // FmtType is a byte ('B')
      const int at = ftype >= 0 && ftype < 256 ? log.by_id[static_cast<std::size_t>(ftype)] : -1;
      if (at >= 0 && ui >= 0 && mi >= 0) fmtu.push_back({at, {log.Text(t, row, ui), log.Text(t, row, mi)}});
    } else if (t.name == "UNIT") {
      const int ci = t.Column("Id"), cl = t.Column("Label");
      if (ci >= 0 && cl >= 0)
        unit_names[static_cast<char>(static_cast<int>(log.Value(t, t.count - 1, ci)))] =
            log.Text(t, t.count - 1, cl);
    } else if (t.name == "MULT") {
      const int ci = t.Column("Id"), cm = t.Column("Mult");
      if (ci >= 0 && cm >= 0)
        mult_values[static_cast<char>(static_cast<int>(log.Value(t, t.count - 1, ci)))] =
            log.Value(t, t.count - 1, cm);
    } else if (t.name == "PARM") {
      const int cn = t.Column("Name"), cv = t.Column("Value");
      if (cn >= 0 && cv >= 0)
        log.parameters.push_back({log.Text(t, t.count - 1, cn), log.Value(t, t.count - 1, cv)});
    }
  }

  // Each described type's units and multipliers, the units named as DFReader names them.
  void Apply(DataflashLog* out) const {
    DataflashLog& log = *out;
    for (const auto& [index, ids] : fmtu) {
      DataflashType& t = log.types[static_cast<std::size_t>(index)];
      t.units.assign(t.columns.size(), "");
      t.multipliers.assign(t.columns.size(), std::numeric_limits<double>::quiet_NaN());
      for (std::size_t c = 0; c < t.columns.size(); ++c) {
        if (c < ids.second.size()) {
          const auto mu = mult_values.find(ids.second[c]);
          if (mu != mult_values.end() && ids.second[c] != '-' && ids.second[c] != '?')
            t.multipliers[c] = mu->second;
        }
        if (c >= ids.first.size()) continue;
        const auto un = unit_names.find(ids.first[c]);
        t.units[c] = un != unit_names.end() ? un->second : "UNKNOWN";
        // The unit of the stored number, as DFReader names it: the multiplier as an SI prefix ("s" at
        // 1e-6 is "µs"), except for the fields whose format already scales them (c C e E L). MULT holds
        // float32 values widened (1e-6 is 9.99999997e-07): compared to 1e-6 relative.
        const char f = c < t.format.size() ? t.format[c] : '?';
        const double m = t.multipliers[c];
        if (un == unit_names.end() || !std::isfinite(m) || std::abs(m - 1) < 1e-6 || std::strchr("cCeEL", f))
          continue;
        const auto near = [m](double p) { return std::abs(m / p - 1) < 1e-6; };
        const char* prefix = near(1e-1)   ? "d"
                             : near(1e-2) ? "c"
                             : near(1e-3) ? "m"
                             : near(1e-6) ? "µ"
                             : near(1e-9) ? "n"
                                          : nullptr;
        t.units[c] = prefix ? prefix + t.units[c] : fmt::format("{:g} {}", m, t.units[c]);
      }
    }
  }
};

}  // namespace

namespace {

// Appends to a type's payloads, growing them by doubling into a fresh buffer advised for huge pages
// before it is first written: a 64 MB log's payloads then cost a fault per 2 MiB, not per 4 KiB (the
// faults were most of the read: 265 MB/s against 1 GB/s with them advised).
void AppendPayload(std::string* to, const char* p, std::size_t n) {
  if (to->size() + n > to->capacity()) {
    std::string grown;
    grown.reserve(std::max(2 * to->capacity(), std::max<std::size_t>(to->size() + n, 4096)));
    AdviseHugePages(grown.data(), grown.capacity());
    grown.append(*to);
    to->swap(grown);
  }
  to->append(p, n);
}

// The messages of a byte stream, pulled through a window of the stream (a message is at most 255
// bytes, so a window of a few MiB holds any one whole); `fill` appends up to n bytes, 0 at the end.
template <typename Fill>
DataflashLog Parse(const std::string& name, const DataflashReadOptions& o, std::uint64_t size, Fill fill) {
  DataflashLog log;
  log.path = name;
  // The FMT type describes itself; a log's own FMT of FMT replaces this one.
  log.by_id[kFmtId] = 0;  // the type of each id byte: the per-message lookup
  log.types.push_back(FmtOfFmt(&log.warnings));
  // The window: 4 MiB, or the whole of a smaller input (and at least a message's 255 bytes).
  constexpr std::uint64_t kWindow = std::uint64_t{4} << 20;
  std::string buf(static_cast<std::size_t>(std::clamp<std::uint64_t>(size + 1, 4096, kWindow)), '\0');
  std::size_t lo = 0, hi = 0;  // the unread bytes: buf[lo, hi)
  bool eof = false;
  // True when at least k bytes are unread, reading on (the unread moved to the front) if need be.
  const auto need = [&](std::size_t k) {
    if (hi - lo >= k) return true;
    if (eof) return false;
    std::memmove(buf.data(), buf.data() + lo, hi - lo);
    hi -= lo;
    lo = 0;
    while (hi < buf.size() && !eof) {
      const std::size_t got = fill(buf.data() + hi, buf.size() - hi);
      if (got == 0) eof = true;
      hi += got;
      log.file_bytes += got;
    }
    return hi - lo >= k;
  };
  std::size_t garbage_runs = 0;
  bool in_garbage = false;
  UnitTables tables;  // FMTU, UNIT and MULT, applied once all are read
  while (need(3)) {
    const auto* u = reinterpret_cast<const unsigned char*>(buf.data() + lo);
    if (u[0] != kHead1 || u[1] != kHead2) {
      if (!in_garbage) ++garbage_runs;
      in_garbage = true;
      // On to the next 0xA3 that leaves room for a header in the window (the bytes after it are
      // looked at when the window has moved on).
      const char* from = buf.data() + lo + 1;
      const char* stop = buf.data() + hi - 2;
      const void* next =
          from < stop ? std::memchr(from, kHead1, static_cast<std::size_t>(stop - from)) : nullptr;
      const std::size_t to = next ? static_cast<std::size_t>(static_cast<const char*>(next) - buf.data())
                                  : std::max(lo + 1, hi - 2);
      log.skipped_bytes += to - lo;
      lo = to;
      continue;
    }
    const int id = u[2];
    const int index = log.by_id[static_cast<std::size_t>(id)];
    if (index < 0) {
      ++log.unknown_messages;  // a header of an undeclared type: resynchronise at the next byte
      ++log.skipped_bytes;
      ++lo;
      continue;
    }
    DataflashType& t = log.types[static_cast<std::size_t>(index)];
    if (t.length < 3) {
      ++log.skipped_bytes;
      ++lo;
      continue;
    }
    const auto len = static_cast<std::size_t>(t.length);
    if (!need(len)) {
      log.truncated = true;
      break;
    }
    in_garbage = false;
    const char* payload = buf.data() + lo + 3;
    if (t.kept) AppendPayload(&t.payloads, payload, len - 3);
    ++t.count;
    ++log.messages;
    if (id == kFmtId) {
      DeclareType(payload, o, &log);
    } else {
      tables.Read(t, &log);
    }
    lo += len;
  }
  if (log.messages == 0)
    throw Error(name,
                "no DataFlash message (0xA3 0x95 framing with a FMT) in the file: not an ArduPilot .bin log");
  tables.Apply(&log);
  if (log.skipped_bytes > 0) {
    log.warnings.push_back(
        fmt::format("{} bytes skipped between messages ({} runs, {} headers of undeclared types)",
                    log.skipped_bytes, garbage_runs, log.unknown_messages));
  }
  if (log.truncated) log.warnings.push_back("the last message is cut off (the log ends inside it)");
  return log;
}

}  // namespace

DataflashLog ParseDataflash(std::string_view bytes, const std::string& name, const DataflashReadOptions& o) {
  std::size_t at = 0;
  return Parse(name, o, bytes.size(), [&](char* out, std::size_t n) {
    const std::size_t k = std::min(n, bytes.size() - at);
    std::memcpy(out, bytes.data() + at, k);
    at += k;
    return k;
  });
}

DataflashLog ReadDataflash(const std::string& path, const DataflashReadOptions& o) {
  FileReader file(path);
  return NamingOutOfMemory(path, [&] {
    return Parse(path, o, file.size(), [&](char* out, std::size_t n) { return file.Read(out, n); });
  });
}

bool LooksLikeDataflash(const std::string& path) {
  const std::string h = ReadFileHead(path, 3);
  return h.size() == 3 && static_cast<unsigned char>(h[0]) == kHead1 &&
         static_cast<unsigned char>(h[1]) == kHead2;
}

std::string DataflashCsv(const DataflashLog& log, const DataflashType& t, bool apply_units) {
  std::string out;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    if (c) out += ',';
    out += CsvField(t.columns[c]);
  }
  out += '\n';
  if (!t.decodable) return out;
  for (std::size_t r = 0; r < t.count; ++r) {
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      if (c) out += ',';
      const int ci = static_cast<int>(c);
      const char f = t.format[c];
      if (apply_units && f != 'n' && f != 'N' && f != 'Z' && f != 'a' && c < t.multipliers.size() &&
          std::isfinite(t.multipliers[c])) {
        AppendShortestFloat(out, log.Value(t, r, ci, true));
      } else {
        out += CsvField(log.Text(t, r, ci));  // FMT's column lists and 'a' arrays hold commas
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace crossid
