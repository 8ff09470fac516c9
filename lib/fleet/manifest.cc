#include "fleet/manifest.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/suggest.h"

namespace crossid::fleet {

namespace {

// A manifest's row before its jobs are split out.
struct Row {
  std::size_t line = 0;
  std::string vehicle, date, log, jobs, base;
};

std::string Trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

// One CSV line's fields: commas separate, "..." quotes (with "" for a quote), blanks around a field
// are dropped.
std::vector<std::string> CsvFields(const std::string& line, const std::string& path, std::size_t lineno) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false, was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"' && Trim(cur).empty()) {
      quoted = was_quoted = true;
      cur.clear();
    } else if (c == ',') {
      out.push_back(was_quoted ? cur : Trim(cur));
      cur.clear();
      was_quoted = false;
    } else {
      cur += c;
    }
  }
  if (quoted) throw Error(path, lineno, "a quoted field is not closed");
  out.push_back(was_quoted ? cur : Trim(cur));
  return out;
}

const std::vector<std::string>& Columns() {
  static const std::vector<std::string> c = {"vehicle", "date", "log", "jobs", "base"};
  return c;
}

std::vector<Row> ReadCsvRows(const std::string& path, const std::string& text) {
  std::vector<Row> rows;
  std::istringstream in(text);
  std::string line;
  std::size_t lineno = 0;
  std::vector<int> column_of;  // field index -> column (0..4)
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto fields = CsvFields(line, path, lineno);
    if (column_of.empty()) {
      bool seen[5] = {};
      for (std::string name : fields) {
        if (name == "job") name = "jobs";
        int k = -1;
        for (int c = 0; c < 5; ++c)
          if (Columns()[static_cast<std::size_t>(c)] == name) k = c;
        if (k < 0)
          throw Error(path, lineno,
                      fmt::format("no manifest column {}{} (the columns: vehicle, date, log, jobs, base)",
                                  QuoteForMessage(name, 30), DidYouMean(name, Columns())));
        if (seen[k]) throw Error(path, lineno, fmt::format("the column \"{}\" appears twice", name));
        seen[k] = true;
        column_of.push_back(k);
      }
      for (int c = 0; c < 4; ++c)
        if (!seen[c])
          throw Error(
              path, lineno,
              fmt::format("the header has no column \"{}\" (it needs vehicle, date, log, jobs; base may "
                          "be given here or per row)",
                          Columns()[static_cast<std::size_t>(c)]));
      continue;
    }
    if (fields.size() != column_of.size())
      throw Error(path, lineno, fmt::format("{} fields, the header has {}", fields.size(), column_of.size()));
    Row r;
    r.line = lineno;
    std::string* slot[5] = {&r.vehicle, &r.date, &r.log, &r.jobs, &r.base};
    for (std::size_t i = 0; i < fields.size(); ++i) *slot[column_of[i]] = fields[i];
    rows.push_back(std::move(r));
  }
  if (column_of.empty())
    throw Error(path, "the manifest is empty (a CSV needs a header: vehicle,date,log,jobs,base)");
  return rows;
}

std::string Scalar(const YAML::Node& n, const std::string& path, const char* what) {
  if (!n || n.IsNull()) return "";
  if (!n.IsScalar())
    throw Error(path, static_cast<std::size_t>(n.Mark().line + 1),
                fmt::format("{} must be a single value", what));
  return n.as<std::string>();
}

// "jobs" as a YAML list or one string of ';'-separated jobs.
std::string Jobs(const YAML::Node& n, const std::string& path) {
  if (!n || n.IsNull()) return "";
  if (n.IsScalar()) return n.as<std::string>();
  if (!n.IsSequence())
    throw Error(path, static_cast<std::size_t>(n.Mark().line + 1),
                "jobs must be a list of jobs or one string");
  std::string out;
  for (const auto& j : n) {
    const std::string s = Scalar(j, path, "a job");
    if (s.find(';') != std::string::npos)
      throw Error(path, static_cast<std::size_t>(j.Mark().line + 1), "a job in a list holds no ';'");
    if (!out.empty()) out += ';';
    out += s;
  }
  return out;
}

