// The fleet's results database (SQLite, one file, WAL): every identification a batch ran, keyed by
// the content of what it ran on (docs/fleet.md). One transaction stores one job, so a batch killed at
// any instant leaves whole jobs only, and a job is in the database once: its key is the table's
// primary key, whatever number of workers race to store it.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

struct sqlite3;

namespace crossid::fleet {

inline constexpr const char* kResultsSchema = "crossid-results/1";

struct StoredParameter {
  std::string name;
  double value = std::numeric_limits<double>::quiet_NaN();
  double std = std::numeric_limits<double>::quiet_NaN();
  double std_corrected = std::numeric_limits<double>::quiet_NaN();
};

/// One job's row. `status`: "ok" (identified and usable), "refused" (identified, and its verdict is
/// that the model is not usable: the reasons say why), "failed" (the identification did not run to a
/// verdict: `error` is its one-line message).
struct JobRecord {
  std::string key;  ///< SHA-256 of vehicle, log hash, job, base hash and version (JobKey)
  std::string vehicle, date, log, log_hash, job, options_hash, base, base_hash, version;
  std::int64_t manifest_line = 0;
  std::string status;
  int exit_code = 0;
  std::string error;
  std::string model, section;
  double fit = std::numeric_limits<double>::quiet_NaN();
  double attainable_fit = std::numeric_limits<double>::quiet_NaN();
  bool usable = false;
  std::string reasons_json = "[]";     ///< why it is not usable (a JSON array of strings)
  std::string decided_by_json = "[]";  ///< the tests that decided the verdict
  std::string result_json;             ///< identify --json's whole object
  std::vector<StoredParameter> parameters;
  std::string started_utc, worker;
  double seconds = 0, cpu_seconds = 0;
};

/// The key of a job: what it ran (the job's canonical words), on what (the log's and the base vehicle
/// file's contents, and `upstream`: the keys of the flight's earlier jobs, whose results it read), for
/// whom (the vehicle) and with which crossid (the version).
std::string JobKey(const std::string& vehicle, const std::string& log_hash, const std::string& job,
                   const std::string& base_hash, const std::string& version,
                   const std::string& upstream = "");

struct MergeCounts {
  std::size_t added = 0, present = 0, differing = 0;  ///< differing: same key, another status or fit
};

/// A file's hash as the database last took it, with the size and modification time it had then.
struct CachedHash {
  std::int64_t size = 0, mtime_ns = 0;
  std::string hash;
};

class ResultsDb {
 public:
  /// kReadWrite creates the database and its tables when missing (a batch, a merge's output);
  /// kReadOnly reads one that is there, writing nothing into it (trend, a merge's inputs).
  enum class Access { kReadWrite, kReadOnly };
  /// Opens the database; throws crossid::Error naming the file when it is not SQLite or not a crossid
  /// results database.
  explicit ResultsDb(const std::string& path, Access access = Access::kReadWrite);
  ~ResultsDb();
  ResultsDb(const ResultsDb&) = delete;
  ResultsDb& operator=(const ResultsDb&) = delete;

  const std::string& path() const { return path_; }

  /// Every stored job's key and status, read at once (a plan of N jobs costs one query, not N).
  std::unordered_map<std::string, std::string> Statuses() const;

  /// Takes the job for this worker unless it is stored or another live worker has it (a claim of a
  /// process that is gone, on this host, or older than `stale_s` elsewhere, is taken over).
  bool Claim(const std::string& key, const std::string& host, long pid, double stale_s = 6 * 3600.0);
  void Unclaim(const std::string& key);

  /// Stores a job and its parameters in one transaction and drops its claim; false when the key was
  /// already stored (by another worker).
  bool Store(const JobRecord& r);
  /// Deletes stored jobs of a status ("failed" for --retry-failed) among `keys`; how many went.
  std::size_t Forget(const std::vector<std::string>& keys, const std::string& status);

  /// The log hash cache, by path: a file already hashed with this size and modification time is not
  /// read again.
  std::unordered_map<std::string, CachedHash> CachedHashes() const;
  void CacheHashes(const std::vector<std::pair<std::string, CachedHash>>& files);

  /// Every stored job (with its parameters), in the order they were stored; `with_json`: also the
  /// whole result.
  std::vector<JobRecord> Jobs(bool with_json = false) const;

  /// Copies the jobs of another results database that this one lacks (merging shards).
  MergeCounts MergeFrom(const std::string& other);

  std::string Meta(const std::string& key) const;
  /// Folds the WAL into the database file (before it is renamed or copied).
  void Checkpoint();

 private:
  void Exec(const char* sql) const;
  /// Checks that the file is a crossid results database (or, when `may_be_empty`, a new empty one).
  void CheckSchema(bool may_be_empty) const;
  void Initialise();
  std::string path_;
  sqlite3* db_ = nullptr;
};

}  // namespace crossid::fleet
