// What crossid tune prints of a design, shared by the autopilot's loops (cmd_tune.cc) and a
// firmware's rate loop (cmd_tune_firmware.cc).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli.h"
#include "tune/design.h"

namespace crossid::cli {

nlohmann::json GainsJson(const std::vector<std::string>& names, const std::vector<double>& g);
nlohmann::json FiguresJson(const LoopFigures& f);
nlohmann::json WorstJson(const WorstFigures& w);
/// What both kinds of loop print of a design: loop, met, binding, reasons, the gains and the figures
/// before and after, the worst over the corners after, the Monte Carlo draws.
nlohmann::json OutcomeJson(const TuneOutcome& o);
/// `v` formatted by `spec`, "-" when it is not finite.
std::string Fig(double v, const char* spec);
std::string FiguresLine(const LoopFigures& f);
std::string GainsText(const std::vector<std::string>& names, const std::vector<double>& g);

/// --loop rate (a firmware's rate PID) and --export.
int RunTuneFirmware(const po::variables_map& vm, const TuneTargets& targets);
int RunTuneExport(const po::variables_map& vm);

}  // namespace crossid::cli
