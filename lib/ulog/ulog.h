// A reader of PX4's ULog files, written from the public ULog file-format specification:
// header, flag bits, format definitions (nested types, arrays, padding), subscriptions,
// logged data, info and multi-info messages, parameters (and their defaults), logging and
// tagged logging messages, sync and dropout markers, appended data.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace crossid {

/// One flattened field of a topic: nested types and arrays expanded as pyulog names them
/// ("x_in[0]", "accel.x").
struct UlogField {
  std::string name;
  char kind;           ///< 'i' signed, 'u' unsigned, 'f' float, 'd' double, 'b' bool, 'c' char
  int size;            ///< bytes
  std::size_t offset;  ///< in the message payload (after the 2-byte msg_id)
};

/// A column as pyulog's ulog2csv writes it: a primitive field, or a char array as one string.
struct UlogCsvField {
  std::string name;
  std::string type;        ///< "float", "uint64_t", ... as the format names it
  std::size_t offset = 0;  ///< in the message payload (after the 2-byte msg_id)
  int string_length = 0;   ///< > 0: a char array of that many bytes, written up to its first NUL
};

struct UlogTopic {
  std::string name;
  int multi_id = 0;
  std::vector<UlogField> fields;             ///< timestamp first, padding left out
  std::vector<std::vector<double>> columns;  ///< one per field
  std::size_t message_size = 0;              ///< payload bytes the format defines
  /// pyulog's minimum: the format without its trailing top-level padding (not logged).
  std::size_t min_message_size = 0;
  std::vector<UlogCsvField> csv_fields;  ///< ulog2csv's columns, timestamp first
  std::string raw;                       ///< each message's first min_message_size bytes, in order
  std::size_t corrupt_messages = 0;      ///< data messages of the wrong size, skipped (as pyulog)
  std::size_t Rows() const { return columns.empty() ? 0 : columns[0].size(); }
  const std::vector<double>* Column(const std::string& field) const;
};

struct UlogLogMessage {
  int level = 0;
  std::uint64_t timestamp = 0;
  std::string text;
  int tag = -1;  ///< tagged logging ('C'), -1 otherwise
};

struct UlogFile {
  int version = 0;
  std::uint64_t start_timestamp = 0;
  /// 'I' messages: char arrays as text (up to a NUL), numbers as numbers, other arrays (binary
  /// data) as "<N bytes> " and their hex.
  std::map<std::string, std::string> info;
  /// 'M' (multi-part info) messages as pyulog keeps them: per key, each sequence of parts
  /// (a part that is "continued" joins the sequence before it), each part as `info` writes it.
  std::map<std::string, std::vector<std::vector<std::string>>> info_multiple;
  std::map<std::string, double> parameters;
  std::vector<UlogLogMessage> messages;
  std::vector<UlogTopic> topics;  ///< in subscription order
  std::size_t dropouts = 0;
  double dropout_ms = 0;
  std::vector<std::string> warnings;  ///< e.g. a cut-off last message, corrupt messages skipped
  std::size_t corrupt_messages = 0;   ///< data messages skipped for their size, all topics

  const UlogTopic* Find(const std::string& name, int multi_id = 0) const;
};

/// Reads a ULog file. Throws crossid::Error naming the file and the byte offset: bad magic, a
/// file shorter than its header, a format that names an unknown type, a data message whose
/// size differs from its format's. A message cut off at the end of the file is dropped with a
/// warning (the logger lost power).
/// `keep_message_bytes` keeps every data message's bytes in UlogTopic::raw, which
/// UlogTopicCsv needs (exact 64-bit integers); an import, which needs only the columns, leaves
/// it off and reads faster.
UlogFile ReadUlog(const std::string& path, bool keep_message_bytes = false);
UlogFile ParseUlog(const std::string& bytes, const std::string& name, bool keep_message_bytes = false);

/// True when the first bytes are ULog's magic.
bool LooksLikeUlog(const std::string& path);

/// The topic as pyulog 1.2.3's ulog2csv writes it: "timestamp,field,..." then one line per
/// message; top-level padding left out (nested padding kept, as pyulog keeps it), char arrays
/// as one string up to the first NUL, integers (64-bit too) exact from the message bytes,
/// floats in numpy's str() form (shortest round-trip, ".0" on whole numbers).
/// Needs the topic read with keep_message_bytes (throws crossid::Error otherwise).
std::string UlogTopicCsv(const UlogTopic& topic);

}  // namespace crossid
