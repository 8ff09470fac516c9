#include "fleet/results_db.h"

#include <fmt/format.h>
#include <signal.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <ctime>
#include <filesystem>

#include "common/error.h"
#include "fleet/content_hash.h"

namespace crossid::fleet {

namespace {

// The tables (docs/fleet.md). Parameters are keyed by the job's key, not a row number, so that
// merging shards is two INSERT OR IGNOREs.
constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS jobs(
  job_key TEXT PRIMARY KEY, vehicle TEXT NOT NULL, flight_date TEXT NOT NULL, log TEXT NOT NULL,
  log_hash TEXT NOT NULL, job TEXT NOT NULL, options_hash TEXT NOT NULL, base TEXT NOT NULL,
  base_hash TEXT NOT NULL, version TEXT NOT NULL, manifest_line INTEGER NOT NULL,
  status TEXT NOT NULL CHECK(status IN ('ok', 'refused', 'failed')), exit_code INTEGER NOT NULL,
  error TEXT NOT NULL, model TEXT NOT NULL, section TEXT NOT NULL, fit REAL, attainable_fit REAL,
  usable INTEGER NOT NULL, reasons TEXT NOT NULL, decided_by TEXT NOT NULL, result TEXT NOT NULL,
  started_utc TEXT NOT NULL, worker TEXT NOT NULL, seconds REAL NOT NULL, cpu_seconds REAL NOT NULL);
CREATE INDEX IF NOT EXISTS jobs_vehicle ON jobs(vehicle, flight_date);
CREATE TABLE IF NOT EXISTS parameters(
  job_key TEXT NOT NULL REFERENCES jobs(job_key) ON DELETE CASCADE, name TEXT NOT NULL,
  value REAL, std REAL, std_corrected REAL, PRIMARY KEY(job_key, name)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS claims(job_key TEXT PRIMARY KEY, host TEXT NOT NULL, pid INTEGER NOT NULL,
  since REAL NOT NULL);
CREATE TABLE IF NOT EXISTS log_hashes(path TEXT PRIMARY KEY, size INTEGER NOT NULL, mtime_ns INTEGER NOT NULL,
  hash TEXT NOT NULL) WITHOUT ROWID;
)sql";

class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql, const std::string& path) : db_(db), path_(path) {
    if (sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) != SQLITE_OK) {
      if (sqlite3_errcode(db) == SQLITE_NOTADB)
        throw Error(path, "not an SQLite database (a crossid results database expected)");
      throw Error(path, fmt::format("SQLite: {}", sqlite3_errmsg(db)));
    }
  }
  ~Stmt() { sqlite3_finalize(s_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt& Text(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& Int(int i, std::int64_t v) {
    sqlite3_bind_int64(s_, i, v);
    return *this;
  }
  Stmt& Real(int i, double v) {  // NaN as NULL (SQLite has no NaN)
    if (std::isfinite(v))
      sqlite3_bind_double(s_, i, v);
    else
      sqlite3_bind_null(s_, i);
    return *this;
  }
  /// true while a row is there.
  bool Step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw Error(path_, fmt::format("SQLite: {}", sqlite3_errmsg(db_)));
  }
  void Reset() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  std::string ColText(int i) const {
    const auto* p = sqlite3_column_text(s_, i);
    return p ? std::string(reinterpret_cast<const char*>(p),
                           static_cast<std::size_t>(sqlite3_column_bytes(s_, i)))
             : std::string();
  }
  std::int64_t ColInt(int i) const { return sqlite3_column_int64(s_, i); }
  double ColReal(int i) const {
    return sqlite3_column_type(s_, i) == SQLITE_NULL ? std::numeric_limits<double>::quiet_NaN()
                                                     : sqlite3_column_double(s_, i);
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
  const std::string& path_;
};

// Runs SQL that returns no rows; an error names the database (a file that is not one, said so).
void Run(sqlite3* db, const std::string& path, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string m = err ? err : sqlite3_errmsg(db);
    sqlite3_free(err);
    if (sqlite3_errcode(db) == SQLITE_NOTADB)
      throw Error(path, "not an SQLite database (a crossid results database expected)");
    throw Error(path, fmt::format("SQLite: {}", m));
  }
}

double Now() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// A transaction that rolls back unless committed (an exception on the way leaves nothing half done).
class Transaction {
 public:
  Transaction(sqlite3* db, const std::string& path) : db_(db), path_(path) {
    Run(db_, path_, "BEGIN IMMEDIATE");
  }
  ~Transaction() {
    if (open_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  void Commit() {
    Run(db_, path_, "COMMIT");
    open_ = false;
  }

 private:
  sqlite3* db_;
  const std::string& path_;
  bool open_ = true;
};

}  // namespace

std::string JobKey(const std::string& vehicle, const std::string& log_hash, const std::string& job,
                   const std::string& base_hash, const std::string& version, const std::string& upstream) {
  std::string s = vehicle;
  for (const std::string* p : {&log_hash, &job, &base_hash, &version, &upstream}) {
    s += '\0';
    s += *p;
  }
  return Sha256Hex(s);
}

namespace {
// `path` as an SQLite file: URI (RFC 3986: every byte but the unreserved ones and '/' percent-encoded).
std::string FileUri(const std::string& path, const char* query) {
  std::string out = "file:";
  for (const unsigned char c : path) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '.' || c == '_' || c == '~')
      out += static_cast<char>(c);
    else
      out += fmt::format("%{:02X}", c);
  }
  return out + "?" + query;
}
}  // namespace

