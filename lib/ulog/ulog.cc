#include "ulog/ulog.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "common/atomic_file.h"
#include "common/error.h"

namespace crossid {
namespace {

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

class Parser {
 public:
  Parser(const std::string& bytes, const std::string& name) : b_(bytes), name_(name) {}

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
      case 'M': {
        const std::size_t off = type == 'M' ? 1 : 0;
        if (n < off + 1) throw Error(name_, fmt::format("byte {}: an info message too short", at));
        const std::size_t klen = static_cast<unsigned char>(p[off]);
        if (off + 1 + klen > n)
          throw Error(name_, fmt::format("byte {}: an info key longer than its message", at));
        const std::string key(p + off + 1, klen);
        const std::string value(p + off + 1 + klen, n - off - 1 - klen);
        const auto sp = key.find(' ');
        const std::string ktype = key.substr(0, sp),
                          kname = sp == std::string::npos ? key : key.substr(sp + 1);
        std::string text;
        char kind;
        const int bs = BaseSize(ktype, &kind);
        if (ktype.rfind("char[", 0) == 0 || bs == 0) {
          text = value.c_str();  // up to a NUL
          text = std::string(value.data(), std::min(value.size(), std::strlen(value.c_str())));
        } else if (static_cast<std::size_t>(bs) <= value.size()) {
          text = fmt::format("{}", Decode(value.data(), kind, bs));
        }
        if (type == 'M' && f_.info.count(kname))
          f_.info[kname] += text;
        else
          f_.info[kname] = text;
        break;
      }
      case 'P':
      case 'Q': {
        const std::size_t off = type == 'Q' ? 1 : 0;
        if (n < off + 1) throw Error(name_, fmt::format("byte {}: a parameter message too short", at));
        const std::size_t klen = static_cast<unsigned char>(p[off]);
        if (off + 1 + klen > n)
          throw Error(name_, fmt::format("byte {}: a parameter key longer than its message", at));
        const std::string key(p + off + 1, klen);
        const auto sp = key.find(' ');
        const std::string ktype = key.substr(0, sp), kname = key.substr(sp + 1);
        char kind;
        const int bs = BaseSize(ktype, &kind);
        if (bs && off + 1 + klen + static_cast<std::size_t>(bs) <= n && type == 'P') {
          f_.parameters[kname] = Decode(p + off + 1 + klen, kind, bs);
        }
        break;
      }
      case 'A': {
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
        Flatten(topic, "", &t.fields, &offset, 0, at);
        t.message_size = offset;
        // The specification: padding at the end of a message is not written.
        t.min_message_size = 0;
        for (const auto& f : t.fields)
          t.min_message_size = std::max(t.min_message_size, f.offset + static_cast<std::size_t>(f.size));
        t.columns.assign(t.fields.size(), {});
        subs_[id] = f_.topics.size();
        f_.topics.push_back(std::move(t));
        break;
      }
      case 'R':
        break;
      case 'D': {
        if (n < 2) throw Error(name_, fmt::format("byte {}: a data message too short", at));
        const int id = Get<std::uint16_t>(p);
        auto it = subs_.find(id);
        if (it == subs_.end()) break;  // data of a subscription never made: skipped, as pyulog does
        UlogTopic& t = f_.topics[it->second];
        if (n - 2 > t.message_size || n - 2 < t.min_message_size) {
          throw Error(
              name_,
              fmt::format("byte {}: a {} message holds {} bytes, its format defines {}: the definition lies "
                          "about its size",
                          at, t.name, n - 2,
                          t.message_size == t.min_message_size
                              ? fmt::format("{}", t.message_size)
                              : fmt::format("{}-{}", t.min_message_size, t.message_size)));
        }
        for (std::size_t c = 0; c < t.fields.size(); ++c) {
          t.columns[c].push_back(Decode(p + 2 + t.fields[c].offset, t.fields[c].kind, t.fields[c].size));
        }
        break;
      }
      case 'L':
      case 'C': {
        const std::size_t head = type == 'L' ? 9 : 11;
        if (n < head) throw Error(name_, fmt::format("byte {}: a logging message too short", at));
        UlogLogMessage m;
        m.level = static_cast<unsigned char>(p[0]);
        if (type == 'C') m.tag = Get<std::uint16_t>(p + 1);
        m.timestamp = Get<std::uint64_t>(p + (type == 'L' ? 1 : 3));
        m.text.assign(p + head, n - head);
        f_.messages.push_back(m);
        break;
      }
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
        ff.array = std::atoi(ff.type.c_str() + br + 1);
        ff.type = ff.type.substr(0, br);
        if (ff.array <= 0)
          throw Error(name_, fmt::format("byte {}: format {}: bad array size in {}", at,
                                         QuoteForMessage(name), QuoteForMessage(item)));
      }
      fields.push_back(ff);
    }
    formats_[name] = fields;
  }

  void Flatten(const std::string& fmtname, const std::string& prefix, std::vector<UlogField>* out,
               std::size_t* offset, int depth, std::size_t at) {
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
        const std::string nm = prefix + f.name + (f.array ? fmt::format("[{}]", i) : "");
        if (bs) {
          if (!padding && !(kind == 'c' && f.array)) out->push_back({nm, kind, bs, *offset});
          if (!padding && kind == 'c' && f.array) out->push_back({nm, 'u', 1, *offset});
          *offset += static_cast<std::size_t>(bs);
        } else {
          if (formats_.find(f.type) == formats_.end()) {
            throw Error(name_, fmt::format("byte {}: format {}: field {} has unknown type {}", at,
                                           QuoteForMessage(fmtname), QuoteForMessage(f.name),
                                           QuoteForMessage(f.type)));
          }
          Flatten(f.type, nm + ".", out, offset, depth + 1, at);
        }
      }
    }
  }

  const std::string& b_;
  const std::string& name_;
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

UlogFile ParseUlog(const std::string& bytes, const std::string& name) { return Parser(bytes, name).Run(); }

UlogFile ReadUlog(const std::string& path) {
  // The magic first: a large file that is no ULog (or /dev/zero) is refused before it is read.
  const std::string head = ReadFileHead(path, 16);
  if (head.size() < 16)
    throw Error(path, fmt::format("{} bytes: shorter than a ULog header (16)", head.size()));
  if (std::memcmp(head.data(), kMagic, 7) != 0) throw Error(path, "not a ULog file (bad magic at byte 0)");
  return ParseUlog(ReadWholeFile(path), path);
}

bool LooksLikeUlog(const std::string& path) {
  try {
    const std::string head = ReadFileHead(path, 4);
    return head.size() == 4 && std::memcmp(head.data(), "ULog", 4) == 0;
  } catch (const Error&) {
    return false;  // not a readable regular file: the reader that takes it says why
  }
}

std::string UlogTopicCsv(const UlogTopic& t) {
  std::string out;
  for (std::size_t c = 0; c < t.fields.size(); ++c) out += (c ? "," : "") + t.fields[c].name;
  out += '\n';
  for (std::size_t r = 0; r < t.Rows(); ++r) {
    for (std::size_t c = 0; c < t.fields.size(); ++c) {
      if (c) out += ',';
      const double v = t.columns[c][r];
      const char k = t.fields[c].kind;
      if (k == 'f' || k == 'd') {
        std::string s = k == 'f' ? fmt::format("{}", static_cast<float>(v)) : fmt::format("{}", v);
        if (s.find_first_of(".en") == std::string::npos) s += ".0";  // numpy's str() of a whole float
        out += s;
      } else {
        out += fmt::format("{}", static_cast<long long>(v));
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace crossid
