#include "blackbox/blackbox.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cstring>
#include <limits>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/memory.h"

namespace crossid {
namespace {

constexpr std::string_view kMarker = "H Product:Blackbox flight data recorder by Nicholas Sherlock\n";
// A frame whose loop iteration or time leaps further than this from the last good one is damage.
constexpr std::int64_t kMaxIterationJump = 500 * 64;
constexpr std::int64_t kMaxTimeJumpUs = 10 * 1000000;

enum Predictor {
  kPredZero = 0,
  kPredPrevious = 1,
  kPredStraightLine = 2,
  kPredAverage2 = 3,
  kPredMinThrottle = 4,
  kPredMotor0 = 5,
  kPredIncrement = 6,
  kPredHomeCoord = 7,
  kPred1500 = 8,
  kPredVbatRef = 9,
  kPredLastMainTime = 10,
  kPredMinMotor = 11,
};

enum Encoding {
  kEncSignedVb = 0,
  kEncUnsignedVb = 1,
  kEncNeg14Bit = 3,
  kEncEliasDeltaU32 = 4,
  kEncEliasDeltaS32 = 5,
  kEncTag8_8Svb = 6,
  kEncTag2_3S32 = 7,
  kEncTag8_4S16 = 8,
  kEncNull = 9,
};

std::int32_t SignExtend(std::uint32_t v, int bits) {
  const std::uint32_t m = 1u << (bits - 1);
  v &= (bits == 32 ? 0xFFFFFFFFu : ((1u << bits) - 1));
  return static_cast<std::int32_t>((v ^ m) - m);
}

// Bytes of one log, read forward; reading past the end sets `eof` and gives zeros.
struct Reader {
  const unsigned char* p;
  const unsigned char* end;
  bool eof = false;
  // The bit position inside *p for the Elias-delta bit stream (0: byte aligned).
  int bit = 0;