std::vector<Row> ReadYamlRows(const std::string& path, const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error(path, static_cast<std::size_t>(e.mark.line + 1), e.msg);
  }
  if (!root.IsMap() || !root["flights"] || !root["flights"].IsSequence())
    throw Error(path, "a YAML manifest is a map with a list \"flights\" (docs/fleet.md)");
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (k != "format" && k != "flights" && k != "base" && k != "jobs" && k != "vehicle")
      throw Error(
          path, static_cast<std::size_t>(kv.first.Mark().line + 1),
          fmt::format("no manifest key {} (format, base, jobs, vehicle, flights)", QuoteForMessage(k, 30)));
  }
  if (root["format"] && Scalar(root["format"], path, "format") != "crossid-manifest/1")
    throw Error(path, static_cast<std::size_t>(root["format"].Mark().line + 1),
                "format must be crossid-manifest/1");
  const std::string base = Scalar(root["base"], path, "base");
  const std::string jobs = Jobs(root["jobs"], path);
  const std::string vehicle = Scalar(root["vehicle"], path, "vehicle");
  std::vector<Row> rows;
  for (const auto& f : root["flights"]) {
    const auto line = static_cast<std::size_t>(f.Mark().line + 1);
    if (!f.IsMap()) throw Error(path, line, "a flight is a map (vehicle, date, log, jobs, base)");
    for (const auto& kv : f) {
      const std::string k = kv.first.as<std::string>();
      bool known = false;
      for (const auto& c : Columns()) known = known || c == k;
      if (!known)
        throw Error(path, static_cast<std::size_t>(kv.first.Mark().line + 1),
                    fmt::format("no flight key {}{} (vehicle, date, log, jobs, base)", QuoteForMessage(k, 30),
                                DidYouMean(k, Columns())));
    }
    Row r;
    r.line = line;
    r.vehicle = f["vehicle"] ? Scalar(f["vehicle"], path, "vehicle") : vehicle;
    r.date = Scalar(f["date"], path, "date");
    r.log = Scalar(f["log"], path, "log");
    r.jobs = f["jobs"] ? Jobs(f["jobs"], path) : jobs;
    r.base = f["base"] ? Scalar(f["base"], path, "base") : base;
    rows.push_back(std::move(r));
  }
  return rows;
}

bool IsDigits(const std::string& s, std::size_t at, std::size_t n) {
  if (at + n > s.size()) return false;
  for (std::size_t i = at; i < at + n; ++i)
    if (!std::isdigit(static_cast<unsigned char>(s[i]))) return false;
  return true;
}

std::string Resolve(const std::filesystem::path& folder, const std::string& p) {
  if (p.empty() || p[0] == '/') return p;
  return (folder / p).lexically_normal().string();
}

bool IsRegularFile(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

}  // namespace

std::string ManifestJob::Canonical() const {
  std::string s = model;
  for (const auto& o : options) {
    s += ' ';
    s += o;
  }
  return s;
}

std::vector<std::string> SplitWords(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  bool in_word = false;
  char quote = 0;
  for (char c : text) {
    if (quote) {
      if (c == quote)
        quote = 0;
      else
        cur += c;
    } else if (c == '"' || c == '\'') {
      quote = c;
      in_word = true;
    } else if (std::isspace(static_cast<unsigned char>(c))) {
      if (in_word) out.push_back(cur);
      cur.clear();
      in_word = false;
    } else {
      cur += c;
      in_word = true;
    }
  }
  if (quote) throw Error(fmt::format("a {} quote is not closed", quote == '"' ? "double" : "single"));
  if (in_word) out.push_back(cur);
  return out;
}

bool IsIsoDate(const std::string& d) {
  if (!IsDigits(d, 0, 4) || d.size() < 10 || d[4] != '-' || !IsDigits(d, 5, 2) || d[7] != '-' ||
      !IsDigits(d, 8, 2))
    return false;
  const int month = std::stoi(d.substr(5, 2)), day = std::stoi(d.substr(8, 2));
  if (month < 1 || month > 12 || day < 1 || day > 31) return false;
  if (d.size() == 10) return true;
  if ((d[10] != 'T' && d[10] != ' ') || !IsDigits(d, 11, 2) || d.size() < 16 || d[13] != ':' ||
      !IsDigits(d, 14, 2))
    return false;
  if (std::stoi(d.substr(11, 2)) > 23 || std::stoi(d.substr(14, 2)) > 59) return false;
  if (d.size() == 16) return true;
  return d.size() == 19 && d[16] == ':' && IsDigits(d, 17, 2) && std::stoi(d.substr(17, 2)) <= 60;
}

