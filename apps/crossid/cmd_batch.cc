// crossid batch MANIFEST: every job of a fleet's manifest into a results database (docs/fleet.md),
// idempotent (a job stored with the same hashes is not run again), resumable after a kill at any
// instant, safe with concurrent workers; --shard I/N for GNU parallel, --emit-slurm for a Slurm array,
// `crossid batch merge` to join the shards' databases.
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "batch_worker.h"
#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/run_info.h"
#include "fleet/content_hash.h"
#include "fleet/manifest.h"
#include "fleet/results_db.h"

namespace crossid::cli {
namespace {

using fleet::JobRecord;
using fleet::ManifestJob;
using fleet::ResultsDb;

struct Shard {
  std::size_t index = 0, count = 1;
};

Shard ParseShard(const std::string& text) {
  const auto slash = text.find('/');
  std::size_t i = 0, n = 0;
  try {
    if (slash == std::string::npos || text.find_first_not_of("0123456789/") != std::string::npos)
      throw std::invalid_argument("");
    i = std::stoul(text.substr(0, slash));
    n = std::stoul(text.substr(slash + 1));
  } catch (const std::exception&) {
    throw UsageError(fmt::format("--shard takes I/N (0 <= I < N), found \"{}\"", text));
  }
  if (n < 1 || n > 1'000'000 || i >= n)
    throw UsageError(fmt::format("--shard takes I/N with 0 <= I < N <= 1000000, found {}", text));
  return {i, n};
}

// The manifest's name with another ending: "fleet.csv" -> "fleet.sqlite", "fleet-shards".
std::string ManifestSibling(const std::string& manifest, const std::string& ending) {
  return std::filesystem::path(manifest).replace_extension("").string() + ending;
}

std::string DefaultDb(const std::string& manifest) { return ManifestSibling(manifest, ".sqlite"); }

std::string Hostname() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof buf - 1) != 0) return "localhost";
  return buf;
}

// Each distinct file's SHA-256, read again only when its size or modification time changed since the
// database last hashed it (a 10,000-flight manifest resumed costs 10,000 stats, not 10,000 reads).
std::unordered_map<std::string, std::string> HashFiles(ResultsDb& db, const std::vector<std::string>& paths,
                                                       bool progress) {
  const auto cached = db.CachedHashes();
  std::unordered_map<std::string, std::string> out;
  std::vector<std::pair<std::string, fleet::CachedHash>> fresh;
  std::size_t done = 0;
  for (const std::string& p : paths) {
    if (out.count(p)) continue;
    struct stat st {};
    if (::stat(p.c_str(), &st) != 0) throw Error(p, std::strerror(errno));
    fleet::CachedHash now{static_cast<std::int64_t>(st.st_size),
                          static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec,
                          ""};
    const auto it = cached.find(p);
    if (it != cached.end() && it->second.size == now.size && it->second.mtime_ns == now.mtime_ns) {
      out[p] = it->second.hash;
    } else {
      now.hash = out[p] = fleet::Sha256FileHex(p);
      fresh.emplace_back(p, now);
    }
    if (progress && ++done % 500 == 0)
      std::cerr << fmt::format("\rbatch: hashing files {}/{}", done, paths.size());
  }
  if (progress && done >= 500) std::cerr << "\r\033[K";
  db.CacheHashes(fresh);
  return out;
}