  std::uint8_t Byte() {
    Align();
    if (p >= end) {
      eof = true;
      return 0;
    }
    return *p++;
  }
  std::uint32_t UnsignedVb() {
    Align();
    std::uint32_t v = 0;
    for (int i = 0, shift = 0; i < 5; ++i, shift += 7) {
      if (p >= end) {
        eof = true;
        return 0;
      }
      const std::uint8_t b = *p++;
      v |= static_cast<std::uint32_t>(b & 0x7F) << shift;
      if (!(b & 0x80)) return v;
    }
    eof = true;  // five bytes with the continuation bit: not a number (damage)
    return 0;
  }
  std::int32_t SignedVb() {
    const std::uint32_t u = UnsignedVb();
    return static_cast<std::int32_t>((u >> 1) ^ (~(u & 1) + 1));
  }
  void Align() {
    if (bit) {
      bit = 0;
      ++p;
    }
  }
  int Bit() {
    if (p >= end) {
      eof = true;
      return 0;
    }
    const int b = (*p >> (7 - bit)) & 1;
    if (++bit == 8) {
      bit = 0;
      ++p;
    }
    return b;
  }
  std::uint32_t Bits(int n) {
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 1) | static_cast<std::uint32_t>(Bit());
    return v;
  }
  std::uint32_t EliasDeltaU32() {
    int zeros = 0;
    while (!eof && Bit() == 0) {
      if (++zeros > 5) {  // a length of more than 32 bits cannot be
        eof = true;
        return 0;
      }
    }
    const std::uint32_t len = (1u << zeros) | Bits(zeros);
    if (len == 0 || len > 32) {
      eof = true;
      return 0;
    }
    const std::uint32_t value =
        static_cast<std::uint32_t>((std::uint64_t{1} << (len - 1)) | Bits(static_cast<int>(len) - 1));
    if (value == 0xFFFFFFFFu) return 0xFFFFFFFEu + static_cast<std::uint32_t>(Bit());
    return value - 1;
  }
  std::int32_t EliasDeltaS32() {
    const std::uint32_t u = EliasDeltaU32();
    return static_cast<std::int32_t>((u >> 1) ^ (~(u & 1) + 1));
  }
  void Tag2_3S32(std::int32_t* v) {
    const std::uint8_t lead = Byte();
    switch (lead >> 6) {
      case 0:
        v[0] = SignExtend((lead >> 4) & 3, 2);
        v[1] = SignExtend((lead >> 2) & 3, 2);
        v[2] = SignExtend(lead & 3, 2);
        break;
      case 1: {
        v[0] = SignExtend(lead & 0x0F, 4);
        const std::uint8_t b = Byte();
        v[1] = SignExtend(b >> 4, 4);
        v[2] = SignExtend(b & 0x0F, 4);
        break;
      }
      case 2:
        v[0] = SignExtend(lead & 0x3F, 6);
        v[1] = SignExtend(Byte() & 0x3F, 6);
        v[2] = SignExtend(Byte() & 0x3F, 6);
        break;
      default: {
        std::uint8_t sizes = lead & 0x3F;
        for (int k = 0; k < 3; ++k, sizes >>= 2) {
          const int bytes = (sizes & 3) + 1;
          std::uint32_t x = 0;
          for (int b = 0; b < bytes; ++b) x |= static_cast<std::uint32_t>(Byte()) << (8 * b);
          v[k] = SignExtend(x, 8 * bytes);
        }
      }
    }
  }
  void Tag8_4S16(std::int32_t* v) {
    std::uint8_t sel = Byte();
    std::uint8_t held = 0;  // the byte whose low nibble is next, when odd
    bool odd = false;
    for (int k = 0; k < 4; ++k, sel >>= 2) {
      switch (sel & 3) {
        case 0:
          v[k] = 0;
          break;
        case 1:
          if (!odd) {
            held = Byte();
            v[k] = SignExtend(held >> 4, 4);
          } else {
            v[k] = SignExtend(held & 0x0F, 4);
          }
          odd = !odd;
          break;
        case 2:
          if (!odd) {
            v[k] = SignExtend(Byte(), 8);
          } else {
            const std::uint8_t b = Byte();
            v[k] = SignExtend(static_cast<std::uint32_t>((held & 0x0F) << 4 | b >> 4), 8);
            held = b;
          }
          break;
        default:
          if (!odd) {
            const std::uint32_t a = Byte(), b = Byte();
            v[k] = SignExtend(a << 8 | b, 16);
          } else {
            const std::uint32_t a = Byte(), b = Byte();
            v[k] = SignExtend((static_cast<std::uint32_t>(held & 0x0F) << 12) | a << 4 | b >> 4, 16);
            held = static_cast<std::uint8_t>(b);
          }
      }
    }
  }
  void Tag8_8Svb(std::int32_t* v, int count) {
    if (count == 1) {
      v[0] = SignedVb();
      return;
    }
    std::uint8_t header = Byte();
    for (int k = 0; k < count; ++k, header >>= 1) v[k] = (header & 1) ? SignedVb() : 0;
  }
};

std::vector<std::string> SplitComma(std::string_view s) {
  std::vector<std::string> out;
  std::size_t a = 0;
  while (a <= s.size()) {
    const std::size_t b = std::min(s.find(',', a), s.size());
    out.emplace_back(s.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

bool ParseInts(std::string_view s, std::vector<int>* out) {
  out->clear();
  for (const std::string& x : SplitComma(s)) {
    int v = 0;
    const auto [end, ec] = std::from_chars(x.data(), x.data() + x.size(), v);
    if (x.empty() || ec != std::errc() || end != x.data() + x.size()) return false;
    out->push_back(v);
  }
  return true;
}

// The decoder state of one log.
class Decoder {
 public:
  Decoder(BlackboxLog* log, const std::string& name) : log_(*log), name_(name) {}

  // The header lines from `p`; returns where the frames begin.
  const unsigned char* Headers(const unsigned char* p, const unsigned char* end) {
    while (p < end && *p == 'H') {
      const unsigned char* nl =
          static_cast<const unsigned char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
      if (!nl) nl = end;
      std::string_view line(reinterpret_cast<const char*>(p), static_cast<std::size_t>(nl - p));
      p = nl < end ? nl + 1 : end;
      if (line.size() < 2 || line[1] != ' ') break;
      const std::size_t colon = line.find(':');
      if (colon == std::string_view::npos) continue;
      log_.headers.emplace_back(std::string(line.substr(2, colon - 2)), std::string(line.substr(colon + 1)));
    }
    for (const auto& [k, v] : log_.headers) Header(k, v);
    return p;
  }

  void Frames(const unsigned char* p, const unsigned char* end) {
    Check();
    const std::size_t n = log_.i.size();
    prev_.assign(n, 0);
    prev2_.assign(n, 0);
    cur_.assign(n, 0);
    raw_.assign(std::max({n, log_.s.size(), log_.g.size(), log_.h.size()}) + 8, 0);
    slow_.assign(log_.s.size(), 0);
    log_.main.reserve((static_cast<std::size_t>(end - p) / 16 + 1) * n);  // frames are 25-60 bytes
    Reader r{p, end};
    while (r.p < end && !log_.stats.ended) {
      const unsigned char* start = r.p;
      const char type = static_cast<char>(*r.p++);
      r.eof = false;
      r.bit = 0;
      bool ok = true;
      switch (type) {
        case 'I':
        case 'P':
          ok = Main(r, type == 'I', end);
          break;
        case 'S':
          ok = Slow(r, end);
          break;
        case 'G':
          ok = Gps(r, end);
          break;
        case 'H':
          ok = Home(r, end);
          break;
        case 'E':
          ok = Event(r, end);
          break;
        default:
          ok = false;
      }
      if (!ok) {
        // Damage: resynchronise on the next frame byte after this frame's start.
        ++log_.stats.corrupt_frames;
        history_ = false;
        r.p = start + 1;
        while (r.p < end && !IsFrameType(*r.p)) ++r.p;
      }
    }
  }

 private:
  bool IsFrameType(unsigned char c) const {
    return c == 'I' || c == 'P' || c == 'E' || (c == 'S' && !log_.s.names.empty()) ||
           (c == 'G' && !log_.g.names.empty()) || (c == 'H' && !log_.h.names.empty());
  }
  // A frame ends well when the next byte starts a frame or the log ends there.
  bool EndsWell(const Reader& r, const unsigned char* end) const {
    if (r.eof) return false;
    const unsigned char* q = r.p + (r.bit ? 1 : 0);
    return q == end || (q < end && IsFrameType(*q));
  }

  void Header(const std::string& k, const std::string& v) {
    const auto ints = [&](std::vector<int>* out) {
      if (!ParseInts(v, out))
        throw Error(name_,
                    fmt::format("log {}: header \"{}\" is not a list of integers: {}", log_.index, k, v));
    };
    BlackboxFrameDef* def = nullptr;
    if (k.size() > 8 && k.rfind("Field ", 0) == 0 && k[7] == ' ') {
      switch (k[6]) {
        case 'I':
          def = &log_.i;
          break;
        case 'P':
          def = &log_.p;
          break;
        case 'S':
          def = &log_.s;
          break;
        case 'G':
          def = &log_.g;
          break;
        case 'H':
          def = &log_.h;
          break;
        default:
          break;
      }
    }
    if (def) {
      const std::string what = k.substr(8);
      if (what == "name") def->names = SplitComma(v);
      if (what == "signed") ints(&def->is_signed);
      if (what == "predictor") ints(&def->predictor);
      if (what == "encoding") ints(&def->encoding);
      return;
    }
    const auto number = [&](int* out) {
      std::vector<int> x;
      ints(&x);
      *out = x.empty() ? 0 : x[0];
    };
    if (k == "Data version") number(&log_.data_version);
    if (k == "I interval") number(&log_.i_interval);
    if (k == "P interval") {
      const std::size_t slash = v.find('/');
      std::vector<int> a, b;
      if (slash == std::string::npos) {
        // Betaflight 4's form ("P interval:16" beside "P ratio:8"): N over 1, every iteration counted,
        // so an inter frame's loopIteration is the last one's plus one (what blackbox_decode gives).
        ints(&a);
        log_.p_num = a.empty() ? 1 : a[0];
        log_.p_denom = 1;
      } else {
        if (!ParseInts(v.substr(0, slash), &a) || !ParseInts(v.substr(slash + 1), &b) || a.empty() ||
            b.empty())
          throw Error(name_, fmt::format("log {}: header \"P interval\" is not N or N/M: {}", log_.index, v));
        log_.p_num = a[0];
        log_.p_denom = b[0];
      }
    }
    if (k == "minthrottle") number(&minthrottle_);
    if (k == "vbatref") number(&vbatref_);
    if (k == "motorOutput") number(&minmotor_);
  }

  // Every frame type's definition complete and of known predictors and encodings.
  void Check() {
    const std::string where = fmt::format("log {} (byte {})", log_.index, log_.offset);
    if (log_.i.names.empty()) throw Error(name_, where + ": no \"Field I name\" header: not a blackbox log");
    if (log_.data_version != 2) {
      throw Error(name_,
                  fmt::format("{}: data version {} (crossid decodes version 2, Betaflight 3.x-4.x, INAV, "
                              "Emuflight)",
                              where, log_.data_version));
    }
    if (log_.i_interval < 1 || log_.i_interval > 1 << 20 || log_.p_num < 1 || log_.p_denom < 1 ||
        log_.p_num > 1 << 20 || log_.p_denom > 1 << 20) {
      throw Error(name_, fmt::format("{}: I interval {} or P interval {}/{} out of range", where,
                                     log_.i_interval, log_.p_num, log_.p_denom));
    }
    log_.p.names = log_.i.names;
    if (log_.p.is_signed.empty()) log_.p.is_signed = log_.i.is_signed;
    for (auto [def, letter] : {std::pair{&log_.i, 'I'}, std::pair{&log_.p, 'P'}, std::pair{&log_.s, 'S'},
                               std::pair{&log_.g, 'G'}, std::pair{&log_.h, 'H'}}) {
      const std::size_t n = def->names.size();
      if (n == 0) continue;
      if (def->is_signed.empty()) def->is_signed.assign(n, 0);
      if (n > 256) {
        // More fields than any firmware logs (Betaflight 4.x: ~50): a damaged or hostile header, refused
        // before it sizes the frame decoder.
        throw Error(name_,
                    fmt::format("{}: the {} frame declares {} fields, more than the 256 a blackbox frame "
                                "may have: a damaged header",
                                where, letter, n));
      }
      if (def->is_signed.size() != n || def->predictor.size() != n || def->encoding.size() != n) {
        throw Error(name_, fmt::format("{}: the {} frame's field headers disagree ({} names, {} signed, {} "
                                       "predictors, {} encodings)",
                                       where, letter, n, def->is_signed.size(), def->predictor.size(),
                                       def->encoding.size()));
      }
      for (std::size_t j = 0; j < n; ++j) {
        const int pr = def->predictor[j], en = def->encoding[j];
        if (pr < 0 || pr > 11 || en < 0 || en > 9 || en == 2) {
          throw Error(name_,
                      fmt::format("{}: {} field {} has predictor {} / encoding {}, which the format does not "
                                  "define",
                                  where, letter, def->names[j], pr, en));
        }
      }
    }
    iteration_ = log_.i.Find("loopIteration");
    time_ = log_.i.Find("time");
    motor0_ = log_.i.Find("motor[0]");
    if (iteration_ < 0 || time_ < 0)
      throw Error(name_, where + ": the main frame has no loopIteration or time field");
    if (log_.g.size()) gps_time_ = log_.g.Find("time");
  }

  // Reads the raw (unpredicted) values of `def` into raw_.
  void ReadFields(Reader& r, const BlackboxFrameDef& def) {
    const std::size_t n = def.size();
    std::int32_t* v = raw_.data();
    for (std::size_t j = 0; j < n;) {
      const int e = def.encoding[j];
      switch (e) {
        case kEncSignedVb:
          v[j++] = r.SignedVb();
          break;
        case kEncUnsignedVb:
          v[j++] = static_cast<std::int32_t>(r.UnsignedVb());
          break;
        case kEncNeg14Bit:
          v[j++] = -SignExtend(r.UnsignedVb(), 14);
          break;
        case kEncEliasDeltaU32:
          v[j++] = static_cast<std::int32_t>(r.EliasDeltaU32());
          break;
        case kEncEliasDeltaS32:
          v[j++] = r.EliasDeltaS32();
          break;
        case kEncNull:
          v[j++] = 0;
          break;
        case kEncTag2_3S32:
          r.Tag2_3S32(v + j);  // raw_ has room past n for a short last group
          j += 3;
          break;
        case kEncTag8_4S16:
          r.Tag8_4S16(v + j);
          j += 4;
          break;
        default: {  // kEncTag8_8Svb: up to 8 consecutive fields of this encoding
          int count = 1;
          while (count < 8 && j + static_cast<std::size_t>(count) < n &&
                 def.encoding[j + static_cast<std::size_t>(count)] == kEncTag8_8Svb)
            ++count;
          r.Tag8_8Svb(v + j, count);
          j += static_cast<std::size_t>(count);
        }
      }
    }
    r.Align();
  }

  // Whether loop iteration `it` is logged (the I / P interval pattern of the format).
  bool Logged(std::int64_t it) const {
    const std::int64_t m = it % log_.i_interval;
    return m == 0 || (m + log_.p_num - 1) % log_.p_denom < log_.p_num;
  }
  std::int64_t Skipped(std::int64_t last) const {
    std::int64_t n = 0;
    for (std::int64_t it = last + 1; !Logged(it) && n < log_.i_interval; ++it) ++n;
    return n;
  }

  static std::int32_t Wrap(std::int64_t v) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(v));
  }

  bool Main(Reader& r, bool intra, const unsigned char* end) {
    const BlackboxFrameDef& def = intra ? log_.i : log_.p;
    ReadFields(r, def);
    if (!EndsWell(r, end)) return false;
    const std::size_t n = def.size();
    if (!intra && !history_) {
      ++log_.stats.unreadable_frames;  // an inter frame without its intra frame
      return true;
    }
    const std::int64_t skipped =
        intra ? 0 : Skipped(static_cast<std::uint32_t>(prev_[static_cast<std::size_t>(iteration_)]));
    for (std::size_t j = 0; j < n; ++j) {
      const bool sgn = def.is_signed[j] != 0;
      std::int64_t pred = 0;
      switch (def.predictor[j]) {
        case kPredZero:
          break;
        case kPredPrevious:
          pred = prev_[j];
          break;
        case kPredStraightLine:
          pred = 2 * static_cast<std::int64_t>(prev_[j]) - prev2_[j];
          break;
        case kPredAverage2:
          pred = sgn ? (static_cast<std::int64_t>(prev_[j]) + prev2_[j]) / 2
                     : static_cast<std::int64_t>(
                           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(prev_[j])) +
                            static_cast<std::uint32_t>(prev2_[j])) /
                           2);
          break;
        case kPredMinThrottle:
          pred = minthrottle_;
          break;
        case kPredMotor0:
          pred = motor0_ >= 0 ? cur_[static_cast<std::size_t>(motor0_)] : 0;
          break;
        case kPredIncrement:
          pred = static_cast<std::int64_t>(static_cast<std::uint32_t>(prev_[j])) + 1 + skipped;
          break;
        case kPred1500:
          pred = 1500;
          break;
        case kPredVbatRef:
          pred = vbatref_;
          break;
        case kPredLastMainTime:
          pred = last_time_;
          break;
        case kPredMinMotor:
          pred = minmotor_;
          break;
        default:  // home coordinates have no meaning in a main frame
          break;
      }
      cur_[j] = Wrap(static_cast<std::int64_t>(raw_[j]) + pred);
    }
    const std::int64_t it = static_cast<std::uint32_t>(cur_[static_cast<std::size_t>(iteration_)]);
    const std::int64_t t = static_cast<std::uint32_t>(cur_[static_cast<std::size_t>(time_)]);
    if (have_last_ && (it < last_iteration_ || it > last_iteration_ + kMaxIterationJump || t < last_time_ ||
                       t > last_time_ + kMaxTimeJumpUs)) {
      return false;  // an implausible leap: damage
    }
    if (intra) {
      ++log_.stats.i_frames;
      prev2_ = cur_;
    } else {
      ++log_.stats.p_frames;
      prev2_ = prev_;
    }
    prev_ = cur_;
    history_ = true;
    have_last_ = true;
    last_iteration_ = it;
    last_time_ = t;
    log_.main.insert(log_.main.end(), cur_.begin(), cur_.end());
    log_.slow.insert(log_.slow.end(), slow_.begin(), slow_.end());
    return true;
  }

