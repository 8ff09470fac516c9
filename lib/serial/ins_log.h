// The INS packet (docs/ins-packet.md) as a crossid log's row and back: what `crossid record`
// writes for each packet and `crossid replay` sends for each sample. The receiver's stick pulses
// are normalised through the vehicle file's servo.pulse_us (the same mapping the servo
// controller's commands use, lib/serial/servo.h), so a recorded stick reads as the inputs ua, ue,
// uth, ur of the thesis's logs.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "dataset/dataset.h"
#include "serial/ins_packet.h"
#include "serial/servo.h"

namespace crossid {

/// The columns of a recorded log after t, in order.
const std::vector<std::string>& InsLogColumns();

/// A recorded log's header: "# crossid-log 1", its metadata (rate_hz, note) and columns, as the
/// log writer writes them.
std::string InsLogHeader(const std::string& note, double rate_hz = 50);

/// Appends one row (t, then every column, a line break) for packet `s` at time t. The stick
/// channels are the RC pulses through `pulses` (0 us, no pulse: nan); mode is 1 when channel 5 is
/// above the centre pulse; airspeed and sonar_alt are nan unless the packet's flags say valid.
/// lat and lon are written exactly, the packet's floats in their shortest form.
void AppendInsLogRow(const InsState& s, double t, const ServoMap& pulses, std::string* line);

/// The packet of sample k of a log (replay): columns the log lacks, and nan values, are 0; the
/// sticks go back through `pulses`; airspeed and sonar are flagged valid when finite.
InsState InsStateOfSample(const Dataset& log, std::size_t k, const ServoMap& pulses);

/// A receiver pulse as a normalised input (the inverse of PulseUs): min -> -1, center -> 0,
/// max -> 1, linear on each side; 0 us (no pulse) is nan.
double NormalisedPulse(const ServoMap& m, std::uint16_t pulse_us);

}  // namespace crossid