int RunMerge(const po::variables_map& vm, const std::vector<std::string>& inputs) {
  if (!vm.count("output")) throw UsageError("give the merged database with -o FILE");
  if (inputs.empty()) throw UsageError("give the databases to merge: crossid batch merge -o FILE DB...");
  const std::string out = vm["output"].as<std::string>();
  for (const auto& in : inputs) {
    std::error_code ec;
    if (std::filesystem::exists(out) && std::filesystem::equivalent(in, out, ec))
      throw UsageError(fmt::format("{} is both an input and -o", in));
  }
  // Built beside its place and renamed into it: a merge that fails leaves the old file as it was.
  const std::string target = ResolveWriteTarget(out);
  const std::string tmp = fmt::format("{}.merging.{}", target, ::getpid());
  std::filesystem::remove(tmp);
  std::size_t added = 0, present = 0, differing = 0;
  try {
    {
      ResultsDb db(tmp);
      if (std::filesystem::exists(target)) db.MergeFrom(target);
      for (const auto& in : inputs) {
        if (!std::filesystem::is_regular_file(in)) throw Error(in, "no such database");
        const auto c = db.MergeFrom(in);
        added += c.added;
        present += c.present;
        differing += c.differing;
      }
      // One file again (the WAL folded in) before it takes the target's place.
      db.Checkpoint();
    }
    std::filesystem::rename(tmp, target);
    for (const char* ext : {"-wal", "-shm"}) std::filesystem::remove(tmp + ext);
  } catch (...) {
    for (const char* ext : {"", "-wal", "-shm"}) std::filesystem::remove(tmp + ext);
    throw;
  }
  if (vm.count("json")) {
    PrintJson({{"output", out},
               {"inputs", inputs},
               {"added", added},
               {"already_present", present},
               {"differing", differing}});
  } else {
    std::cout << fmt::format("{}: {} jobs merged from {} databases ({} already there{})\n", out, added,
                             inputs.size(), present,
                             differing ? fmt::format(", {} of them with another result", differing) : "");
  }
  return 0;
}