  // Frames without history: S, H and G (G's time and coordinates from predictors 10 and 7).
  bool Plain(Reader& r, const BlackboxFrameDef& def, const unsigned char* end,
             std::vector<std::int32_t>* out) {
    if (def.names.empty()) return false;
    ReadFields(r, def);
    if (!EndsWell(r, end)) return false;
    out->resize(def.size());
    int home = 0;
    for (std::size_t j = 0; j < def.size(); ++j) {
      std::int64_t pred = 0;
      switch (def.predictor[j]) {
        case kPredLastMainTime:
          pred = last_time_;
          break;
        case kPredHomeCoord:
          if (!have_home_) return true;  // no home yet: this G frame cannot be placed (skipped, not damage)
          pred = home_[static_cast<std::size_t>(std::min(home++, 1))];
          break;
        case kPred1500:
          pred = 1500;
          break;
        case kPredVbatRef:
          pred = vbatref_;
          break;
        case kPredMinThrottle:
          pred = minthrottle_;
          break;
        case kPredMinMotor:
          pred = minmotor_;
          break;
        default:
          break;
      }
      (*out)[j] = Wrap(static_cast<std::int64_t>(raw_[j]) + pred);
    }
    return true;
  }
  bool Slow(Reader& r, const unsigned char* end) {
    std::vector<std::int32_t> v;
    if (!Plain(r, log_.s, end, &v)) return false;
    if (v.size() == slow_.size()) slow_ = v;
    ++log_.stats.s_frames;
    return true;
  }
  bool Home(Reader& r, const unsigned char* end) {
    std::vector<std::int32_t> v;
    if (!Plain(r, log_.h, end, &v)) return false;
    if (v.size() >= 2) {
      home_ = {v[0], v[1]};
      have_home_ = true;
    }
    ++log_.stats.h_frames;
    return true;
  }
  bool Gps(Reader& r, const unsigned char* end) {
    std::vector<std::int32_t> v;
    if (!Plain(r, log_.g, end, &v)) return false;
    ++log_.stats.g_frames;
    if (v.size() == log_.g.size()) log_.gps.insert(log_.gps.end(), v.begin(), v.end());
    return true;
  }

