#include "ulog/ulog.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"

namespace crossid {
namespace {

// A ULog message's size field is a uint16 (the format's specification): no logged format is larger.
constexpr long kMaxMessageBytes = 65535;

constexpr unsigned char kMagic[7] = {'U', 'L', 'o', 'g', 0x01, 0x12, 0x35};

struct FormatField {
  std::string type;  // base type or nested format name
  int array = 0;     // 0: scalar
  std::string name;
};

int BaseSize(const std::string& t, char* kind) {
  static const std::map<std::string, std::pair<int, char>> kTypes = {
      {"int8_t", {1, 'i'}},  {"uint8_t", {1, 'u'}},  {"int16_t", {2, 'i'}}, {"uint16_t", {2, 'u'}},
      {"int32_t", {4, 'i'}}, {"uint32_t", {4, 'u'}}, {"int64_t", {8, 'i'}}, {"uint64_t", {8, 'u'}},
      {"float", {4, 'f'}},   {"double", {8, 'd'}},   {"bool", {1, 'b'}},    {"char", {1, 'c'}}};
  auto it = kTypes.find(t);
  if (it == kTypes.end()) return 0;
  *kind = it->second.second;
  return it->second.first;
}

template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);  // ULog is little-endian, as this machine
  return v;
}

double Decode(const char* p, char kind, int size) {
  switch (kind) {
    case 'f':
      return Get<float>(p);
    case 'd':
      return Get<double>(p);
    case 'b':
    case 'c':
    case 'u':
      switch (size) {
        case 1:
          return Get<std::uint8_t>(p);
        case 2:
          return Get<std::uint16_t>(p);
        case 4:
          return Get<std::uint32_t>(p);
        default:
          return static_cast<double>(Get<std::uint64_t>(p));
      }
    default:
      switch (size) {
        case 1:
          return Get<std::int8_t>(p);
        case 2:
          return Get<std::int16_t>(p);
        case 4:
          return Get<std::int32_t>(p);
        default:
          return static_cast<double>(Get<std::int64_t>(p));
      }
  }
}

// One primitive of a flattened format, padding included (pyulog's field_data).
struct Primitive {
  std::string name, type;
  std::size_t offset, size;
};

// ulog2csv's columns: top-level padding left out; "name[i]" char elements become one string
// column "name" (pyulog's regex (.*)\[(.*?)\]: the last index); timestamp moved first.
std::vector<UlogCsvField> CsvFields(const std::vector<Primitive>& all) {
  std::vector<UlogCsvField> out;
  std::map<std::string, std::size_t> strings;
  for (const Primitive& p : all) {
    if (p.name.rfind("_padding", 0) == 0) continue;
    const auto br = p.name.rfind('[');
    if (p.type == "char" && !p.name.empty() && p.name.back() == ']' && br != std::string::npos) {
      const std::string base = p.name.substr(0, br);
      const int index = std::atoi(p.name.c_str() + br + 1);
      auto it = strings.find(base);
      if (it == strings.end()) {
        if (index != 0) continue;  // pyulog opens the column at element 0
        strings[base] = out.size();
        out.push_back({base, "char", p.offset, 1});
      } else {
        out[it->second].string_length = std::max(out[it->second].string_length, index + 1);
      }
      continue;
    }
    out.push_back({p.name, p.type, p.offset, 0});
  }
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (out[i].name == "timestamp") {
      std::rotate(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(i),
                  out.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      break;
    }
  }
  return out;
}

// An info value as text: a char array up to its NUL, a number, or other bytes in hex.
std::string InfoValueText(const std::string& ktype, const std::string& value) {
  const auto br = ktype.find('[');
  const std::string base = ktype.substr(0, br);
  if (base == "char") return std::string(value.data(), std::min(value.size(), std::strlen(value.c_str())));
  char kind = 0;
  const int bs = BaseSize(base, &kind);
  if (br == std::string::npos && bs && static_cast<std::size_t>(bs) <= value.size()) {
    if (kind == 'u' && bs == 8) return fmt::format("{}", Get<std::uint64_t>(value.data()));
    if (kind == 'i' && bs == 8) return fmt::format("{}", Get<std::int64_t>(value.data()));
    return fmt::format("{}", Decode(value.data(), kind, bs));
  }
  std::string hex = fmt::format("<{} bytes>", value.size());
  for (std::size_t i = 0; i < value.size() && i < 64; ++i) {
    hex += fmt::format("{}{:02x}", i ? "" : " ", static_cast<unsigned char>(value[i]));
  }
  if (value.size() > 64) hex += "...";
  return hex;
}