int EmitSlurm(const po::variables_map& vm, const std::string& manifest, std::size_t jobs,
              std::size_t flights) {
  const std::size_t shards = vm.count("shards") ? vm["shards"].as<std::size_t>() : 16;
  if (shards < 1 || shards > 100'000) throw UsageError("--shards must be 1..100000");
  if (shards > flights)
    Warn("batch", fmt::format("--shards {} for {} flights: {} of the array's tasks will have nothing to run",
                              shards, flights, shards - flights));
  const std::string dir =
      vm.count("shard-dir") ? vm["shard-dir"].as<std::string>() : ManifestSibling(manifest, "-shards");
  std::error_code ec;
  const std::string exe = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  const std::string abs_manifest = std::filesystem::absolute(manifest).lexically_normal().string();
  const std::string abs_dir = std::filesystem::absolute(dir).lexically_normal().string();
  const std::string db = vm.count("db") ? vm["db"].as<std::string>() : DefaultDb(manifest);
  const std::string abs_db = std::filesystem::absolute(db).lexically_normal().string();
  std::string s = "#!/bin/bash\n";
  s += fmt::format(
      "# Written by crossid batch --emit-slurm for {} ({} jobs): one array task per shard, each into its "
      "own\n"
      "# database; when the array is done, merge them:\n"
      "#   {} batch merge -o {} {}/shard-*.sqlite\n"
      "# Submit with: mkdir -p {} && sbatch THIS_FILE\n",
      abs_manifest, jobs, ShellWord(exe), ShellWord(abs_db), ShellWord(abs_dir), ShellWord(abs_dir));
  s += "#SBATCH --job-name=crossid-batch\n";
  s += fmt::format("#SBATCH --array=0-{}{}\n", shards - 1,
                   vm.count("max-tasks") ? fmt::format("%{}", vm["max-tasks"].as<std::size_t>()) : "");
  s += "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n";
  s += fmt::format("#SBATCH --output={}/slurm-%A_%a.out\n", abs_dir);
  if (vm.count("partition")) s += fmt::format("#SBATCH --partition={}\n", vm["partition"].as<std::string>());
  s += "set -euo pipefail\n";
  s += fmt::format("mkdir -p {}\n", ShellWord(abs_dir));
  s += fmt::format(
      "exec {} batch {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --db "
      "{}/\"shard-${{SLURM_ARRAY_TASK_ID}}.sqlite\"{}\n",
      ShellWord(exe), ShellWord(abs_manifest), shards, ShellWord(abs_dir),
      vm.count("job-timeout") ? fmt::format(" --job-timeout {:g}", vm["job-timeout"].as<double>()) : "");
  if (vm.count("output")) {
    const std::string out = vm["output"].as<std::string>();
    WriteFileAtomically(out, s);
    ::chmod(ResolveWriteTarget(out).c_str(), 0755);
    std::cerr << fmt::format(
        "batch: wrote {} ({} array tasks); then: crossid batch merge -o {} {}/shard-*.sqlite\n", out, shards,
        db, dir);
  } else {
    std::cout << s;
  }
  return 0;
}

int RunBatch(const po::variables_map& vm) {
  if (!vm.count("args")) throw UsageError("give the MANIFEST (or: batch merge -o FILE DB...)");
  const auto args = vm["args"].as<std::vector<std::string>>();
  if (args[0] == "merge") return RunMerge(vm, {args.begin() + 1, args.end()});
  if (args.size() > 1) throw UsageError("give one MANIFEST");
  const std::string manifest_path = args[0];
  const Shard shard = vm.count("shard") ? ParseShard(vm["shard"].as<std::string>()) : Shard{};
  const double timeout = OptionOr(vm, "job-timeout", 0);
  if (timeout < 0 || timeout > 1e6) throw UsageError("--job-timeout must be 0 (none) .. 1e6 s");
  const fleet::Manifest m = fleet::ReadManifest(manifest_path, CheckBatchJob);
  // The manifest's flights (the rows of one vehicle with one date), in order; a shard is every N-th
  // flight, so that a flight's jobs run in one worker, in the manifest's order, on one working copy of
  // the base file: each job reads what the flight's earlier jobs identified (thrust before yaw, as the
  // thesis's campaign runs them).
  std::vector<std::vector<const ManifestJob*>> flights;
  {
    std::unordered_map<std::string, std::size_t> at;
    for (const auto& j : m.jobs) {
      const auto [it, fresh] = at.emplace(j.vehicle + '\n' + j.date, flights.size());
      if (fresh) flights.emplace_back();
      flights[it->second].push_back(&j);
    }
  }
  if (vm.count("emit-slurm")) return EmitSlurm(vm, manifest_path, m.jobs.size(), flights.size());
  if (vm.count("output")) throw UsageError("-o is for batch merge and --emit-slurm; the results go to --db");
  const bool independent = vm.count("independent") > 0;
  std::vector<std::vector<const ManifestJob*>> mine;
  for (std::size_t f = 0; f < flights.size(); ++f)
    if (f % shard.count == shard.index) mine.push_back(flights[f]);
  const std::string db_path = vm.count("db") ? vm["db"].as<std::string>() : DefaultDb(manifest_path);
  ResultsDb db(db_path);
  const bool progress = StderrIsTerminal() && !vm.count("json");
  std::vector<std::string> files;
  std::size_t njobs = 0;
  for (const auto& f : mine)
    for (const auto* j : f) {
      files.push_back(j->log);
      files.push_back(j->base);
      ++njobs;
    }
  const auto hashes = HashFiles(db, files, progress);
  const std::string version = Version();
  // Each flight's records, keyed (a job's key holds its flight's earlier keys: what it read).
  std::vector<std::vector<JobRecord>> records(mine.size());
  std::vector<std::string> keys;
  for (std::size_t f = 0; f < mine.size(); ++f) {
    std::string upstream;
    for (const auto* j : mine[f]) {
      JobRecord r;
      r.vehicle = j->vehicle;
      r.date = j->date;
      r.log = j->log_text;
      r.log_hash = hashes.at(j->log);
      r.job = j->Canonical();
      r.options_hash = fleet::Sha256Hex(r.job);
      r.base = j->base_text;
      r.base_hash = hashes.at(j->base);
      r.version = version;
      r.manifest_line = static_cast<std::int64_t>(j->line);
      r.key = fleet::JobKey(r.vehicle, r.log_hash, r.job, r.base_hash, r.version,
                            independent ? "independent" : upstream);
      if (!independent) upstream += r.key;
      keys.push_back(r.key);
      records[f].push_back(std::move(r));
    }
  }
  std::size_t retried = 0;
  if (vm.count("retry-failed")) retried = db.Forget(keys, "failed");
  const auto stored = db.Statuses();
  std::vector<std::size_t> run;  // flights with a job to run
  std::size_t already = 0, to_run = 0;
  for (std::size_t f = 0; f < mine.size(); ++f) {
    std::size_t missing = 0;
    for (const auto& r : records[f]) missing += stored.count(r.key) ? 0 : 1;
    already += records[f].size() - missing;
    to_run += missing;
    if (missing) run.push_back(f);
  }
  std::size_t ok = 0, refused = 0, failed = 0, by_others = 0, replayed = 0, done_jobs = 0;
  std::vector<std::string> failures;
  const auto t0 = std::chrono::steady_clock::now();
  double cpu = 0;
  if (!vm.count("plan") && !run.empty()) {
    const std::string host = Hostname();
    const long pid = static_cast<long>(::getpid());
    const std::string worker = fmt::format("{}:{}", host, pid);
    // The flights' working copies of their base files, in a folder of this worker's.
    std::string tmpl =
        std::filesystem::absolute(std::filesystem::temp_directory_path() / "crossid-batch-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw Error(tmpl, std::strerror(errno));
    const std::string work = tmpl;
    struct Cleanup {
      std::string dir;
      ~Cleanup() {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
      }
    } cleanup{work};
    const std::size_t max_jobs = vm.count("max-jobs") ? vm["max-jobs"].as<std::size_t>() : 0;
    bool stopped = false;
    for (std::size_t k = 0; k < run.size() && !stopped; ++k) {
      const std::size_t f = run[k];
      std::string flight_key;
      for (const auto& r : records[f]) flight_key += r.key;
      flight_key = fleet::Sha256Hex(flight_key);
      if (!db.Claim(flight_key, host, pid)) {
        for (const auto& r : records[f]) by_others += stored.count(r.key) ? 0 : 1;
        continue;
      }
      const std::string copy = work + "/vehicle.yaml";
      try {
        std::filesystem::copy_file(mine[f].front()->base, copy,
                                   std::filesystem::copy_options::overwrite_existing);
        for (std::size_t i = 0; i < records[f].size(); ++i) {
          JobRecord& r = records[f][i];
          const ManifestJob& j = *mine[f][i];
          if (!independent && j.base != mine[f].front()->base)
            std::filesystem::copy_file(j.base, copy, std::filesystem::copy_options::overwrite_existing);
          if (max_jobs && done_jobs >= max_jobs) {
            stopped = true;  // --max-jobs: the rest of the flight waits for the next run
            break;
          }
          const auto st = stored.find(r.key);
          if (st != stored.end()) {
            // Stored by an earlier run that ended inside this flight: run again only to bring its
            // result into the copy for the jobs after it (nothing is stored twice).
            if (st->second == "ok" && !independent && i + 1 < records[f].size()) {
              JobRecord again = r;
              RunBatchJob(j, m.folder, copy, false, timeout, &again);
              ++replayed;
            }
            continue;
          }
          r.started_utc = UtcNow();
          r.worker = worker;
          RunBatchJob(j, m.folder, independent ? j.base : copy, independent, timeout, &r);
          cpu += r.cpu_seconds;
          ++done_jobs;
          if (!db.Store(r)) {
            ++by_others;
          } else if (r.status == "ok") {
            ++ok;
          } else if (r.status == "refused") {
            ++refused;
          } else {
            ++failed;
            if (failures.size() < 5)
              failures.push_back(fmt::format("{}:{}: {}", manifest_path, j.line, r.error));
          }
          if (progress) {
            const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::cerr << fmt::format("\rbatch: {}/{} jobs run ({} failed), {:.1f} jobs/s\033[K", done_jobs,
                                     to_run, failed, static_cast<double>(done_jobs) / std::max(el, 1e-9));
          }
        }
      } catch (...) {
        db.Unclaim(flight_key);
        throw;
      }
      db.Unclaim(flight_key);
    }
    if (progress) std::cerr << "\r\033[K";
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (vm.count("json")) {
    PrintJson({{"manifest", manifest_path},
               {"db", db_path},
               {"shard", fmt::format("{}/{}", shard.index, shard.count)},
               {"jobs", njobs},
               {"flights", mine.size()},
               {"already_stored", already},
               {"to_run", to_run},
               {"replayed", replayed},
               {"planned_only", vm.count("plan") > 0},
               {"ok", ok},
               {"refused", refused},
               {"failed", failed},
               {"retried", retried},
               {"done_by_other_workers", by_others},
               {"seconds", elapsed},
               {"cpu_seconds", cpu},
               {"failures", failures}});
    return 0;
  }
  if (vm.count("plan")) {
    std::cout << fmt::format("{}: {} jobs of {} flights{}: {} stored in {}, {} to run\n", manifest_path,
                             njobs, mine.size(),
                             shard.count > 1 ? fmt::format(" in shard {}/{}", shard.index, shard.count) : "",
                             already, db_path, to_run);
    return 0;
  }
  const std::size_t ran = ok + refused + failed;
  std::cout << fmt::format(
      "{}: {} jobs{}: {} run ({} ok, {} refused by their verdict, {} failed), {} already stored{}\n",
      manifest_path, njobs, shard.count > 1 ? fmt::format(" in shard {}/{}", shard.index, shard.count) : "",
      ran, ok, refused, failed, already,
      by_others ? fmt::format(", {} taken by other workers", by_others) : "");
  if (ran > 0)
    std::cout << fmt::format("{:.1f} s, {:.1f} jobs/s ({:.3f} s of CPU a job); results in {}\n", elapsed,
                             static_cast<double>(ran) / std::max(elapsed, 1e-9),
                             cpu / static_cast<double>(ran), db_path);
  else
    std::cout << fmt::format("results in {}\n", db_path);
  for (const auto& f : failures) std::cout << "failed: " << f << "\n";
  if (failed > failures.size())
    std::cout << fmt::format("... and {} more failed (crossid trend {} --failed)\n", failed - failures.size(),
                             db_path);
  return 0;
}

}  // namespace

Command BatchCommand() {
  Command c;
  c.name = "batch";
  c.summary = "run every identification of a fleet's manifest into a results database";
  c.usage =
      "crossid batch MANIFEST [--db FILE] [--shard I/N] [--retry-failed] [--plan] [--json]\n"
      "       crossid batch MANIFEST --emit-slurm [--shards N] [--shard-dir DIR] [-o SCRIPT]\n"
      "       crossid batch merge -o FILE DB...";
  c.description =
      "MANIFEST is a CSV (header vehicle,date,log,jobs,base) or YAML file (docs/fleet.md); each job is the "
      "words\n"
      "after `crossid identify` (thrust; yaw; gyro --mode hover --axis roll), several in a row separated by "
      "';'.\n"
      "A flight's jobs (its vehicle's rows with one date) run in order as `crossid identify JOB LOG -p COPY "
      "--json`\n"
      "on one working copy of the base file, so each reads the earlier ones' results (thrust, then yaw); "
      "each\n"
      "is stored in one SQLite transaction, keyed by the log's and the base file's SHA-256, the job, the\n"
      "flight's earlier jobs and the crossid version: a job\n"
      "already stored is not run again, a run killed at any instant is resumed by running it again, and\n"
      "workers may share one database. A failed job is stored with its one-line error and not retried\n"
      "unless --retry-failed. --shard I/N takes every N-th flight from the I-th (GNU parallel: parallel\n"
      "crossid batch M --shard {}/4 ::: 0 1 2 3); --emit-slurm writes an sbatch --array script, one\n"
      "task per shard into its own database, which `crossid batch merge` joins. `crossid trend DB` reads it.";
  c.examples = {"crossid batch fleet.csv --db fleet.sqlite",
                "crossid batch fleet.csv --db fleet.sqlite --shard 1/4 --job-timeout 600",
                "crossid batch fleet.csv --emit-slurm --shards 64 -o fleet.sbatch",
                "crossid batch merge -o fleet.sqlite fleet-shards/shard-*.sqlite"};
  c.options = [] {
    po::options_description d("options");
    d.add_options()("db", po::value<std::string>(), "the results database (default: MANIFEST with .sqlite)")(
        "shard", po::value<std::string>(), "I/N: run only every N-th flight, from the I-th (0-based)")(
        "retry-failed", "run again the jobs stored as failed")(
        "independent",
        "run each job on its base file alone (default: a flight's jobs in order, each reading "
        "the earlier ones' results)")("plan",
                                      "say how many jobs are stored and how many would run; run none")(
        "max-jobs", po::value<std::size_t>(), "stop after running this many jobs (the next run goes on)")(
        "job-timeout", po::value<double>(), "s: a job still running then is killed and stored as failed")(
        "emit-slurm", "write a Slurm array script (one task per shard) instead of running")(
        "shards", po::value<std::size_t>(), "--emit-slurm: the array's tasks (default 16)")(
        "shard-dir", po::value<std::string>(),
        "--emit-slurm: the shards' databases and logs (default: MANIFEST-shards)")(
        "max-tasks", po::value<std::size_t>(), "--emit-slurm: at most this many tasks at once (%N)")(
        "partition", po::value<std::string>(), "--emit-slurm: the Slurm partition")(
        "output,o", po::value<std::string>(), "merge: the merged database; --emit-slurm: the script")(
        "json", "print the summary as one JSON object");
    return d;
  };
  c.run = RunBatch;
  c.positional = "args";
  c.max_positional = -1;
  return c;
}

}  // namespace crossid::cli
