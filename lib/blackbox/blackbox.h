// Betaflight / INAV / Emuflight blackbox logs (.bbl, .BFL), decoded natively from the format's
// public description (Betaflight's docs/development/Blackbox Internals.md): a file holds one or
// more logs, each a text header ("H name:value" lines: field names, signedness, predictors and
// encodings per frame type, the P interval, firmware) and then frames: I (intra) and P (inter)
// main frames, S (slow), G / H (GPS, home) and E (event). A field's value is its decoded number
// plus its predictor (zero, the previous frame, a straight line through the last two, their
// average, a header constant, motor[0], the loop increment, the home coordinate). There are no
// lengths or checksums: a frame is accepted when the byte after it starts a frame and its loop
// iteration and time move forward plausibly; otherwise it is counted as corrupt and decoding
// resynchronises on the next frame byte, the inter frames that follow waiting for an I frame.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace crossid {

/// One frame type's fields as the header declares them ("Field I name", "... signed", ...).
struct BlackboxFrameDef {
  std::vector<std::string> names;
  std::vector<int> is_signed, predictor, encoding;
  std::size_t size() const { return names.size(); }
  int Find(std::string_view name) const;  ///< index, or -1
};

struct BlackboxEvent {
  int type = 0;
  std::string name;        ///< "sync beep", "logging resume", "disarm", "flight mode", "log end", ...
  std::int64_t value = 0;  ///< the event's first number (the beep's time, the resume's iteration, ...)
  std::size_t row = 0;     ///< the main-frame row it follows
};

/// One log of a file, decoded.
struct BlackboxLog {
  int index = 0;           ///< 1-based, as blackbox_decode --index
  std::size_t offset = 0;  ///< where its start marker is in the file
  std::size_t size = 0;    ///< bytes up to the next log (or the end of the file)
  std::vector<std::pair<std::string, std::string>> headers;  ///< in file order
  int data_version = 0, i_interval = 0, p_num = 1, p_denom = 1;
  BlackboxFrameDef i, p, s, g, h;  ///< p holds only the predictors and encodings (names are i's)
  /// Main frames, row-major: rows() x i.size() 32-bit values (unsigned fields as their bits).
  std::vector<std::int32_t> main;
  /// The slow state (the latest S frame, zeros before the first) at each main row: rows() x s.size().
  std::vector<std::int32_t> slow;
  /// GPS frames with their time (microseconds, the G frame's own `time` field), row-major g.size().
  std::vector<std::int32_t> gps;
  std::vector<BlackboxEvent> events;
  struct Stats {
    std::size_t i_frames = 0, p_frames = 0, s_frames = 0, g_frames = 0, h_frames = 0, e_frames = 0;
    std::size_t corrupt_frames = 0;     ///< frames rejected (the byte after them not a frame, a bad jump)
    std::size_t unreadable_frames = 0;  ///< inter frames dropped because no intra frame preceded them
    bool ended = false;                 ///< a "log end" event closed the log
  } stats;
  std::vector<std::string> warnings;

  std::size_t rows() const { return i.size() ? main.size() / i.size() : 0; }
  /// A main-frame value as blackbox_decode prints it: int32 for a signed field, uint32 otherwise.
  std::int64_t Value(std::size_t row, std::size_t field) const {
    const std::int32_t v = main[row * i.size() + field];
    return i.is_signed[field] ? static_cast<std::int64_t>(v)
                              : static_cast<std::int64_t>(static_cast<std::uint32_t>(v));
  }
  std::int64_t SlowValue(std::size_t row, std::size_t field) const {
    const std::int32_t v = slow[row * s.size() + field];
    return s.is_signed[field] ? static_cast<std::int64_t>(v)
                              : static_cast<std::int64_t>(static_cast<std::uint32_t>(v));
  }
  const std::string* Header(std::string_view name) const;
  std::string Firmware() const;  ///< "Betaflight 4.2.9 (e097f4ab7) STM32F7X2", or the firmware type
};

/// Where each log of a file starts (its "H Product:Blackbox flight data recorder" marker).
std::vector<std::size_t> FindBlackboxLogs(std::string_view bytes);

/// Decodes log `index` (1-based) of the file's bytes. Throws crossid::Error naming `name` (and the
/// byte offset) for a header that cannot be decoded (missing field definitions, an unknown
/// predictor or encoding, data version 1) or an index out of range; damage in the frames is
/// skipped and counted in stats.
BlackboxLog DecodeBlackbox(std::string_view bytes, int index, const std::string& name);

/// The whole file's logs: headers only (no frames) when `headers_only`.
std::vector<BlackboxLog> ReadBlackboxLogs(const std::string& path, bool headers_only);

/// The file starts with (or, after some other data, holds) a blackbox log start marker.
bool LooksLikeBlackboxFile(const std::string& path);

/// The main frames as blackbox_decode writes them with --unit-vbat raw --unit-amperage raw
/// --unit-flags raw: "loopIteration, time (us), ..." header, one row per frame, the slow fields
/// appended (its derived energyCumulative column left out).
std::string BlackboxCsv(const BlackboxLog& log);

}  // namespace crossid