class Parser {
 public:
  Parser(const std::string& bytes, const std::string& name, bool keep_bytes)
      : b_(bytes), name_(name), keep_bytes_(keep_bytes) {}

  UlogFile Run() {
    if (b_.size() < 16)
      throw Error(name_, fmt::format("{} bytes: shorter than a ULog header (16)", b_.size()));
    if (std::memcmp(b_.data(), kMagic, 7) != 0) throw Error(name_, "not a ULog file (bad magic at byte 0)");
    f_.version = static_cast<unsigned char>(b_[7]);
    f_.start_timestamp = Get<std::uint64_t>(b_.data() + 8);
    std::size_t pos = 16;
    while (pos + 3 <= b_.size()) {
      const std::size_t size = Get<std::uint16_t>(b_.data() + pos);
      const char type = b_[pos + 2];
      const std::size_t body = pos + 3;
      if (body + size > b_.size()) {
        f_.warnings.push_back(
            fmt::format("a '{}' message at byte {} is cut off by the end of the file ({} of {} bytes): "
                        "dropped",
                        type, pos, b_.size() - body, size));
        break;
      }
      Handle(type, b_.data() + body, size, pos);
      pos = body + size;
    }
    if (pos < b_.size() && pos + 3 > b_.size()) {
      f_.warnings.push_back(fmt::format("{} stray bytes at the end of the file", b_.size() - pos));
    }
    if (f_.corrupt_messages) {
      f_.warnings.push_back(fmt::format("{} data messages of the wrong size skipped as corrupt ({})",
                                        f_.corrupt_messages, first_corrupt_));
    }
    return std::move(f_);
  }

 private:
  void Handle(char type, const char* p, std::size_t n, std::size_t at) {
    switch (type) {
      case 'B':
        break;  // flag bits: compatible and incompatible flags, appended offsets (read on)
      case 'F':
        DefineFormat(std::string(p, n), at);
        break;
      case 'I':
      case 'M':
        Info(type, p, n, at);
        break;
      case 'P':
      case 'Q':
        Parameter(type, p, n, at);
        break;
      case 'A':
        Subscribe(p, n, at);
        break;
      case 'R':
        break;
      case 'D':
        Data(p, n, at);
        break;
      case 'L':
      case 'C':
        Logging(type, p, n, at);
        break;
      case 'O':
        ++f_.dropouts;
        if (n >= 2) f_.dropout_ms += Get<std::uint16_t>(p);
        break;
      case 'S':
        break;  // sync
      default:
        break;  // unknown message types are skipped, per the specification
    }
  }

  // The typed key of an info or parameter message ("float x"), its length at byte `off`: its type,
  // its name, and where the value after it starts. `what` names the message in errors.
  struct TypedKey {
    std::string type, name;
    std::size_t value_at = 0;
  };
  TypedKey ReadTypedKey(const char* p, std::size_t n, std::size_t off, std::size_t at,
                        const char* what) const {
    if (n < off + 1) throw Error(name_, fmt::format("byte {}: {} message too short", at, what));
    const std::size_t klen = static_cast<unsigned char>(p[off]);
    if (off + 1 + klen > n)
      throw Error(name_, fmt::format("byte {}: {} key longer than its message", at, what));
    const std::string key(p + off + 1, klen);
    const auto sp = key.find(' ');
    return {key.substr(0, sp), sp == std::string::npos ? key : key.substr(sp + 1), off + 1 + klen};
  }

