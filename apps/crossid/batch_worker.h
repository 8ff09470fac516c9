// One job of `crossid batch`: `crossid identify MODEL OPTIONS LOG -p COPY --json` run in a
// child process (fork, so a crash or a leak stays in the child), its JSON read into a JobRecord.
#pragma once

#include <string>

#include "fleet/manifest.h"
#include "fleet/results_db.h"

namespace crossid::cli {

/// Whether the identify command has `model` and takes `options` ("" when it does, else why not).
/// The batch gives -p, --dry-run and --json itself: a job may not.
/// (COPY: the flight's working copy of the base vehicle file, docs/fleet.md.)
std::string CheckBatchJob(const std::string& model, const std::vector<std::string>& options);

/// Runs the job, from the manifest's `folder` with the paths as the manifest writes them, on `vehicle_file`
/// (the flight's working copy of the job's base file, which a usable result is merged into, unless `dry`);
/// fills the record's result fields (status, exit code, error, model, section, fit, parameters, the JSON with
/// the base file's name for the copy's, timings). `timeout_s` > 0: a job still running then is killed and
/// failed.
void RunBatchJob(const fleet::ManifestJob& job, const std::string& folder, const std::string& vehicle_file,
                 bool dry, double timeout_s, fleet::JobRecord* r);

}  // namespace crossid::cli