  bool Event(Reader& r, const unsigned char* end) {
    const int type = r.Byte();
    BlackboxEvent e;
    e.type = type;
    e.row = log_.rows();
    switch (type) {
      case 0:
        e.name = "sync beep";
        e.value = r.UnsignedVb();
        break;
      case 13: {
        e.name = "inflight adjustment";
        const int function = r.Byte();
        if (function & 128) {
          for (int k = 0; k < 4; ++k) r.Byte();
        } else {
          e.value = r.SignedVb();
        }
        break;
      }
      case 14:
        e.name = "logging resume";
        e.value = r.UnsignedVb();
        last_iteration_ = e.value;
        last_time_ = r.UnsignedVb();
        have_last_ = true;
        break;
      case 15:
        e.name = "disarm";
        e.value = r.UnsignedVb();
        break;
      case 30:
        e.name = "flight mode";
        e.value = r.UnsignedVb();
        r.UnsignedVb();
        break;
      case 40:
        e.name = "imu failure";
        e.value = r.UnsignedVb();
        break;
      case 255: {
        e.name = "log end";
        static constexpr char kEnd[] = "End of log";
        for (std::size_t k = 0; k < sizeof kEnd; ++k) {
          if (static_cast<char>(r.Byte()) != kEnd[k]) return false;
        }
        if (r.eof) return false;
        ++log_.stats.e_frames;
        log_.events.push_back(e);
        log_.stats.ended = true;
        return true;
      }
      default:
        return false;  // an event whose payload the format does not say: damage
    }
    if (!EndsWell(r, end)) return false;
    ++log_.stats.e_frames;
    log_.events.push_back(std::move(e));
    return true;
  }

