#include "batch_worker.h"

#include <fmt/format.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "common/error.h"

namespace crossid::cli {

namespace {

// An anonymous temporary file for a child's stdout or stderr (no pipe to drain while it runs).
struct TempOutput {
  std::FILE* f = std::tmpfile();
  ~TempOutput() {
    if (f) std::fclose(f);
  }
  std::string Read() const {
    std::string out;
    if (!f) return out;
    std::fflush(f);
    std::rewind(f);
    char buf[65536];
    std::size_t got;
    while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, got);
    return out;
  }
};

std::string LastLine(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  const std::size_t p = text.rfind('\n');
  return p == std::string::npos ? text : text.substr(p + 1);
}

double Number(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

std::string CheckBatchJob(const std::string& model, const std::vector<std::string>& options) {
  const Command* cmd = FindModel("identify", model);
  if (!cmd) {
    std::string names;
    for (const auto& s : FindCommand("identify")->subcommands)
      names += fmt::format("{}{}", names.empty() ? "" : ", ", s.name);
    return fmt::format("crossid identify has no model \"{}\" (the models: {})", model, names);
  }
  for (const std::string& o : options) {
    for (const char* own : {"-p", "--params", "--json", "--dry-run", "--help", "-h"}) {
      if (o == own || o.rfind(std::string(own) + "=", 0) == 0)
        return fmt::format("{} is the batch's own (it gives -p BASE --dry-run --json to every job)", o);
    }
  }
  Args args = options;
  args.insert(args.end(), {"LOG", "-p", "BASE", "--dry-run", "--json"});
  try {
    po::variables_map vm;
    ParseCommandLine(*cmd, args, &vm);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

void RunBatchJob(const fleet::ManifestJob& job, const std::string& folder, const std::string& vehicle_file,
                 bool dry, double timeout_s, fleet::JobRecord* r) {
  Args args = job.options;
  args.insert(args.end(), {job.log_text, "-p", vehicle_file, "--json"});
  if (dry) args.push_back("--dry-run");
  const std::string name = "identify " + job.model;
  TempOutput out, err;
  if (!out.f || !err.f) throw Error("batch: no temporary file for a job's output");
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid < 0) throw Error(fmt::format("batch: cannot start a job: {}", std::strerror(errno)));
  if (pid == 0) {
    // The child: the job, its stdout and stderr into the files, dead with its parent.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    ::dup2(::fileno(out.f), 1);
    ::dup2(::fileno(err.f), 2);
    if (!folder.empty() && ::chdir(folder.c_str()) != 0) {
      std::fprintf(stderr, "crossid batch: %s: %s\n", folder.c_str(), std::strerror(errno));
      ::_exit(1);
    }
    if (timeout_s > 0) ::alarm(static_cast<unsigned>(std::max(1.0, std::ceil(timeout_s))));
    const Command* cmd = FindModel("identify", job.model);
    const int rc = cmd ? RunCommand(*cmd, name, args) : 2;
    std::cout.flush();
    std::cerr.flush();
    std::fflush(nullptr);
    ::_exit(rc);
  }
  int status = 0;
  rusage ru{};
  while (::wait4(pid, &status, 0, &ru) < 0) {
    if (errno != EINTR) throw Error(fmt::format("batch: lost a job: {}", std::strerror(errno)));
  }
  r->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r->cpu_seconds = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                   1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  const std::string stdout_text = out.Read(), stderr_text = err.Read();
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    r->status = "failed";
    r->exit_code = 128 + sig;
    r->error = sig == SIGALRM
                   ? fmt::format("crossid {}: timed out after {:g} s (--job-timeout)", name, timeout_s)
                   : fmt::format("crossid {}: killed by signal {} ({})", name, sig, strsignal(sig));
    return;
  }
  r->exit_code = WEXITSTATUS(status);
  nlohmann::json j;
  bool parsed = false;
  if (r->exit_code == 0 || r->exit_code == kNegativeVerdict) {
    try {
      j = nlohmann::json::parse(stdout_text);
      parsed = j.is_object();
    } catch (const nlohmann::json::exception&) {
      parsed = false;
    }
  }
  if (!parsed) {
    r->status = "failed";
    r->error = LastLine(stderr_text);
    if (r->error.empty())
      r->error = fmt::format("crossid {}: exit status {} with no message", name, r->exit_code);
    return;
  }
  // The result names the job's base file, not the flight's temporary copy: a job's row is the same
  // whichever worker ran it, where.
  if (j.contains("vehicle")) j["vehicle"] = job.base_text;
  r->result_json = j.dump();
  r->usable = j.value("usable", false);
  r->status = r->exit_code == 0 && r->usable ? "ok" : "refused";
  if (r->status == "refused") r->error = LastLine(stderr_text);
  r->model = j.value("model", job.model);
  r->section = j.value("section", "");
  r->fit = Number(j, "fit");
  r->attainable_fit = Number(j, "attainable_fit");
  if (j.contains("reasons")) r->reasons_json = j["reasons"].dump();
  if (j.contains("decided_by")) r->decided_by_json = j["decided_by"].dump();
  if (j.contains("parameters") && j["parameters"].is_object()) {
    for (const auto& [pname, p] : j["parameters"].items()) {
      fleet::StoredParameter q;
      q.name = pname;
      q.value = Number(p, "value");
      q.std = Number(p, "std");
      q.std_corrected = p.contains("std_corrected") ? Number(p, "std_corrected") : q.std;
      r->parameters.push_back(q);
    }
  }
}

}  // namespace crossid::cli
