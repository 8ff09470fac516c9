// The INS packet (docs/ins-packet.md): what the IMU thread reads every 20 ms (thesis section
// 2.3.3): GPS position and velocity, barometer height, accelerations, angles, rates, the RC
// receiver's channels, optional airspeed and sonar. Pure: bytes in, messages out.
//
//   0xA5 0x5A | len (1) | id (1) | payload (len bytes, little-endian) | CRC-16 (2, little-endian)
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over len, id and payload.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

namespace crossid {

constexpr std::uint8_t kInsSync0 = 0xA5, kInsSync1 = 0x5A;
constexpr std::uint8_t kInsStateId = 0x01;

struct InsState {
  std::uint32_t time_ms = 0;
  double lat_deg = 0, lon_deg = 0;
  float gps_alt = 0;                  ///< m
  float vn = 0, ve = 0, vd = 0;       ///< m/s, GPS
  float x = 0, y = 0, z = 0;          ///< m, NED position estimate
  float baro_alt = 0;                 ///< m
  float acx = 0, acy = 0, acz = 0;    ///< m/s^2, body, gravity removed
  float phi = 0, theta = 0, psi = 0;  ///< rad
  float p = 0, q = 0, r = 0;          ///< rad/s
  std::array<std::uint16_t, 8> rc{};  ///< RC receiver pulses, us (ua ue uth ur mode ...)
  float airspeed = 0, sonar = 0;      ///< m/s, m: valid when the flags say so
  std::uint8_t flags = 0;             ///< bit 0 airspeed, bit 1 sonar, bit 2 GPS fix
  bool operator==(const InsState&) const = default;
};

constexpr std::size_t kInsPayloadSize = 4 + 16 + 16 + 12 + 4 + 12 + 12 + 12 + 16 + 8 + 1;  // 113
constexpr std::size_t kInsPacketSize = 2 + 1 + 1 + kInsPayloadSize + 2;

std::uint16_t Crc16Ccitt(const std::uint8_t* data, std::size_t n, std::uint16_t crc = 0xFFFF);

/// The packet's bytes.
std::vector<std::uint8_t> EncodeInsPacket(const InsState& s);

struct InsDecoderStats {
  std::size_t packets = 0;       ///< good packets emitted
  std::size_t crc_failures = 0;  ///< framed packets whose CRC failed (dropped)
  std::size_t foreign = 0;       ///< good CRC, unknown id or length (dropped)
  std::size_t resyncs = 0;       ///< times the decoder skipped bytes to find a sync
  std::size_t bytes_dropped = 0;
};

/// A stream decoder that survives anything: it looks for the sync bytes, checks the length
/// and the CRC, emits only packets whose CRC holds, resynchronises after a corrupt, truncated
/// or foreign packet (from the byte after the false sync), and holds at most one packet's
/// bytes (bounded memory).
class InsStreamDecoder {
 public:
  using Callback = std::function<void(const InsState&)>;
  explicit InsStreamDecoder(Callback on_packet) : cb_(std::move(on_packet)) {}
  void Feed(const std::uint8_t* data, std::size_t n);
  const InsDecoderStats& stats() const { return stats_; }
  std::size_t buffered() const { return n_; }

 private:
  void Drop(std::size_t k);
  Callback cb_;
  std::array<std::uint8_t, 2 * kInsPacketSize> buf_{};
  std::size_t n_ = 0;
  InsDecoderStats stats_;
};

/// Decodes one whole packet's bytes; false when it is not one.
bool DecodeInsPacket(const std::uint8_t* data, std::size_t n, InsState* out);

}  // namespace crossid
