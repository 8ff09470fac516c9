// A CSV table with a header line (thrust stands, PX4's ulog2csv, Betaflight's blackbox_decode).
// Fields are trimmed of blanks; '#' lines are comments. Numbers include inf, -inf and nan (any
// case), as ulog2csv writes them. A file that starts with the gzip magic is read through zlib.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace crossid {

struct CsvOptions {
  /// false: a field that is not a number is an error "FILE:LINE: field N (NAME) is not a number".
  /// true: such a column is a text column: its cells read as NaN and its name is in
  /// CsvTable::text_columns with its first text (blackbox_decode's flag columns hold names).
  bool allow_text_columns = false;
};

struct CsvTable {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;
  std::map<std::string, std::string> text_columns;  ///< column -> its first cell that is not a number
  const std::vector<double>* Find(const std::string& name) const;
};

/// Throws crossid::Error "FILE:LINE: ..." for a row of the wrong width or (unless allowed) a
/// field that is not a number.
CsvTable ReadCsv(const std::string& path, const CsvOptions& options = {});
CsvTable ParseCsv(const std::string& text, const std::string& name, const CsvOptions& options = {});

/// A CSV cell as a number: what ParseDouble reads, and inf / -inf / +inf / infinity / nan in any case.
bool ParseCsvNumber(const std::string& cell, double* out);

/// The whole text of a file, through zlib when it starts with the gzip magic (1f 8b); the
/// decompressed size is capped at 4 GiB. Errors name the file.
std::string ReadTextMaybeGzip(const std::string& path);

}  // namespace crossid
