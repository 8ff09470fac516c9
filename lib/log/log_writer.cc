#include "log/log_writer.h"

#include <fmt/format.h>

#include <cctype>
#include <cmath>
#include <iterator>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "log/log_reader.h"

namespace crossid {
namespace {

void CheckWritable(const Dataset& data) {
  const std::string where = data.source().empty() ? "log writer" : data.source();
  for (const auto& [k, v] : data.metadata().entries()) {
    if (!IsMetadataKey(k))
      throw Error(where, fmt::format("metadata key \"{}\" is not a name (letters, digits, _ - .)", k));
    if (k == "columns") throw Error(where, "metadata key \"columns\" is reserved for the column list");
    if (v.find_first_of("\r\n") != std::string::npos) {
      throw Error(where, fmt::format("metadata {} holds a line break", k));
    }
  }
  for (const auto& c : data.channels()) {
    if (c.name.empty() || c.name.find_first_of(" \t\r\n#") != std::string::npos) {
      throw Error(where, fmt::format("channel name \"{}\" cannot be a log column", c.name));
    }
    if (c.values.size() != data.size()) {
      throw Error(where, fmt::format("channel {} has {} values for {} samples", c.name, c.values.size(),
                                     data.size()));
    }
  }
}

}  // namespace

void WriteLog(const Dataset& data, std::ostream& out) { WriteLog(data, out, LogWriteOptions{}); }

void WriteLog(const Dataset& data, std::ostream& out, const LogWriteOptions& options) {
  CheckWritable(data);
  const int digits = options.significant_digits;
  const auto put = [digits](std::string& b, double v) {
    if (digits <= 0 || std::isnan(v)) {
      AppendDouble(b, v);
    } else {
      fmt::format_to(std::back_inserter(b), "{:.{}g}", v, digits);
    }
  };
  std::string buf;
  buf.reserve(1 << 17);
  buf += "# crossid-log 1\n";
  for (const auto& [k, v] : data.metadata().entries()) {
    buf += "# ";
    buf += k;
    buf += ": ";
    buf += v;
    buf += '\n';
  }
  buf += "# columns: t";
  for (const auto& c : data.channels()) {
    buf += ' ';
    buf += c.name;
  }
  buf += '\n';
  const auto& t = data.t();
  const auto& ch = data.channels();
  for (std::size_t i = 0; i < t.size(); ++i) {
    AppendDouble(buf, t[i]);  // time always exact
    for (const auto& c : ch) {
      buf += ' ';
      put(buf, c.values[i]);
    }
    buf += '\n';
    if (buf.size() > (1 << 16)) {
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
      if (!out) return;  // a full disk: the rest would fail too
    }
  }
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  // A failed stream is the caller's to report: WriteLogFile's atomic writer names the output and the
  // system's reason ("OUT.log: write failed: No space left on device"), where this would have named
  // the log the data came from.
}

void WriteLogFile(const Dataset& data, const std::string& path, const LogWriteOptions& options) {
  CheckWritable(data);
  WriteFileAtomically(path, [&](std::ostream& out) { WriteLog(data, out, options); });
}

std::string FormatLog(const Dataset& data) {
  std::ostringstream ss;
  WriteLog(data, ss);
  return ss.str();
}

}  // namespace crossid