  // An info message (I), or one of a multi-part info (M, continued when its flag is set).
  void Info(char type, const char* p, std::size_t n, std::size_t at) {
    const TypedKey k = ReadTypedKey(p, n, type == 'M' ? 1 : 0, at, "an info");
    const std::string text = InfoValueText(k.type, std::string(p + k.value_at, n - k.value_at));
    if (type == 'I') {
      f_.info[k.name] = text;
    } else {
      auto& seqs = f_.info_multiple[k.name];
      if (p[0] != 0 && !seqs.empty())
        seqs.back().push_back(text);  // is_continued
      else
        seqs.push_back({text});
    }
  }

  // A parameter (P; a default, Q, is read past).
  void Parameter(char type, const char* p, std::size_t n, std::size_t at) {
    const TypedKey k = ReadTypedKey(p, n, type == 'Q' ? 1 : 0, at, "a parameter");
    char kind;
    const int bs = BaseSize(k.type, &kind);
    if (bs && k.value_at + static_cast<std::size_t>(bs) <= n && type == 'P') {
      f_.parameters[k.name] = Decode(p + k.value_at, kind, bs);
    }
  }

  // A subscription (A): a topic instance, its fields flattened from its format.
  void Subscribe(const char* p, std::size_t n, std::size_t at) {
    if (n < 3) throw Error(name_, fmt::format("byte {}: a subscription message too short", at));
    const int multi = static_cast<unsigned char>(p[0]);
    const int id = Get<std::uint16_t>(p + 1);
    const std::string topic(p + 3, n - 3);
    auto it = formats_.find(topic);
    if (it == formats_.end())
      throw Error(name_, fmt::format("byte {}: subscription to {}, which no format defines", at,
                                     QuoteForMessage(topic)));
    UlogTopic t;
    t.name = topic;
    t.multi_id = multi;
    std::size_t offset = 0;
    std::vector<Primitive> all;
    Flatten(topic, "", &t.fields, &all, &offset, 0, at);
    t.message_size = offset;
    // The specification: padding at the end of a message is not written. As pyulog, the
    // minimum drops trailing top-level padding fields only.
    while (!all.empty() && all.back().name.rfind("_padding", 0) == 0) all.pop_back();
    t.min_message_size = all.empty() ? 0 : all.back().offset + all.back().size;
    t.csv_fields = CsvFields(all);
    t.columns.assign(t.fields.size(), {});
    subs_[id] = f_.topics.size();
    f_.topics.push_back(std::move(t));
  }

  // A data message (D) of a subscription: its fields decoded into their columns.
  void Data(const char* p, std::size_t n, std::size_t at) {
    if (n < 2) throw Error(name_, fmt::format("byte {}: a data message too short", at));
    const int id = Get<std::uint16_t>(p);
    auto it = subs_.find(id);
    if (it == subs_.end()) return;  // data of a subscription never made: skipped, as pyulog does
    UlogTopic& t = f_.topics[it->second];
    if (n - 2 > t.message_size || n - 2 < t.min_message_size) {
      // pyulog skips such a message as corrupt; so do we, counted, with the first one's place.
      if (f_.corrupt_messages++ == 0) {
        first_corrupt_ = fmt::format("the first at byte {}: a {} message of {} bytes, its format defines {}",
                                     at, QuoteForMessage(t.name), n - 2,
                                     t.message_size == t.min_message_size
                                         ? fmt::format("{}", t.message_size)
                                         : fmt::format("{}-{}", t.min_message_size, t.message_size));
      }
      ++t.corrupt_messages;
      return;
    }
    if (keep_bytes_) t.raw.append(p + 2, t.min_message_size);
    for (std::size_t c = 0; c < t.fields.size(); ++c) {
      t.columns[c].push_back(Decode(p + 2 + t.fields[c].offset, t.fields[c].kind, t.fields[c].size));
    }
  }

  // A logged string (L; tagged, C).
  void Logging(char type, const char* p, std::size_t n, std::size_t at) {
    const std::size_t head = type == 'L' ? 9 : 11;
    if (n < head) throw Error(name_, fmt::format("byte {}: a logging message too short", at));
    UlogLogMessage m;
    m.level = static_cast<unsigned char>(p[0]);
    if (type == 'C') m.tag = Get<std::uint16_t>(p + 1);
    m.timestamp = Get<std::uint64_t>(p + (type == 'L' ? 1 : 3));
    m.text.assign(p + head, n - head);
    f_.messages.push_back(m);
  }

