// ArduPilot DataFlash logs (.bin), read natively from the format's public description (ArduPilot's
// "Downloading and Analyzing Data Logs" and LogStructure.h): messages framed by 0xA3 0x95 and a
// type byte; FMT messages (type 128, the one type the format itself fixes) define every other type
// by its length, name, format characters and column names; FMTU, UNIT and MULT give units and
// multipliers. A type is known only through its FMT: ids differ between firmware versions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace crossid {

/// One message type as its FMT (and FMTU) declare it.
struct DataflashType {
  int id = 0;
  int length = 0;  ///< of a whole message, the 3 header bytes included (FMT's Length)
  std::string name, format;
  std::vector<std::string> columns;
  std::vector<std::string> units;   ///< per column from FMTU / UNIT; empty when none declared
  std::vector<double> multipliers;  ///< per column from FMTU / MULT (NaN: none)
  std::vector<int> offsets;         ///< of each column in the payload
  bool decodable = false;           ///< the format characters are all known and fit the length
  std::size_t count = 0;            ///< messages of the type in the log
  /// Whether the messages' payloads are held (DataflashReadOptions::types); a type not kept is
  /// counted only, and Value/Text must not be asked for its rows.
  bool kept = true;
  std::string payloads;  ///< every message's payload (length - 3 bytes), one after another
  const char* Payload(std::size_t row) const {
    return payloads.data() + row * static_cast<std::size_t>(length - 3);
  }
  int Column(const std::string& name) const;  ///< index, or -1
};

struct DataflashLog {
  std::string path;
  std::uint64_t file_bytes = 0;                        ///< the size of the log read
  std::vector<DataflashType> types;                    ///< in the order of their FMT
  std::vector<int> by_id = std::vector<int>(256, -1);  ///< FMT id -> index in types (-1: none; the latest
                                                       ///< FMT of an id wins)
  std::size_t messages = 0;                            ///< decoded messages (FMT included)
  std::size_t skipped_bytes = 0;     ///< bytes between messages that were not a message start
  std::size_t unknown_messages = 0;  ///< headers of a type no FMT had declared (skipped)
  bool truncated = false;            ///< the last message was cut off
  std::vector<std::string> warnings;
  std::vector<std::pair<std::string, double>> parameters;  ///< PARM Name, Value in file order

  const DataflashType* Find(const std::string& name) const;
  /// A numeric field as pymavlink's DFReader gives it: c C e E divided by 100, L by 1e7, floats
  /// widened to double; with apply_units, the FMTU multiplier too. NaN for a text field.
  double Value(const DataflashType& t, std::size_t row, int column, bool apply_units = false) const;
  /// A text field (n N Z) without its trailing NULs; a number's text otherwise.
  std::string Text(const DataflashType& t, std::size_t row, int column) const;
};

struct DataflashReadOptions {
  /// The types whose payloads are kept (by name); empty: all. FMT, FMTU, UNIT, MULT and PARM are
  /// always read. Every other type is still declared and counted, but its messages are not held:
  /// a command that needs RATE and SIDD of a 1 GB log holds those, not the log.
  std::vector<std::string> types;
};

/// Reads and parses the file, streamed through a 4 MiB buffer: memory is the payloads kept, not
/// the file. Throws crossid::Error naming the file for an unreadable file or one with no
/// DataFlash message at all; damage inside (garbage between messages, a truncated last message, a
/// FMT whose length lies) is skipped with its counts in warnings.
DataflashLog ReadDataflash(const std::string& path, const DataflashReadOptions& options = {});
/// The same from bytes in memory; `name` stands for the file in messages.
DataflashLog ParseDataflash(std::string_view bytes, const std::string& name,
                            const DataflashReadOptions& options = {});

/// True when the file starts with a DataFlash message header (0xA3 0x95).
bool LooksLikeDataflash(const std::string& path);

/// The type's messages as CSV, "TimeUS,..." then one row per message, in DFReader's values
/// (numbers as Python prints them: shortest round-trip, ".0" on a whole float).
std::string DataflashCsv(const DataflashLog& log, const DataflashType& t, bool apply_units = false);

/// The size in bytes of one field of format character c, 0 for an unknown character.
int DataflashFieldSize(char c);

}  // namespace crossid