ResultsDb::ResultsDb(const std::string& path, Access access) : path_(path) {
  int flags =
      (access == Access::kReadWrite ? SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE : SQLITE_OPEN_READONLY) |
      SQLITE_OPEN_NOMUTEX;
  // A read (trend, a merge's inputs) leaves nothing beside the database: a WAL database opened
  // read-only gets -wal and -shm files made beside it. With no writer's -wal there (no batch running
  // on it), it is opened immutable, which reads the main file only and makes none.
  std::string name = path;
  if (access == Access::kReadOnly && !std::filesystem::exists(path + "-wal")) {
    name = FileUri(path, "immutable=1");
    flags |= SQLITE_OPEN_URI;
  }
  if (sqlite3_open_v2(name.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string m = db_ ? sqlite3_errmsg(db_) : "cannot open";
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(path, fmt::format("cannot open the results database: {}", m));
  }
  // Concurrent workers wait for each other's transactions instead of failing.
  sqlite3_busy_timeout(db_, 120'000);
  // Two workers opening a new database at once: the first sets the WAL journal and writes the schema;
  // SQLite answers the other "busy" at once where its lock would deadlock (no busy handler there), so
  // the set-up is tried again until the first is done.
  for (int attempt = 0;; ++attempt) {
    try {
      if (access == Access::kReadOnly)
        CheckSchema(false);
      else
        Initialise();
      return;
    } catch (const Error&) {
      const int code = sqlite3_errcode(db_) & 0xff;
      if ((code == SQLITE_BUSY || code == SQLITE_LOCKED) && attempt < 1200) {
        ::usleep(50'000);
        continue;
      }
      sqlite3_close(db_);
      db_ = nullptr;
      throw;
    } catch (...) {
      sqlite3_close(db_);
      db_ = nullptr;
      throw;
    }
  }
}

void ResultsDb::CheckSchema(bool may_be_empty) const {
  Stmt s(db_, "SELECT count(*) FROM sqlite_master", path_);
  if (may_be_empty && s.Step() && s.ColInt(0) == 0) return;
  Stmt m(db_, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'meta'", path_);
  if (!(m.Step() && m.ColInt(0) == 1) || Meta("schema") != kResultsSchema)
    throw Error(path_, fmt::format("not a crossid results database ({} expected)", kResultsSchema));
}

void ResultsDb::Initialise() {
  // Whether it is a crossid database (or a new, empty file) before anything is written into it.
  CheckSchema(true);
  Exec("PRAGMA journal_mode = WAL");
  // A committed job survives the process being killed at any instant (WAL); NORMAL leaves out the
  // fsync of each commit, which only a power cut between checkpoints would need.
  Exec("PRAGMA synchronous = NORMAL");
  Exec("PRAGMA foreign_keys = ON");
  Transaction t(db_, path_);
  Exec(kSchema);
  Stmt s(db_, "INSERT OR IGNORE INTO meta(key, value) VALUES ('schema', ?1)", path_);
  s.Text(1, kResultsSchema).Step();
  t.Commit();
}

ResultsDb::~ResultsDb() { sqlite3_close(db_); }

void ResultsDb::Exec(const char* sql) const { Run(db_, path_, sql); }

std::string ResultsDb::Meta(const std::string& key) const {
  Stmt s(db_, "SELECT value FROM meta WHERE key = ?1", path_);
  s.Text(1, key);
  return s.Step() ? s.ColText(0) : std::string();
}

std::unordered_map<std::string, std::string> ResultsDb::Statuses() const {
  std::unordered_map<std::string, std::string> out;
  Stmt s(db_, "SELECT job_key, status FROM jobs", path_);
  while (s.Step()) out.emplace(s.ColText(0), s.ColText(1));
  return out;
}

bool ResultsDb::Claim(const std::string& key, const std::string& host, long pid, double stale_s) {
  Transaction t(db_, path_);
  {
    Stmt done(db_, "SELECT 1 FROM jobs WHERE job_key = ?1", path_);
    if (done.Text(1, key).Step()) return false;
  }
  {
    Stmt c(db_, "SELECT host, pid, since FROM claims WHERE job_key = ?1", path_);
    if (c.Text(1, key).Step()) {
      const std::string h = c.ColText(0);
      const long p = static_cast<long>(c.ColInt(1));
      const double since = c.ColReal(2);
      bool live;
      if (h == host)
        live = p != pid && (::kill(static_cast<pid_t>(p), 0) == 0 || errno == EPERM);
      else
        live = Now() - since < stale_s;
      if (live) return false;
    }
  }
  Stmt put(db_, "INSERT OR REPLACE INTO claims(job_key, host, pid, since) VALUES (?1, ?2, ?3, ?4)", path_);
  put.Text(1, key).Text(2, host).Int(3, pid).Real(4, Now()).Step();
  t.Commit();
  return true;
}

void ResultsDb::Unclaim(const std::string& key) {
  Stmt s(db_, "DELETE FROM claims WHERE job_key = ?1", path_);
  s.Text(1, key).Step();
}

bool ResultsDb::Store(const JobRecord& r) {
  Transaction t(db_, path_);
  Stmt ins(
      db_,
      "INSERT OR IGNORE INTO jobs(job_key, vehicle, flight_date, log, log_hash, job, options_hash, base, "
      "base_hash, version, manifest_line, status, exit_code, error, model, section, fit, attainable_fit, "
      "usable, reasons, decided_by, result, started_utc, worker, seconds, cpu_seconds) VALUES (?1, ?2, ?3, "
      "?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24, "
      "?25, ?26)",
      path_);
  ins.Text(1, r.key).Text(2, r.vehicle).Text(3, r.date).Text(4, r.log).Text(5, r.log_hash).Text(6, r.job);
  ins.Text(7, r.options_hash)
      .Text(8, r.base)
      .Text(9, r.base_hash)
      .Text(10, r.version)
      .Int(11, r.manifest_line);
  ins.Text(12, r.status).Int(13, r.exit_code).Text(14, r.error).Text(15, r.model).Text(16, r.section);
  ins.Real(17, r.fit).Real(18, r.attainable_fit).Int(19, r.usable ? 1 : 0).Text(20, r.reasons_json);
  ins.Text(21, r.decided_by_json).Text(22, r.result_json).Text(23, r.started_utc).Text(24, r.worker);
  ins.Real(25, r.seconds).Real(26, r.cpu_seconds);
  ins.Step();
  const bool added = sqlite3_changes(db_) == 1;
  if (added) {
    Stmt p(db_,
           "INSERT INTO parameters(job_key, name, value, std, std_corrected) VALUES (?1, ?2, ?3, ?4, ?5)",
           path_);
    for (const auto& q : r.parameters) {
      p.Text(1, r.key).Text(2, q.name).Real(3, q.value).Real(4, q.std).Real(5, q.std_corrected).Step();
      p.Reset();
    }
  }
  Stmt un(db_, "DELETE FROM claims WHERE job_key = ?1", path_);
  un.Text(1, r.key).Step();
  t.Commit();
  return added;
}

std::size_t ResultsDb::Forget(const std::vector<std::string>& keys, const std::string& status) {
  Transaction t(db_, path_);
  Stmt s(db_, "DELETE FROM jobs WHERE job_key = ?1 AND status = ?2", path_);
  std::size_t n = 0;
  for (const auto& k : keys) {
    s.Text(1, k).Text(2, status).Step();
    n += static_cast<std::size_t>(sqlite3_changes(db_));
    s.Reset();
  }
  t.Commit();
  return n;
}

std::unordered_map<std::string, CachedHash> ResultsDb::CachedHashes() const {
  std::unordered_map<std::string, CachedHash> out;
  Stmt s(db_, "SELECT path, size, mtime_ns, hash FROM log_hashes", path_);
  while (s.Step()) out.emplace(s.ColText(0), CachedHash{s.ColInt(1), s.ColInt(2), s.ColText(3)});
  return out;
}

void ResultsDb::CacheHashes(const std::vector<std::pair<std::string, CachedHash>>& files) {
  if (files.empty()) return;
  Transaction t(db_, path_);
  Stmt s(db_, "INSERT OR REPLACE INTO log_hashes(path, size, mtime_ns, hash) VALUES (?1, ?2, ?3, ?4)", path_);
  for (const auto& [path, h] : files) {
    s.Text(1, path).Int(2, h.size).Int(3, h.mtime_ns).Text(4, h.hash).Step();
    s.Reset();
  }
  t.Commit();
}

std::vector<JobRecord> ResultsDb::Jobs(bool with_json) const {
  std::vector<JobRecord> out;
  std::unordered_map<std::string, std::size_t> at;
  {
    Stmt s(
        db_,
        "SELECT job_key, vehicle, flight_date, log, log_hash, job, options_hash, base, base_hash, version, "
        "manifest_line, status, exit_code, error, model, section, fit, attainable_fit, usable, reasons, "
        "decided_by, started_utc, worker, seconds, cpu_seconds, CASE WHEN ?1 THEN result ELSE '' END "
        "FROM jobs ORDER BY rowid",
        path_);
    s.Int(1, with_json ? 1 : 0);
    while (s.Step()) {
      JobRecord r;
      int c = 0;
      r.key = s.ColText(c++);
      r.vehicle = s.ColText(c++);
      r.date = s.ColText(c++);
      r.log = s.ColText(c++);
      r.log_hash = s.ColText(c++);
      r.job = s.ColText(c++);
      r.options_hash = s.ColText(c++);
      r.base = s.ColText(c++);
      r.base_hash = s.ColText(c++);
      r.version = s.ColText(c++);
      r.manifest_line = s.ColInt(c++);
      r.status = s.ColText(c++);
      r.exit_code = static_cast<int>(s.ColInt(c++));
      r.error = s.ColText(c++);
      r.model = s.ColText(c++);
      r.section = s.ColText(c++);
      r.fit = s.ColReal(c++);
      r.attainable_fit = s.ColReal(c++);
      r.usable = s.ColInt(c++) != 0;
      r.reasons_json = s.ColText(c++);
      r.decided_by_json = s.ColText(c++);
      r.started_utc = s.ColText(c++);
      r.worker = s.ColText(c++);
      r.seconds = s.ColReal(c++);
      r.cpu_seconds = s.ColReal(c++);
      r.result_json = s.ColText(c++);
      at.emplace(r.key, out.size());
      out.push_back(std::move(r));
    }
  }
  Stmt p(db_, "SELECT job_key, name, value, std, std_corrected FROM parameters ORDER BY job_key, name",
         path_);
  while (p.Step()) {
    const auto it = at.find(p.ColText(0));
    if (it == at.end()) continue;
    out[it->second].parameters.push_back({p.ColText(1), p.ColReal(2), p.ColReal(3), p.ColReal(4)});
  }
  return out;
}

void ResultsDb::Checkpoint() { Exec("PRAGMA wal_checkpoint(TRUNCATE)"); }

MergeCounts ResultsDb::MergeFrom(const std::string& other) {
  { ResultsDb check(other, Access::kReadOnly); }  // a crossid results database, or a one-line error naming it
  MergeCounts n;
  {
    Stmt a(db_, "ATTACH DATABASE ?1 AS src", path_);
    a.Text(1, other).Step();
  }
  try {
    Transaction t(db_, path_);
    {
      Stmt c(
          db_,
          "SELECT count(*), sum(j.status != s.status OR coalesce(j.fit, -1e300) != coalesce(s.fit, -1e300)) "
          "FROM src.jobs s JOIN main.jobs j ON j.job_key = s.job_key",
          path_);
      c.Step();
      n.present = static_cast<std::size_t>(c.ColInt(0));
      n.differing = static_cast<std::size_t>(c.ColInt(1));
    }
    Exec("INSERT OR IGNORE INTO main.jobs SELECT * FROM src.jobs ORDER BY rowid");
    n.added = static_cast<std::size_t>(sqlite3_changes(db_));
    Exec("INSERT OR IGNORE INTO main.parameters SELECT * FROM src.parameters");
    Exec("INSERT OR IGNORE INTO main.log_hashes SELECT * FROM src.log_hashes");
    t.Commit();
  } catch (...) {
    sqlite3_exec(db_, "DETACH DATABASE src", nullptr, nullptr, nullptr);
    throw;
  }
  Exec("DETACH DATABASE src");
  return n;
}

}  // namespace crossid::fleet
