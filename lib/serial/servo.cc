#include "serial/servo.h"

#include <algorithm>
#include <cmath>

namespace crossid {

double PulseUs(const ServoMap& m, double u) {
  if (!std::isfinite(u)) u = 0;
  u = std::clamp(u, -1.0, 1.0);
  const double us =
      u < 0 ? m.center_us + u * (m.center_us - m.min_us) : m.center_us + u * (m.max_us - m.center_us);
  return std::clamp(std::clamp(us, m.min_us, m.max_us), 250.0, 2750.0);
}

std::vector<std::uint8_t> PololuAbsolute(int device, int servo, double pulse_us) {
  const int pos = static_cast<int>(std::lround(std::clamp(pulse_us, 250.0, 2750.0) * 2));  // 0.5 us steps
  return {0x80,
          static_cast<std::uint8_t>(device & 0x7F),
          0x04,
          static_cast<std::uint8_t>(servo & 0x7F),
          static_cast<std::uint8_t>((pos >> 7) & 0x7F),
          static_cast<std::uint8_t>(pos & 0x7F)};
}

std::vector<std::uint8_t> MiniSsc(int servo, double pulse_us) {
  const bool wide = servo >= 8;
  const double half = wide ? 1000.0 : 500.0;
  const int v =
      static_cast<int>(std::lround(std::clamp((pulse_us - 1500.0) / half * 127.0 + 127.0, 0.0, 254.0)));
  return {0xFF, static_cast<std::uint8_t>(servo), static_cast<std::uint8_t>(v)};
}

std::vector<std::uint8_t> ServoCommands(const ServoMap& m, ServoProtocol p,
                                        const std::map<std::string, double>& in) {
  std::vector<std::uint8_t> out;
  for (const auto& [name, ch] : m.channels) {
    auto it = in.find(name);
    if (it == in.end()) continue;
    const double us = PulseUs(m, it->second);
    const auto cmd = p == ServoProtocol::kPololu ? PololuAbsolute(m.device, ch, us) : MiniSsc(ch, us);
    out.insert(out.end(), cmd.begin(), cmd.end());
  }
  return out;
}

std::vector<std::pair<int, double>> DecodeServoStream(const std::vector<std::uint8_t>& b) {
  std::vector<std::pair<int, double>> out;
  for (std::size_t i = 0; i < b.size();) {
    if (b[i] == 0x80 && i + 5 < b.size() && b[i + 2] == 0x04) {
      const int pos = (b[i + 4] << 7) | b[i + 5];
      out.push_back({b[i + 3], pos / 2.0});
      i += 6;
    } else if (b[i] == 0xFF && i + 2 < b.size()) {
      const int servo = b[i + 1];
      const double half = servo >= 8 ? 1000.0 : 500.0;
      out.push_back({servo % 8, 1500.0 + (b[i + 2] - 127.0) / 127.0 * half});
      i += 3;
    } else {
      ++i;
    }
  }
  return out;
}

}  // namespace crossid
