// What the identify commands share of a fit: the job (model, structure, section), the advice for a
// refused fit, the vehicle file's update, the text and JSON of a result. cmd_identify.cc runs the
// open-loop fits, cmd_identify_closed_loop.cc the closed-loop ones (docs/closed-loop.md).
#pragma once

#include <yaml-cpp/yaml.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {

struct FitJob {
  ModelSpec spec;  ///< a process model's: its structure as given ("P2D") in `equation`
  ModelStructure structure;
  std::string section;  // "gyro.hover.roll", or "rotor" (which also holds ground results: merged)
};

/// What to do about a fit that is not usable, by the options this job's command has.
std::string WhatToDo(const FitJob& job, const FitProblem& p);
/// An experiment's irregular stretches (preprocess/regimes.h), for --json.
nlohmann::json IrregularJson(const Experiment& e);
/// For a refused time-domain fit whose input reacts to the output: the advice for closed-loop data.
std::string ClosedLoopAdvice(const FitJob& job, const FitResult& r);
/// The problems' messages, for --json's "reasons".
std::vector<std::string> Reasons(const std::vector<FitProblem>& problems);
/// The text output's last line: where the fit went, or why it did not.
std::string WrittenLine(bool usable, bool dry, const std::string& vpath, const std::string& section);
/// The vehicle-file update of a fit, from the typed writers of lib/vehicle.
YAML::Node VehicleUpdate(const FitJob& job, const FitResult& r, const FitRecord& rec);
std::string Join(const std::vector<std::string>& v, const char* sep);
/// The fit as one JSON object (docs/identification.md).
nlohmann::json FitJson(const FitJob& job, const FitResult& r, const std::vector<Experiment>& ex,
                       const std::string& vpath, bool dry);
/// The fit as text: the parameters with their uncertainties, the fit, where it was written.
/// Sets `key` of the section `section` ("process.NAME") inside a vehicle-file update.
void SetSectionKey(YAML::Node& update, const std::string& section, const std::string& key,
                   const YAML::Node& value);

/// `written_line`: end with WrittenLine (a caller with more to say prints it itself).
void PrintFitText(const FitJob& job, const FitResult& r, const std::vector<Experiment>& ex,
                  const std::string& vpath, bool dry, bool written_line = true);

/// identify process ... --closed-loop (cmd_identify_closed_loop.cc): the plant through the log's own
/// controller, fitted, printed and written as the open-loop fit is.
int RunClosedLoopFit(const po::variables_map& vm, const FitJob& job, const std::vector<std::string>& logs,
                     const ExperimentOptions& eo, const FitOptions& fo, const std::string& vpath);

}  // namespace crossid::cli