Manifest ReadManifest(const std::string& path, const JobChecker& check) {
  const std::string text = ReadWholeFile(path);
  const std::string ext = std::filesystem::path(path).extension().string();
  const bool yaml = ext == ".yaml" || ext == ".yml";
  const std::vector<Row> rows = yaml ? ReadYamlRows(path, text) : ReadCsvRows(path, text);
  const std::filesystem::path folder = std::filesystem::absolute(path).lexically_normal().parent_path();
  Manifest m;
  m.path = path;
  m.folder = folder.string();
  std::unordered_map<std::string, std::size_t> seen;  // vehicle, log, job -> the line
  std::unordered_map<std::string, bool> exists;
  auto file_exists = [&](const std::string& p) {
    auto it = exists.find(p);
    if (it == exists.end()) it = exists.emplace(p, IsRegularFile(p)).first;
    return it->second;
  };
  for (const Row& r : rows) {
    if (r.vehicle.empty()) throw Error(path, r.line, "no vehicle");
    if (r.vehicle.size() > 200 || r.vehicle.find_first_of("\n\t") != std::string::npos)
      throw Error(path, r.line, "a vehicle id is one short line");
    if (!IsIsoDate(r.date))
      throw Error(path, r.line,
                  fmt::format("date {} is not ISO 8601 (YYYY-MM-DD or YYYY-MM-DDTHH:MM[:SS])",
                              QuoteForMessage(r.date, 30)));
    if (r.log.empty()) throw Error(path, r.line, "no log");
    if (r.base.empty())
      throw Error(path, r.line, "no base vehicle file (a base column, or base: in a YAML manifest)");
    const std::string log = Resolve(folder, r.log), base = Resolve(folder, r.base);
    if (!file_exists(log)) throw Error(path, r.line, fmt::format("the log {} is not a readable file", log));
    if (!file_exists(base))
      throw Error(path, r.line, fmt::format("the base vehicle file {} is not a readable file", base));
    if (Trim(r.jobs).empty())
      throw Error(path, r.line, "no jobs (e.g. thrust, or \"gyro --mode hover --axis roll\")");
    std::size_t start = 0;
    while (start <= r.jobs.size()) {
      std::size_t end = r.jobs.find(';', start);
      if (end == std::string::npos) end = r.jobs.size();
      const std::string one = Trim(r.jobs.substr(start, end - start));
      start = end + 1;
      if (one.empty()) throw Error(path, r.line, "an empty job between ';'");
      std::vector<std::string> words;
      try {
        words = SplitWords(one);
      } catch (const Error& e) {
        throw Error(path, r.line, fmt::format("job {}: {}", QuoteForMessage(one, 40), e.what()));
      }
      ManifestJob j;
      j.index = m.jobs.size();
      j.line = r.line;
      j.vehicle = r.vehicle;
      j.date = r.date;
      j.log = log;
      j.base = base;
      j.log_text = r.log;
      j.base_text = r.base;
      j.model = words[0];
      j.options.assign(words.begin() + 1, words.end());
      if (check) {
        const std::string why = check(j.model, j.options);
        if (!why.empty()) throw Error(path, r.line, fmt::format("job {}: {}", QuoteForMessage(one, 60), why));
      }
      const std::string key = j.vehicle + '\n' + j.log + '\n' + j.Canonical();
      const auto [it, fresh] = seen.emplace(key, r.line);
      if (!fresh)
        throw Error(path, r.line,
                    fmt::format("duplicate of line {}: vehicle {}, log {}, job \"{}\"", it->second, j.vehicle,
                                r.log, j.Canonical()));
      m.jobs.push_back(std::move(j));
    }
  }
  if (m.jobs.empty()) throw Error(path, "the manifest lists no flights");
  return m;
}

}  // namespace crossid::fleet