  BlackboxLog& log_;
  const std::string& name_;
  int minthrottle_ = 0, vbatref_ = 0, minmotor_ = 0;
  int iteration_ = -1, time_ = -1, motor0_ = -1, gps_time_ = -1;
  std::vector<std::int32_t> prev_, prev2_, cur_, raw_, slow_;
  std::array<std::int32_t, 2> home_{};
  bool history_ = false, have_home_ = false, have_last_ = false;
  std::int64_t last_iteration_ = 0, last_time_ = 0;
};

}  // namespace

int BlackboxFrameDef::Find(std::string_view name) const {
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return static_cast<int>(k);
  return -1;
}

const std::string* BlackboxLog::Header(std::string_view name) const {
  for (const auto& [k, v] : headers)
    if (k == name) return &v;
  return nullptr;
}

std::string BlackboxLog::Firmware() const {
  if (const std::string* r = Header("Firmware revision")) return *r;
  if (const std::string* t = Header("Firmware type")) return *t;
  return "unknown firmware";
}

std::vector<std::size_t> FindBlackboxLogs(std::string_view bytes) {
  std::vector<std::size_t> at;
  for (std::size_t p = bytes.find(kMarker); p != std::string_view::npos; p = bytes.find(kMarker, p + 1))
    at.push_back(p);
  return at;
}

