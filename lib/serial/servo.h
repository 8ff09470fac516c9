// The Pololu micro serial servo controller (thesis section 2.3.4): its Pololu mode's
// absolute-position command and its Mini SSC II mode, from normalised inputs through the
// vehicle file's servo section. Pure; a decoder for tests.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace crossid {

enum class ServoProtocol { kPololu, kMiniSsc };

struct ServoMap {
  std::map<std::string, int> channels;  ///< input name -> servo output
  double min_us = 1000, center_us = 1500, max_us = 2000;
  int device = 1;  ///< Pololu mode device number
};

/// Normalised -1..1 to a pulse: -1 -> min, 0 -> center, 1 -> max, linear between; clamped
/// to the vehicle's own limits and to the board's 250-2750 us.
double PulseUs(const ServoMap& m, double normalised);

/// Pololu mode, command 4 (absolute position): 0x80, device, 0x04, servo, position >> 7,
/// position & 0x7F, position in 0.5 us steps (500-5500).
std::vector<std::uint8_t> PololuAbsolute(int device, int servo, double pulse_us);

/// Mini SSC II: 0xFF, servo, 0-254 (127 = 1500 us). Servo numbers 0-7 span 1000-2000 us; 8-15
/// (the same outputs) 500-2500 us, as the controller's extended range.
std::vector<std::uint8_t> MiniSsc(int servo, double pulse_us);

/// The commands for one tick: every mapped input, in the map's order.
std::vector<std::uint8_t> ServoCommands(const ServoMap& m, ServoProtocol p,
                                        const std::map<std::string, double>& inputs);

/// Decodes a stream of commands (either protocol) into (servo, pulse us) pairs, for tests.
std::vector<std::pair<int, double>> DecodeServoStream(const std::vector<std::uint8_t>& bytes);

}  // namespace crossid
