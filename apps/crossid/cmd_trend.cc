// crossid trend DB: each vehicle's identified parameters over its flights, from a `crossid batch`
// results database, with EWMA and CUSUM control charts and an alarm naming the flight where a drift
// became significant (lib/fleet/trend.h, docs/fleet.md).
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/suggest.h"
#include "fleet/results_db.h"
#include "fleet/trend.h"
#include "report/page.h"

namespace crossid::cli {
namespace {

using fleet::TrendPoint;
using fleet::TrendSeries;

// "rotor.K_f" is asked for as rotor.K_f, K_f or rotor.
bool ParameterMatches(const std::string& full, const std::string& want) {
  if (want.empty() || full == want) return true;
  const auto dot = full.rfind('.');
  if (dot != std::string::npos && full.substr(dot + 1) == want) return true;
  return full.rfind(want + ".", 0) == 0;
}

nlohmann::json PointJson(const TrendSeries& s, std::size_t i) {
  const TrendPoint& p = s.points[i];
  return {{"point", i + 1},
          {"date", p.date},
          {"log", p.log},
          {"value", p.value},
          {"std", JsonNumber(p.std)},
          {"ewma", s.ewma[i]},
          {"ewma_limit", s.ewma_limit[i]},
          {"cusum_up", s.cusum_up[i]},
          {"cusum_down", s.cusum_down[i]}};
}

// sigma in percent of the level; "-" for a level at zero (a delay fitted as none), where a percentage says
// nothing.
std::string SigmaPercent(const TrendSeries& s) {
  if (!(std::abs(s.level) > 1e-9 * std::max(1.0, s.sigma)) || s.sigma > 100 * std::abs(s.level)) return "-";
  return fmt::format("{:.3f}", 100 * s.sigma / std::abs(s.level));
}

Figure TrendFigure(const TrendSeries& s) {
  Figure f;
  f.name = fmt::format("trend_{}_{}", s.vehicle, s.parameter);
  for (char& c : f.name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') c = '_';
  f.title = fmt::format("{} {}", s.vehicle, s.parameter);
  f.xlabel = "usable flight (in date order)";
  PlotPanel p;
  p.ylabel = s.parameter;
  PlotSeries band{"EWMA limits", {}, {}, {}, "lines", 5, 1};
  PlotSeries ewma{"EWMA", {}, {}, {}, "lines", 2, 2};
  PlotSeries val{"estimate", {}, {}, {}, "points", 1, 1.5};
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const double x = static_cast<double>(i + 1);
    band.x.push_back(x);
    band.y.push_back(s.level - s.ewma_limit[i]);
    band.y_high.push_back(s.level + s.ewma_limit[i]);
    ewma.x.push_back(x);
    ewma.y.push_back(s.ewma[i]);
    val.x.push_back(x);
    val.y.push_back(s.points[i].value);
  }
  p.series = {band, val, ewma};
  p.hlines = {s.level};
  f.panels.push_back(p);
  // The flights that moved the alarm, shaded.
  if (s.alarm)
    f.spans.push_back(
        {static_cast<double>(s.change_from + 1), static_cast<double>(*s.alarm + 1), XSpan::kFitted});
  f.caption = s.alarm ? fmt::format("Alarm at point {} ({}, {}), by {}; the drift from point {} ({}).",
                                    *s.alarm + 1, s.points[*s.alarm].date, s.points[*s.alarm].log, s.alarm_by,
                                    s.change_from + 1, s.points[s.change_from].log)
                      : "No alarm.";
  return f;
}

int RunTrend(const po::variables_map& vm) {
  if (!vm.count("db")) throw UsageError("give the results database (crossid batch writes it)");
  const std::string path = vm["db"].as<std::vector<std::string>>().front();
  if (vm["db"].as<std::vector<std::string>>().size() > 1) throw UsageError("give one results database");
  if (!std::filesystem::is_regular_file(path)) throw Error(path, "no such results database");
  fleet::TrendOptions o;
  if (vm.count("baseline")) {
    o.baseline = vm["baseline"].as<std::size_t>();
    if (o.baseline < 1 || o.baseline > 10'000) throw UsageError("--baseline must be 1..10000 flights");
  }
  if (vm.count("min-flights")) {
    o.min_flights = vm["min-flights"].as<std::size_t>();
    if (o.min_flights < 2 || o.min_flights > 10'000) throw UsageError("--min-flights must be 2..10000");
  }
  o.ewma_lambda = RangeOption(vm, "ewma-lambda", 0.01, 1, o.ewma_lambda);
  o.ewma_limit = RangeOption(vm, "ewma-limit", 0.5, 20, o.ewma_limit);
  o.cusum_k = RangeOption(vm, "cusum-k", 0, 10, o.cusum_k);
  o.cusum_h = RangeOption(vm, "cusum-h", 0.1, 100, o.cusum_h);
  const std::string want_vehicle = vm.count("vehicle") ? vm["vehicle"].as<std::string>() : "";
  const std::string want_param = vm.count("parameter") ? vm["parameter"].as<std::string>() : "";
  fleet::ResultsDb db(path, fleet::ResultsDb::Access::kReadOnly);
  const auto jobs = db.Jobs();
  if (vm.count("failed")) {
    std::size_t n = 0;
    for (const auto& j : jobs) {
      if (j.status == "ok" || (!want_vehicle.empty() && j.vehicle != want_vehicle)) continue;
      std::cout << fmt::format("{} {} {} [{}] {}: {}\n", j.vehicle, j.date, j.log, j.job, j.status, j.error);
      ++n;
    }
    std::cout << fmt::format("{} jobs not usable of {} in {}\n", n, jobs.size(), path);
    return 0;
  }
  // The newest stored result of each (vehicle, log, job): a job rerun by a newer crossid replaces its
  // older result in the series.
  std::map<std::string, const fleet::JobRecord*> latest;
  std::set<std::string> vehicles, parameters;
  for (const auto& j : jobs) {
    vehicles.insert(j.vehicle);
    for (const auto& p : j.parameters)
      parameters.insert((j.section.empty() ? j.model : j.section) + "." + p.name);
    if (j.status == "ok") latest[j.vehicle + '\n' + j.log_hash + '\n' + j.job] = &j;
  }
  if (!want_vehicle.empty() && !vehicles.count(want_vehicle))
    throw Error(path, fmt::format("no vehicle {}{}", want_vehicle,
                                  DidYouMean(want_vehicle,
                                             std::vector<std::string>(vehicles.begin(), vehicles.end()))));
  bool any_param = want_param.empty();
  for (const auto& p : parameters) any_param = any_param || ParameterMatches(p, want_param);
  if (!any_param)
    throw Error(path, fmt::format("no parameter {} (the database holds {})", want_param,
                                  fmt::join(parameters, ", ")));
  // Points in flight order: date, then the manifest's line.
  std::vector<const fleet::JobRecord*> ordered;
  for (const auto& [k, j] : latest) ordered.push_back(j);
  std::sort(ordered.begin(), ordered.end(), [](const auto* a, const auto* b) {
    return std::tie(a->date, a->manifest_line, a->log) < std::tie(b->date, b->manifest_line, b->log);
  });
  std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>> series;
  for (const auto* j : ordered) {
    for (const auto& p : j->parameters) {
      const std::string name = (j->section.empty() ? j->model : j->section) + "." + p.name;
      if (!std::isfinite(p.value)) continue;
      // The fleet's scatter is every vehicle's: filters choose what is shown, after the charts.
      series[{j->vehicle, name}].push_back({j->date, j->log, p.value, p.std_corrected});
    }
  }
  std::vector<TrendSeries> all = fleet::AnalyseTrends(series, o);
  std::vector<const TrendSeries*> shown;
  for (const auto& s : all)
    if ((want_vehicle.empty() || s.vehicle == want_vehicle) && ParameterMatches(s.parameter, want_param))
      shown.push_back(&s);
  std::size_t alarms = 0;
  for (const auto* s : shown) alarms += s->alarm ? 1 : 0;
  if (vm.count("json")) {
    nlohmann::json arr = nlohmann::json::array();
    for (const auto* s : shown) {
      nlohmann::json pts = nlohmann::json::array();
      for (std::size_t i = 0; i < s->points.size(); ++i) pts.push_back(PointJson(*s, i));
      // "alarm": false, or the flight at which the drift became significant (its log, as the manifest
      // names it: ../shared/spec/cli.md); "alarm_detail": where in the series, by which chart, since when.
      nlohmann::json alarm = false, detail = nullptr;
      if (s->alarm) {
        nlohmann::json moved = nlohmann::json::array();
        for (std::size_t i = s->change_from; i <= *s->alarm; ++i) moved.push_back(s->points[i].log);
        alarm = s->points[*s->alarm].log;
        detail = {{"flight", s->points[*s->alarm].log},
                  {"point", *s->alarm + 1},
                  {"date", s->points[*s->alarm].date},
                  {"by", s->alarm_by},
                  {"change_from", s->change_from + 1},
                  {"change_from_log", s->points[s->change_from].log},
                  {"moved_by", moved}};
      }
      arr.push_back({{"vehicle", s->vehicle},
                     {"parameter", s->parameter},
                     {"flights", s->points.size()},
                     {"level", s->level},
                     {"sigma", s->sigma},
                     {"sigma_own", s->sigma_own},
                     {"sigma_scatter", s->sigma_scatter},
                     {"sigma_fleet", s->sigma_fleet},
                     {"shift_sigma", s->shift_sigma},
                     {"shift_percent", s->shift_percent},
                     {"alarm", alarm},
                     {"alarm_detail", detail},
                     {"too_few_flights", s->too_few},
                     {"series", pts}});
    }
    PrintJson({{"db", path},
               {"options",
                {{"baseline", o.baseline},
                 {"ewma_lambda", o.ewma_lambda},
                 {"ewma_limit", o.ewma_limit},
                 {"cusum_k", o.cusum_k},
                 {"cusum_h", o.cusum_h}}},
               {"alarms", alarms},
               {"trends", arr}});
  } else {
    std::cout << fmt::format(
        "{}: {} vehicles, {} series; EWMA lambda {:g} at +-{:g} sigma, CUSUM k {:g} h {:g}\n", path,
        vehicles.size(), shown.size(), o.ewma_lambda, o.ewma_limit, o.cusum_k, o.cusum_h);
    std::cout << fmt::format("{:<12} {:<28} {:>7} {:>12} {:>9} {:>9}  {}\n", "vehicle", "parameter",
                             "flights", "level", "sigma %", "shift", "alarm");
    for (const auto* s : shown) {
      const std::string alarm =
          s->alarm ? fmt::format("{} {} (point {}, by {}; drifting from point {})", s->points[*s->alarm].date,
                                 s->points[*s->alarm].log, *s->alarm + 1, s->alarm_by, s->change_from + 1)
          : s->too_few ? fmt::format("- ({} flight{}; {} for an alarm: --min-flights)", s->points.size(),
                                     s->points.size() == 1 ? "" : "s", o.min_flights)
                       : "-";
      std::cout << fmt::format("{:<12} {:<28} {:>7} {:>12.6g} {:>9} {:>+8.1f}s  {}\n", s->vehicle,
                               s->parameter, s->points.size(), s->level, SigmaPercent(*s), s->shift_sigma,
                               alarm);
    }
    std::cout << fmt::format("{} alarm{}\n", alarms, alarms == 1 ? "" : "s");
    for (const auto* s : shown) {
      if (!s->alarm) continue;
      std::cout << fmt::format(
          "alarm: {} {} moved {:+.1f} % ({:+.1f} sigma) from {:.6g}; the flights that moved it "
          "(points {}..{} of its {} usable flights):\n",
          s->vehicle, s->parameter, s->shift_percent, s->shift_sigma, s->level, s->change_from + 1,
          *s->alarm + 1, s->points.size());
      for (std::size_t i = s->change_from; i <= *s->alarm; ++i)
        std::cout << fmt::format("  {:>4} {} {} {:.6g}\n", i + 1, s->points[i].date, s->points[i].log,
                                 s->points[i].value);
    }
  }
  if (vm.count("report")) {
    const std::string dir = vm["report"].as<std::string>();
    EnsureFolder(dir);
    ReportPage page("crossid trend: " + path);
    page.Section("Series");
    ReportTable t;
    t.columns = {{"vehicle", "", true}, {"parameter", "", true}, {"flights"},        {"level"},
                 {"sigma", "%"},        {"shift", "sigma"},      {"alarm", "", true}};
    for (const auto* s : shown)
      t.rows.push_back(
          {HtmlEscape(s->vehicle), HtmlEscape(s->parameter), std::to_string(s->points.size()),
           fmt::format("{:.6g}", s->level), SigmaPercent(*s), fmt::format("{:+.1f}", s->shift_sigma),
           s->alarm ? HtmlEscape(fmt::format("{} {} (point {}), {}", s->points[*s->alarm].date,
                                             s->points[*s->alarm].log, *s->alarm + 1, s->alarm_by))
                    : "-"});
    page.Table(t);
    page.Section("Charts");
    page.Text(
        "Each flight's estimate (points), the EWMA (orange) and its limits about the baseline's level (grey "
        "band). "
        "Charts of the series with an alarm, then (with up to 60 series shown) the others.");
    std::size_t drawn = 0;
    for (int pass = 0; pass < 2; ++pass)
      for (const auto* s : shown)
        if ((pass == 0) == s->alarm.has_value() && (pass == 0 || shown.size() <= 60) && drawn < 200) {
          page.Plot(TrendFigure(*s));
          ++drawn;
        }
    WriteIntoFolderAtomically(dir, "index.html", page.Render());
    std::cerr << fmt::format("trend: report in {}/index.html\n", dir);
  }
  return 0;
}

}  // namespace

Command TrendCommand() {
  Command c;
  c.name = "trend";
  c.summary = "each vehicle's parameters over its flights, with drift alarms (from a batch database)";
  c.usage = "crossid trend DB [--vehicle V] [--parameter P] [--json] [--report DIR] [--failed]";
  c.description =
      "For each vehicle and identified parameter (rotor.K_f, rotor.tau_f, rotor.d, gyro.hover.roll.K, ...)\n"
      "of a `crossid batch` database: the series over its flights (by date), an EWMA chart and a\n"
      "two-sided CUSUM about the first --baseline flights' level, with sigma the largest of the\n"
      "estimates' own std, the series' flight-to-flight scatter and the fleet's. The alarm names the\n"
      "flight where a chart first crossed its limit and the flights since the drift began (docs/fleet.md).";
  c.examples = {"crossid trend fleet.sqlite",
                "crossid trend fleet.sqlite --vehicle v03 --parameter K_f --json",
                "crossid trend fleet.sqlite --report trend-report", "crossid trend fleet.sqlite --failed"};
  c.options = [] {
    po::options_description d("options");
    d.add_options()("vehicle", po::value<std::string>(), "only this vehicle")(
        "parameter", po::value<std::string>(), "only this parameter (K_f, rotor.K_f, or a section: rotor)")(
        "baseline", po::value<std::size_t>(), "flights whose mean is the reference level (default 5)")(
        "min-flights", po::value<std::size_t>(), "a series with fewer raises no alarm (default 8)")(
        "ewma-lambda", po::value<double>(), "the EWMA's weight of a new flight (default 0.2)")(
        "ewma-limit", po::value<double>(), "the EWMA's limits, in its sigma (default 5)")(
        "cusum-k", po::value<double>(), "the CUSUM's allowance, sigma (default 1.5)")(
        "cusum-h", po::value<double>(), "the CUSUM's decision interval, sigma (default 6)")(
        "failed", "list the jobs that failed or were refused, with their errors")(
        "report", po::value<std::string>(), "write an interactive page of the charts into DIR")(
        "json", "print the result as one JSON object");
    return d;
  };
  c.run = RunTrend;
  c.positional = "db";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