  void DefineFormat(const std::string& s, std::size_t at) {
    const auto colon = s.find(':');
    if (colon == std::string::npos) throw Error(name_, fmt::format("byte {}: a format without a name", at));
    const std::string name = s.substr(0, colon);
    std::vector<FormatField> fields;
    std::size_t a = colon + 1;
    while (a < s.size()) {
      std::size_t e = s.find(';', a);
      if (e == std::string::npos) e = s.size();
      const std::string item = s.substr(a, e - a);
      a = e + 1;
      if (item.empty()) continue;
      const auto sp = item.find(' ');
      if (sp == std::string::npos)
        throw Error(name_, fmt::format("byte {}: format {}: field {} has no name", at, QuoteForMessage(name),
                                       QuoteForMessage(item)));
      FormatField ff;
      ff.type = item.substr(0, sp);
      ff.name = item.substr(sp + 1);
      const auto br = ff.type.find('[');
      if (br != std::string::npos) {
        // A message's size is a uint16: no array of a logged format holds more than 65,535 bytes, and a
        // larger one (float[10000000]) would only size memory (issue 34).
        char* end = nullptr;
        const long n = std::strtol(ff.type.c_str() + br + 1, &end, 10);
        ff.array = n > 0 && n <= kMaxMessageBytes ? static_cast<int>(n) : 0;
        ff.type = ff.type.substr(0, br);
        if (n > kMaxMessageBytes)
          throw Error(
              name_,
              fmt::format("byte {}: format {}: array of {} in {}: a ULog message holds at most {} bytes", at,
                          QuoteForMessage(name), n, QuoteForMessage(item), kMaxMessageBytes));
        if (ff.array <= 0)
          throw Error(name_, fmt::format("byte {}: format {}: bad array size in {}", at,
                                         QuoteForMessage(name), QuoteForMessage(item)));
      }
      fields.push_back(ff);
    }
    formats_[name] = fields;
  }

  void Flatten(const std::string& fmtname, const std::string& prefix, std::vector<UlogField>* out,
               std::vector<Primitive>* all, std::size_t* offset, int depth, std::size_t at) {
    if (depth > 8)
      throw Error(name_,
                  fmt::format("byte {}: format {} nests too deep (a cycle?)", at, QuoteForMessage(fmtname)));
    auto it = formats_.find(fmtname);
    if (it == formats_.end())
      throw Error(name_, fmt::format("byte {}: unknown type {}", at, QuoteForMessage(fmtname)));
    for (const FormatField& f : it->second) {
      char kind = 0;
      const int bs = BaseSize(f.type, &kind);
      const int count = f.array ? f.array : 1;
      const bool padding = f.name.rfind("_padding", 0) == 0;
      for (int i = 0; i < count; ++i) {
        if (*offset > static_cast<std::size_t>(kMaxMessageBytes))
          throw Error(name_,
                      fmt::format("byte {}: format {} is over {} bytes, more than a ULog message holds", at,
                                  QuoteForMessage(fmtname), kMaxMessageBytes));
        const std::string nm = prefix + f.name + (f.array ? fmt::format("[{}]", i) : "");
        if (bs) {
          all->push_back({nm, f.type, *offset, static_cast<std::size_t>(bs)});
          if (!padding && !(kind == 'c' && f.array)) out->push_back({nm, kind, bs, *offset});
          if (!padding && kind == 'c' && f.array) out->push_back({nm, 'u', 1, *offset});
          *offset += static_cast<std::size_t>(bs);
        } else {
          if (formats_.find(f.type) == formats_.end()) {
            throw Error(name_, fmt::format("byte {}: format {}: field {} has unknown type {}", at,
                                           QuoteForMessage(fmtname), QuoteForMessage(f.name),
                                           QuoteForMessage(f.type)));
          }
          Flatten(f.type, nm + ".", out, all, offset, depth + 1, at);
        }
      }
    }
  }

