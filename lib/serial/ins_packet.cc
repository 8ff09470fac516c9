#include "serial/ins_packet.h"

#include <cstring>

namespace crossid {
namespace {

template <typename T>
void Put(std::vector<std::uint8_t>& b, T v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  b.insert(b.end(), p, p + sizeof v);  // little-endian machines only, as the avionics
}

template <typename T>
T Take(const std::uint8_t*& p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  p += sizeof v;
  return v;
}

}  // namespace

namespace {
// The CRC's byte-at-a-time table (polynomial 0x1021, MSB first).
struct CrcTable {
  std::uint16_t t[256];
  constexpr CrcTable() : t{} {
    for (int i = 0; i < 256; ++i) {
      std::uint16_t c = static_cast<std::uint16_t>(i << 8);
      for (int b = 0; b < 8; ++b)
        c = (c & 0x8000) ? static_cast<std::uint16_t>((c << 1) ^ 0x1021) : static_cast<std::uint16_t>(c << 1);
      t[i] = c;
    }
  }
};
constexpr CrcTable kCrc;
}  // namespace

std::uint16_t Crc16Ccitt(const std::uint8_t* d, std::size_t n, std::uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i)
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrc.t[((crc >> 8) ^ d[i]) & 0xFF]);
  return crc;
}

std::vector<std::uint8_t> EncodeInsPacket(const InsState& s) {
  std::vector<std::uint8_t> b;
  b.reserve(kInsPacketSize);
  b.push_back(kInsSync0);
  b.push_back(kInsSync1);
  b.push_back(static_cast<std::uint8_t>(kInsPayloadSize));
  b.push_back(kInsStateId);
  Put(b, s.time_ms);
  Put(b, s.lat_deg);
  Put(b, s.lon_deg);
  for (float v : {s.gps_alt, s.vn, s.ve, s.vd, s.x, s.y, s.z, s.baro_alt, s.acx, s.acy, s.acz, s.phi, s.theta,
                  s.psi, s.p, s.q, s.r})
    Put(b, v);
  for (std::uint16_t v : s.rc) Put(b, v);
  Put(b, s.airspeed);
  Put(b, s.sonar);
  Put(b, s.flags);
  const std::uint16_t crc = Crc16Ccitt(b.data() + 2, b.size() - 2);
  Put(b, crc);
  return b;
}

bool DecodeInsPacket(const std::uint8_t* d, std::size_t n, InsState* out) {
  if (n != kInsPacketSize || d[0] != kInsSync0 || d[1] != kInsSync1 || d[2] != kInsPayloadSize ||
      d[3] != kInsStateId) {
    return false;
  }
  std::uint16_t crc;
  std::memcpy(&crc, d + n - 2, 2);
  if (Crc16Ccitt(d + 2, n - 4) != crc) return false;
  const std::uint8_t* p = d + 4;
  InsState s;
  s.time_ms = Take<std::uint32_t>(p);
  s.lat_deg = Take<double>(p);
  s.lon_deg = Take<double>(p);
  for (float* v : {&s.gps_alt, &s.vn, &s.ve, &s.vd, &s.x, &s.y, &s.z, &s.baro_alt, &s.acx, &s.acy, &s.acz,
                   &s.phi, &s.theta, &s.psi, &s.p, &s.q, &s.r})
    *v = Take<float>(p);
  for (auto& v : s.rc) v = Take<std::uint16_t>(p);
  s.airspeed = Take<float>(p);
  s.sonar = Take<float>(p);
  s.flags = Take<std::uint8_t>(p);
  *out = s;
  return true;
}

void InsStreamDecoder::Drop(std::size_t k) {
  std::memmove(buf_.data(), buf_.data() + k, n_ - k);
  n_ -= k;
}

void InsStreamDecoder::Feed(const std::uint8_t* data, std::size_t len) {
  std::size_t i = 0;
  while (i < len || n_ >= 4) {
    // Top up the buffer (bounded: at most two packets' bytes).
    const std::size_t room = buf_.size() - n_;
    const std::size_t take = std::min(room, len - i);
    std::memcpy(buf_.data() + n_, data + i, take);
    n_ += take;
    i += take;
    bool progressed = false;
    while (n_ >= 2) {
      // Find the sync.
      std::size_t s = 0;
      while (s + 1 < n_ && !(buf_[s] == kInsSync0 && buf_[s + 1] == kInsSync1)) ++s;
      if (s > 0) {
        if (s + 1 >= n_ && buf_[n_ - 1] == kInsSync0)
          s = n_ - 1;  // keep a lone first sync byte
        else if (s + 1 >= n_)
          s = n_;
        stats_.resyncs++;
        stats_.bytes_dropped += s;
        Drop(s);
        progressed = true;
        continue;
      }
      if (n_ < 4) break;
      if (buf_[2] != kInsPayloadSize || buf_[3] != kInsStateId) {
        // A length that lies, or a packet we do not know: not ours; look again one byte on.
        stats_.foreign++;
        stats_.bytes_dropped += 1;
        Drop(1);
        progressed = true;
        continue;
      }
      if (n_ < kInsPacketSize) break;
      InsState st;
      if (DecodeInsPacket(buf_.data(), kInsPacketSize, &st)) {
        stats_.packets++;
        Drop(kInsPacketSize);
        cb_(st);
      } else {
        stats_.crc_failures++;
        stats_.bytes_dropped += 1;
        Drop(1);  // resynchronise from the byte after the false sync
      }
      progressed = true;
    }
    if (i >= len && !progressed) break;
  }
}

}  // namespace crossid
