#include "common/csv.h"

#include <fmt/format.h>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"

namespace crossid {

const std::vector<double>* CsvTable::Find(const std::string& n) const {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == n) return &columns[i];
  }
  return nullptr;
}

CsvTable ParseCsv(const std::string& text, const std::string& name) {
  CsvTable t;
  std::size_t line = 0, pos = 0;
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string l = text.substr(pos, end - pos);
    pos = end + 1;
    ++line;
    if (!l.empty() && l.back() == '\r') l.pop_back();
    if (l.empty() || l[0] == '#') {
      if (pos > text.size()) break;
      continue;
    }
    std::vector<std::string> f;
    std::size_t a = 0;
    while (true) {
      const std::size_t b = l.find(',', a);
      std::string cell = l.substr(a, b == std::string::npos ? std::string::npos : b - a);
      while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
      while (!cell.empty() && cell.back() == ' ') cell.pop_back();
      f.push_back(cell);
      if (b == std::string::npos) break;
      a = b + 1;
    }
    if (t.names.empty()) {
      t.names = f;
      t.columns.assign(f.size(), {});
      continue;
    }
    if (f.size() != t.names.size()) {
      throw Error(name, line, fmt::format("expected {} fields, found {}", t.names.size(), f.size()));
    }
    for (std::size_t i = 0; i < f.size(); ++i) {
      const auto v = ParseDouble(f[i]);
      if (!v)
        throw Error(name, line,
                    fmt::format("field {} ({}) is not a number: \"{}\"", i + 1, t.names[i], f[i]));
      t.columns[i].push_back(*v);
    }
    if (pos > text.size()) break;
  }
  if (t.names.empty()) throw Error(name, "empty file: a CSV with a header line is needed");
  if (t.columns.empty() || t.columns[0].empty()) throw Error(name, "no data rows under the header");
  return t;
}

CsvTable ReadCsv(const std::string& path) { return ParseCsv(ReadWholeFile(path), path); }

}  // namespace crossid