  const std::string& b_;
  const std::string& name_;
  bool keep_bytes_ = false;
  std::string first_corrupt_;
  UlogFile f_;
  std::map<std::string, std::vector<FormatField>> formats_;
  std::map<int, std::size_t> subs_;
};

}  // namespace

const std::vector<double>* UlogTopic::Column(const std::string& field) const {
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (fields[i].name == field) return &columns[i];
  }
  return nullptr;
}

const UlogTopic* UlogFile::Find(const std::string& name, int multi_id) const {
  for (const auto& t : topics) {
    if (t.name == name && t.multi_id == multi_id) return &t;
  }
  return nullptr;
}

UlogFile ParseUlog(const std::string& bytes, const std::string& name, bool keep_message_bytes) {
  return Parser(bytes, name, keep_message_bytes).Run();
}

UlogFile ReadUlog(const std::string& path, bool keep_message_bytes) {
  // The magic first: a large file that is no ULog (or /dev/zero) is refused before it is read.
  const std::string head = ReadFileHead(path, 16);
  if (head.size() < 16)
    throw Error(path, fmt::format("{} bytes: shorter than a ULog header (16)", head.size()));
  if (std::memcmp(head.data(), kMagic, 7) != 0) throw Error(path, "not a ULog file (bad magic at byte 0)");
  return NamingOutOfMemory(path, [&] { return ParseUlog(ReadWholeFile(path), path, keep_message_bytes); });
}

bool LooksLikeUlog(const std::string& path) {
  try {
    const std::string head = ReadFileHead(path, 4);
    return head.size() == 4 && std::memcmp(head.data(), "ULog", 4) == 0;
  } catch (const Error&) {
    return false;  // not a readable regular file: the reader that takes it says why
  }
}

namespace {

void AppendCell(std::string& out, const UlogCsvField& f, const char* p) {
  if (f.string_length > 0) {
    for (int i = 0; i < f.string_length && p[i] != '\0'; ++i) out += p[i];
    return;
  }
  const std::string& t = f.type;
  auto put = [&](auto v) { fmt::format_to(std::back_inserter(out), "{}", v); };
  if (t == "float")
    AppendShortestFloat(out, Get<float>(p));
  else if (t == "double")
    AppendShortestFloat(out, Get<double>(p));
  else if (t == "int8_t" || t == "bool" || t == "char")
    put(static_cast<int>(Get<std::int8_t>(p)));
  else if (t == "uint8_t")
    put(static_cast<unsigned>(Get<std::uint8_t>(p)));
  else if (t == "int16_t")
    put(Get<std::int16_t>(p));
  else if (t == "uint16_t")
    put(Get<std::uint16_t>(p));
  else if (t == "int32_t")
    put(Get<std::int32_t>(p));
  else if (t == "uint32_t")
    put(Get<std::uint32_t>(p));
  else if (t == "int64_t")
    put(Get<std::int64_t>(p));
  else if (t == "uint64_t")
    put(Get<std::uint64_t>(p));
}

}  // namespace

std::string UlogTopicCsv(const UlogTopic& t) {
  std::string out;
  for (std::size_t c = 0; c < t.csv_fields.size(); ++c) out += (c ? "," : "") + t.csv_fields[c].name;
  out += '\n';
  const std::size_t rows = t.min_message_size ? t.raw.size() / t.min_message_size : 0;
  if (rows != t.Rows()) throw Error(t.name + ": read without its message bytes: ReadUlog(..., true) for CSV");
  out.reserve(out.size() + rows * t.csv_fields.size() * 10);
  for (std::size_t r = 0; r < rows; ++r) {
    const char* row = t.raw.data() + r * t.min_message_size;
    for (std::size_t c = 0; c < t.csv_fields.size(); ++c) {
      if (c) out += ',';
      AppendCell(out, t.csv_fields[c], row + t.csv_fields[c].offset);
    }
    out += '\n';
  }
  return out;
}

}  // namespace crossid