namespace {

// One log of a file whose logs start at `starts` (FindBlackboxLogs): found once for the whole file, so
// that reading every log of a file costs its size, not its size times its logs.
BlackboxLog DecodeOne(std::string_view bytes, const std::vector<std::size_t>& starts, int index,
                      const std::string& name) {
  if (starts.empty())
    throw Error(name, "no blackbox log start marker (\"H Product:Blackbox flight data recorder\")");
  if (index < 1 || index > static_cast<int>(starts.size())) {
    throw Error(name, fmt::format("log {} asked for, the file holds {} log{} (crossid info lists them)",
                                  index, starts.size(), starts.size() == 1 ? "" : "s"));
  }
  const std::size_t a = starts[static_cast<std::size_t>(index - 1)];
  const std::size_t b = static_cast<std::size_t>(index) < starts.size()
                            ? starts[static_cast<std::size_t>(index)]
                            : bytes.size();
  BlackboxLog log;
  log.index = index;
  log.offset = a;
  log.size = b - a;
  const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
  Decoder d(&log, name);
  const unsigned char* frames = d.Headers(base + a, base + b);
  d.Frames(frames, base + b);
  if (log.stats.corrupt_frames) {
    log.warnings.push_back(fmt::format("log {}: {} damaged frame{} skipped", index, log.stats.corrupt_frames,
                                       log.stats.corrupt_frames == 1 ? "" : "s"));
  }
  if (!log.stats.ended)
    log.warnings.push_back(
        fmt::format("log {}: no end-of-log event (cut short, or still being written)", index));
  return log;
}

}  // namespace

