// libFuzzer target for the INS packet codec (docs/ins-packet.md). Two checks on every input:
//  1. Stream: any bytes, in any chunking, never crash, never emit a packet whose CRC fails,
//     keep the buffer bounded, and every emitted state re-encodes to a packet that decodes to
//     the same state, bit for bit (NaN payloads included).
//  2. Round trip: a state built from the input's bytes (every field, any bit pattern), encoded,
//     wrapped in the input's other bytes as noise and fed in chunks, is decoded exactly once
//     and equals, bit for bit, what was encoded.
//   clang++ -fsanitize=fuzzer,address ... (scripts/test.sh builds and runs it briefly when clang is present)
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "serial/ins_packet.h"

namespace {

// Every float field of the packet, for the bitwise comparison and the state built from bytes.
constexpr float crossid::InsState::*kFloatFields[] = {
    &crossid::InsState::gps_alt, &crossid::InsState::vn,       &crossid::InsState::ve,
    &crossid::InsState::vd,      &crossid::InsState::x,        &crossid::InsState::y,
    &crossid::InsState::z,       &crossid::InsState::baro_alt, &crossid::InsState::acx,
    &crossid::InsState::acy,     &crossid::InsState::acz,      &crossid::InsState::phi,
    &crossid::InsState::theta,   &crossid::InsState::psi,      &crossid::InsState::p,
    &crossid::InsState::q,       &crossid::InsState::r,        &crossid::InsState::airspeed,
    &crossid::InsState::sonar};

// Field-by-field bitwise equality: operator== says NaN != NaN, the codec must keep the bits.
template <typename T>
bool SameBits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

bool SameState(const crossid::InsState& a, const crossid::InsState& b) {
  bool same =
      SameBits(a.time_ms, b.time_ms) && SameBits(a.lat_deg, b.lat_deg) && SameBits(a.lon_deg, b.lon_deg);
  for (auto f : kFloatFields) {
    same = same && SameBits(a.*f, b.*f);
  }
  return same && a.rc == b.rc && a.flags == b.flags;
}

// Reads the next bytes of the input into `v` (zeros once the input is used up).
class Bytes {
 public:
  Bytes(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  template <typename T>
  void Into(T* v) {
    std::uint8_t b[sizeof(T)] = {};
    for (std::size_t i = 0; i < sizeof(T) && at_ < n_; ++i) b[i] = d_[at_++];
    std::memcpy(v, b, sizeof(T));
  }

 private:
  const std::uint8_t* d_;
  std::size_t n_, at_ = 0;
};

void CheckStream(const std::uint8_t* data, std::size_t size) {
  crossid::InsStreamDecoder dec([](const crossid::InsState& s) {
    const auto b = crossid::EncodeInsPacket(s);
    crossid::InsState back;
    if (!crossid::DecodeInsPacket(b.data(), b.size(), &back) || !SameState(back, s)) std::abort();
  });
  const std::size_t chunk = size ? 1 + data[0] % 64 : 1;  // the first byte chooses the chunk size
  for (std::size_t i = 0; i < size; i += chunk) dec.Feed(data + i, std::min(chunk, size - i));
  if (dec.buffered() > 2 * crossid::kInsPacketSize) std::abort();
}

void CheckRoundTrip(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  crossid::InsState s;
  in.Into(&s.time_ms);
  in.Into(&s.lat_deg);
  in.Into(&s.lon_deg);
  for (auto f : kFloatFields) {
    in.Into(&(s.*f));
  }
  for (auto& c : s.rc) in.Into(&c);
  in.Into(&s.flags);
  const std::vector<std::uint8_t> packet = crossid::EncodeInsPacket(s);
  if (packet.size() != crossid::kInsPacketSize) std::abort();
  crossid::InsState whole;
  if (!crossid::DecodeInsPacket(packet.data(), packet.size(), &whole) || !SameState(whole, s)) std::abort();
  // The packet between two runs of noise without a sync byte (noise with one could frame a packet
  // of its own), in chunks.
  std::vector<std::uint8_t> stream;
  const std::size_t noise = std::min<std::size_t>(size, 64);
  for (std::size_t i = 0; i < noise; ++i) stream.push_back(data[i] == crossid::kInsSync0 ? 0 : data[i]);
  stream.insert(stream.end(), packet.begin(), packet.end());
  for (std::size_t i = 0; i < noise; ++i)
    stream.push_back(data[size - 1 - i] == crossid::kInsSync0 ? 0 : data[size - 1 - i]);
  int decoded = 0;
  crossid::InsStreamDecoder dec([&](const crossid::InsState& got) {
    ++decoded;
    if (!SameState(got, s)) std::abort();
  });
  const std::size_t chunk = size ? 1 + data[size - 1] % 37 : 1;
  for (std::size_t i = 0; i < stream.size(); i += chunk)
    dec.Feed(stream.data() + i, std::min(chunk, stream.size() - i));
  if (decoded != 1) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  CheckStream(data, size);
  CheckRoundTrip(data, size);
  return 0;
}
