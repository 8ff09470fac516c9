#include "report/tune_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "report/page.h"
#include "report/plot.h"
#include "report/report.h"

namespace crossid {
namespace {

std::string Esc(const std::string& s) { return HtmlEscape(s); }

std::string Cell(double v, int digits = 3) {
  return std::isfinite(v) ? fmt::format("{:.{}g}", v, digits) : std::string("&ndash;");
}

// The band the samples span at each point: min and max of `value` over them.
void Band(const std::vector<std::vector<double>>& curves, std::vector<double>* lo, std::vector<double>* hi) {
  const std::size_t n = curves.front().size();
  lo->assign(n, INFINITY);
  hi->assign(n, -INFINITY);
  for (const auto& c : curves)
    for (std::size_t k = 0; k < n; ++k) {
      (*lo)[k] = std::min((*lo)[k], c[k]);
      (*hi)[k] = std::max((*hi)[k], c[k]);
    }
}

std::vector<double> Unwrapped(const std::vector<std::complex<double>>& h) {
  std::vector<double> p(h.size());
  double prev = 0, offset = 0;
  for (std::size_t k = 0; k < h.size(); ++k) {
    double a = std::arg(h[k]) * 180 / std::numbers::pi;
    if (k) {
      while (a + offset - prev > 180) offset -= 360;
      while (a + offset - prev < -180) offset += 360;
    }
    p[k] = a + offset;
    prev = p[k];
  }
  // Referred to the turn where the crossover's phase lies between -360 and 0.
  return p;
}

bool DrawLoop(const std::string& dir, const TuneReportLoop& l, double sigma, ReportPage* page,
              std::string* msg) {
  const std::vector<LoopSample> samples = UncertaintySamples(l.problem, sigma);
  const TuneOutcome& o = l.outcome;
  bool ok = true;
  // Bode of L before and after, the after's corners as a band.
  Figure bode;
  bode.name = fmt::format("tune_{}_bode", o.name);
  bode.title = fmt::format(
      "{} loop broken at the plant input: L before and after (band: the uncertainty's corners)", o.name);
  bode.xlabel = "frequency (Hz)";
  bode.logx = true;
  PlotPanel mag{"|L| (dB)", {}, {0.0}, false}, ph{"phase of L (deg)", {}, {-180.0}, false};
  std::vector<std::vector<double>> mags, phs;
  for (const LoopSample& s : samples) {
    const FrequencyResponseEstimate L = BrokenLoopOn(s, o.gains);
    std::vector<double> m;
    for (const auto& h : L.h) m.push_back(20 * std::log10(std::abs(h)));
    mags.push_back(m);
    phs.push_back(Unwrapped(L.h));
  }
  const std::vector<double>& f = samples.front().shape_hz();
  PlotSeries band_m{"after, corners", f, {}, {}, "lines", 5, 1};
  Band(mags, &band_m.y, &band_m.y_high);
  PlotSeries band_p{"after, corners", f, {}, {}, "lines", 5, 1};
  Band(phs, &band_p.y, &band_p.y_high);
  const FrequencyResponseEstimate lb = BrokenLoopOn(samples.front(), o.before_gains);
  PlotSeries bm{"before", f, {}, {}, "lines", 2, 1.5}, am{"after", f, mags.front(), {}, "lines", 1, 2};
  for (const auto& h : lb.h) bm.y.push_back(20 * std::log10(std::abs(h)));
  PlotSeries bp{"before", f, Unwrapped(lb.h), {}, "lines", 2, 1.5},
      ap{"after", f, phs.front(), {}, "lines", 1, 2};
  mag.series = {band_m, bm, am};
  ph.series = {band_p, bp, ap};
  bode.panels = {mag, ph};
  std::string m1;
  page->Plot(bode);
  if (!WriteFigure(dir, bode, &m1)) ok = false, *msg = m1;
  // Steps: the reference's and the disturbance's, before and after, the after's corners as a band.
  Figure step;
  step.name = fmt::format("tune_{}_step", o.name);
  step.title =
      fmt::format("{} loop: reference step and plant-input disturbance step (band: corners)", o.name);
  step.xlabel = "time (s)";
  const double len =
      std::isfinite(o.after.step.settling_time_s)
          ? std::clamp(3 * std::max(o.after.step.settling_time_s, o.before.step.settling_time_s), 0.5, 60.0)
          : 10.0;
  std::vector<std::vector<double>> steps, dists;
  for (const LoopSample& s : samples) {
    const LoopTimeResponses t = TimeResponses(s, o.gains, len);
    steps.push_back(t.step);
    dists.push_back(t.disturbance);
  }
  const LoopTimeResponses ta = TimeResponses(samples.front(), o.gains, len),
                          tb = TimeResponses(samples.front(), o.before_gains, len);
  PlotSeries bs{"after, corners", ta.t, {}, {}, "lines", 5, 1};
  Band(steps, &bs.y, &bs.y_high);
  PlotSeries bd{"after, corners", ta.t, {}, {}, "lines", 5, 1};
  Band(dists, &bd.y, &bd.y_high);
  PlotPanel sp{
      "output per unit reference",
      {bs, {"before", tb.t, tb.step, {}, "lines", 2, 1.5}, {"after", ta.t, ta.step, {}, "lines", 1, 2}},
      {1.0},
      false};
  PlotPanel dp{"output per unit input disturbance",
               {bd,
                {"before", tb.t, tb.disturbance, {}, "lines", 2, 1.5},
                {"after", ta.t, ta.disturbance, {}, "lines", 1, 2}},
               {0.0},
               false};
  step.panels = {sp, dp};
  std::string m2;
  page->Plot(step);
  if (!WriteFigure(dir, step, &m2)) ok = false, *msg = m2;
  return ok;
}

void Row(std::ostringstream& h, const char* what, const std::string& a, const std::string& b) {
  h << "<tr><td class=\"l\">" << what << "</td><td>" << a << "</td><td>" << b << "</td></tr>\n";
}

}  // namespace

bool WriteTuneReport(const std::string& dir, const std::string& vehicle_path,
                     const std::vector<TuneReportLoop>& loops, const TuneTargets& t,
                     const std::optional<HoldScore>& hold_before, const std::optional<HoldScore>& hold_after,
                     std::string* message) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir, "cannot create the report's folder: " + ec.message());
  bool ok = true;
  ReportPage page("Tune of " + vehicle_path);
  std::ostringstream h;  // the HTML between two headings or figures
  const auto flush = [&] {
    page.Html(h.str());
    h.str("");
  };
  h << fmt::format(
      "<p>Targets on every corner of the models' uncertainty ({:g} standard deviations): phase margin &ge; "
      "{:g} deg, "
      "gain margin &ge; {:g} dB, sensitivity peak &le; {:g} dB{}.</p>\n",
      t.sigma, t.phase_margin_deg, t.gain_margin_db, t.max_sensitivity_db,
      std::isfinite(t.max_overshoot_percent) ? fmt::format(", overshoot &le; {:g} %", t.max_overshoot_percent)
                                             : "");
  for (const TuneReportLoop& l : loops) {
    const TuneOutcome& o = l.outcome;
    flush();
    page.Section(o.name + " loop");
    h << "<p>"
      << (o.met ? "<span class=\"pass\">targets met</span>" : "<span class=\"short\">targets not met</span>")
      << ". Binds: " << Esc(o.binding) << "</p>\n";
    h << "<table><tr><th class=\"l\"></th><th>before</th><th>after</th></tr>\n";
    for (std::size_t i = 0; i < o.gain_names.size(); ++i)
      Row(h, o.gain_names[i].c_str(), Cell(o.before_gains[i], 4), Cell(o.gains[i], 4));
    Row(h, "crossover (Hz)", Cell(o.before.margins.crossover_hz), Cell(o.after.margins.crossover_hz));
    Row(h, "phase margin (deg)", Cell(o.before.margins.phase_margin_deg),
        Cell(o.after.margins.phase_margin_deg));
    Row(h, "gain margin (dB)", Cell(o.before.margins.gain_margin_db), Cell(o.after.margins.gain_margin_db));
    Row(h, "sensitivity peak (dB)", Cell(o.before.max_sensitivity_db), Cell(o.after.max_sensitivity_db));
    Row(h, "disturbance bandwidth (Hz)", Cell(o.before.disturbance_bandwidth_hz),
        Cell(o.after.disturbance_bandwidth_hz));
    Row(h, "step rise (s)", Cell(o.before.step.rise_time_s), Cell(o.after.step.rise_time_s));
    Row(h, "step overshoot (%)", Cell(o.before.step.overshoot_percent), Cell(o.after.step.overshoot_percent));
    Row(h, "step settling (s)", Cell(o.before.step.settling_time_s), Cell(o.after.step.settling_time_s));
    Row(h, "worst phase margin over the corners (deg)", Cell(o.before_worst.phase_margin_deg),
        Cell(o.after_worst.phase_margin_deg));
    Row(h, "worst gain margin over the corners (dB)", Cell(o.before_worst.gain_margin_db),
        Cell(o.after_worst.gain_margin_db));
    Row(h, "corners meeting the targets", fmt::format("{} of {}", o.before_worst.met, o.before_worst.samples),
        fmt::format("{} of {}", o.after_worst.met, o.after_worst.samples));
    Row(h, "Monte Carlo draws meeting the targets", "",
        fmt::format("{} of {}", o.monte_carlo.met, o.monte_carlo.samples));
    h << "</table>\n";
    if (l.check) {
      const LoopMargins& m = l.check->measured;
      h << fmt::format(
          "<p>Flown in the flight core ({}): crossover {} &plusmn; {} Hz, phase margin {} &plusmn; {} deg, "
          "gain margin {} "
          "dB: {}</p>\n",
          Esc(l.check->scenario), Cell(m.crossover_hz), Cell(m.crossover_error_hz, 2),
          Cell(m.phase_margin_deg), Cell(m.phase_margin_error_deg, 2), Cell(m.gain_margin_db),
          l.check->agree ? "<span class=\"pass\">agrees with the prediction</span>"
                         : "<span class=\"short\">disagrees</span>: " + Esc(l.check->why));
    }
    flush();
    std::string msg;
    if (!DrawLoop(dir, l, t.sigma, &page, &msg)) ok = false, *message = msg;
  }
  if (hold_before && hold_after) {
    flush();
    page.Section("Position hold in wind");
    h << fmt::format(
        "<p>The flight core holding position (1.5 m/s mean wind, 0.6 m/s "
        "gusts, the "
        "same seed): before max {:.2f} m, rms {:.2f} m; after max {:.2f} m, rms {:.2f} m.</p>\n",
        hold_before->max_m, hold_before->rms_m, hold_after->max_m, hold_after->rms_m);
    Figure hold;
    hold.name = "tune_position_hold";
    hold.title = "the flight core holding position in wind: the INS's position about the reference";
    hold.xlabel = "time (s)";
    hold.panels = {{"north (m)",
                    {{"before", hold_before->t, hold_before->north_m, {}, "lines", 2, 1.5},
                     {"after", hold_after->t, hold_after->north_m, {}, "lines", 1, 1.5}},
                    {0.0},
                    false},
                   {"east (m)",
                    {{"before", hold_before->t, hold_before->east_m, {}, "lines", 2, 1.5},
                     {"after", hold_after->t, hold_after->east_m, {}, "lines", 1, 1.5}},
                    {0.0},
                    false}};
    flush();
    page.Plot(hold);
    std::string msg;
    if (!WriteFigure(dir, hold, &msg)) ok = false, *message = msg;
  }
  h << "<p>The figures for papers, drawn by gnuplot, are beside this page (SVG and PNG, the numbers in .dat, "
       "the "
       "script in .gp).</p>\n";
  flush();
  WriteIntoFolderAtomically(dir, "index.html", page.Render());
  return ok;
}

}  // namespace crossid