BlackboxLog DecodeBlackbox(std::string_view bytes, int index, const std::string& name) {
  return DecodeOne(bytes, FindBlackboxLogs(bytes), index, name);
}

namespace {
std::vector<BlackboxLog> ReadLogsOf(const std::string& path, bool headers_only) {
  const std::string bytes = ReadWholeFile(path);
  std::vector<BlackboxLog> out;
  const std::vector<std::size_t> starts = FindBlackboxLogs(bytes);
  if (starts.empty())
    throw Error(path, "no blackbox log start marker (\"H Product:Blackbox flight data recorder\")");
  for (std::size_t k = 0; k < starts.size(); ++k) {
    if (!headers_only) {
      out.push_back(DecodeOne(bytes, starts, static_cast<int>(k + 1), path));
      continue;
    }
    BlackboxLog log;
    log.index = static_cast<int>(k + 1);
    log.offset = starts[k];
    log.size = (k + 1 < starts.size() ? starts[k + 1] : bytes.size()) - starts[k];
    const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
    Decoder(&log, path).Headers(base + log.offset, base + log.offset + log.size);
    out.push_back(std::move(log));
  }
  return out;
}
}  // namespace

std::vector<BlackboxLog> ReadBlackboxLogs(const std::string& path, bool headers_only) {
  return NamingOutOfMemory(path, [&] { return ReadLogsOf(path, headers_only); });
}

bool LooksLikeBlackboxFile(const std::string& path) {
  try {
    const std::string head = ReadFileHead(path, 4096);
    return head.find(kMarker.substr(0, 40)) != std::string::npos;
  } catch (const Error&) {
    return false;  // unreadable: the caller's reader says why
  }
}

std::string BlackboxCsv(const BlackboxLog& log) {
  std::string out;
  for (std::size_t j = 0; j < log.i.size(); ++j) {
    out += j ? "," : "";
    out += log.i.names[j] == "time" ? "time (us)" : log.i.names[j];
  }
  for (const auto& n : log.s.names) out += "," + n;
  out += '\n';
  for (std::size_t r = 0; r < log.rows(); ++r) {
    for (std::size_t j = 0; j < log.i.size(); ++j)
      fmt::format_to(std::back_inserter(out), "{}{}", j ? "," : "", log.Value(r, j));
    for (std::size_t j = 0; j < log.s.size(); ++j)
      fmt::format_to(std::back_inserter(out), ",{}", log.SlowValue(r, j));
    out += '\n';
  }
  return out;
}

}  // namespace crossid
