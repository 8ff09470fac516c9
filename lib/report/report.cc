#include "report/report.h"

#include <fmt/format.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "frequency/response.h"
#include "frequency/step_response.h"
#include "preprocess/signal.h"

namespace crossid {
namespace {

using cd = std::complex<double>;

}  // namespace

namespace {

std::string Html(const std::string& s) { return HtmlEscape(s); }

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

Bode ModelBode(const ProcessModel& model, const ProcessModel& std, const std::vector<double>& freq,
               int samples) {
  Bode b;
  b.freq_hz = freq;
  std::mt19937_64 rng(12345);  // seeded: the same band every time
  std::normal_distribution<double> n(0, 1);
  std::vector<std::vector<double>> mags(freq.size()), phases(freq.size());
  const std::vector<double> values = ParameterValues(model), sd = ParameterValues(std);
  for (int k = 0; k <= samples; ++k) {
    std::vector<double> v = values;
    if (k > 0) {
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (std::isfinite(sd[i])) v[i] += sd[i] * n(rng);
      }
    }
    const ProcessModel drawn = WithParameterValues(model, v);
    double prev = 0;
    for (std::size_t j = 0; j < freq.size(); ++j) {
      const cd h = FrequencyResponse(drawn, 2 * std::numbers::pi * freq[j]);
      double ph = std::arg(h) * 180 / std::numbers::pi;
      while (j > 0 && ph - prev > 180) ph -= 360;  // unwrap
      while (j > 0 && ph - prev < -180) ph += 360;
      prev = ph;
      if (k == 0) {
        b.mag_db.push_back(20 * std::log10(std::abs(h)));
        b.phase_deg.push_back(ph);
      } else {
        mags[j].push_back(20 * std::log10(std::abs(h)));
        phases[j].push_back(ph);
      }
    }
  }
  for (std::size_t j = 0; j < freq.size(); ++j) {
    b.mag_lo.push_back(Percentile(mags[j], 0.05));
    b.mag_hi.push_back(Percentile(mags[j], 0.95));
    b.phase_lo.push_back(Percentile(phases[j], 0.05));
    b.phase_hi.push_back(Percentile(phases[j], 0.95));
  }
  return b;
}

std::vector<double> PhaseForFigure(const FrequencyResponseEstimate& r, double min_coherence) {
  std::vector<double> out(r.h.size(), std::numeric_limits<double>::quiet_NaN());
  bool first = true;
  double last = 0;
  for (std::size_t k = 0; k < r.h.size(); ++k) {
    double a = std::arg(r.h[k]) * 180 / std::numbers::pi;
    if (!std::isfinite(a)) continue;
    const bool coherent = k < r.coherence.size() && r.coherence[k] >= min_coherence;
    if (first) {
      if (!coherent) {
        out[k] = a;  // before the first coherent point: wrapped, (-180, 180]
        continue;
      }
      first = false;
    } else {
      a += 360 * std::round((last - a) / 360);
    }
    out[k] = a;
    if (coherent) last = a;
  }
  return out;
}

Figure FrequencyResponseFigure(
    const std::string& name, const std::string& title, const FrequencyResponseEstimate& r,
    const std::vector<std::pair<std::string, std::vector<std::complex<double>>>>& models,
    double min_coherence, const std::string& h_unit, std::pair<double, double> fitted) {
  Figure f;
  f.name = name;
  f.title = title;
  f.xlabel = "frequency (Hz)";
  f.logx = true;
  const std::vector<double> mag = r.MagnitudeDb(), phase = PhaseForFigure(r, min_coherence),
                            edb = r.RandomErrorDb(), edeg = r.RandomErrorDeg();
  std::vector<double> x, m, p, mlo, mhi, plo, phi, coh;
  std::vector<std::size_t> kept;
  for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
    if (!(r.freq_hz[k] > 0) || !std::isfinite(mag[k])) continue;  // a log axis: no DC
    kept.push_back(k);
    x.push_back(r.freq_hz[k]);
    m.push_back(mag[k]);
    p.push_back(phase[k]);
    mlo.push_back(mag[k] - edb[k]);
    mhi.push_back(mag[k] + edb[k]);
    plo.push_back(phase[k] - edeg[k]);
    phi.push_back(phase[k] + edeg[k]);
    coh.push_back(r.coherence[k]);
  }
  PlotPanel pm{h_unit.empty() ? "|H| (dB)" : "|H| (dB re 1 " + h_unit + ")", {}, {}, false},
      pp{"phase (deg)", {}, {}, false}, pc{"coherence gamma^2", {}, {min_coherence}, false};
  pm.series.push_back({"random error", x, mlo, mhi, "lines", 5, 1.0});
  pm.series.push_back({"flights", x, m, {}, "lines", 1, 1.5});
  pp.series.push_back({"random error", x, plo, phi, "lines", 5, 1.0});
  pp.series.push_back({"flights", x, p, {}, "lines", 1, 1.5});
  int color = 2;
  for (const auto& [label, h] : models) {
    std::vector<double> hm, hp;
    double last = 0;
    for (std::size_t i = 0; i < kept.size(); ++i) {
      const std::size_t k = kept[i];
      hm.push_back(20 * std::log10(std::abs(h[k])));
      // Unwrapped, and placed on the flights' branch at the first frequency.
      double a = std::arg(h[k]) * 180 / std::numbers::pi;
      a += 360 * std::round(((hp.empty() ? p[i] : last) - a) / 360);
      if (!std::isfinite(a)) a = std::arg(h[k]) * 180 / std::numbers::pi;
      last = a;
      hp.push_back(a);
    }
    pm.series.push_back({label, x, hm, {}, "lines", color, 1.5});
    pp.series.push_back({label, x, hp, {}, "lines", color, 1.5});
    ++color;
  }
  pc.series.push_back({"gamma^2", x, coh, {}, "lines", 3, 1.5});
  f.panels = {pm, pp, pc};
  f.spans = LowCoherenceSpans(x, coh, min_coherence);
  if (fitted.second > fitted.first) f.spans.push_back({fitted.first, fitted.second, XSpan::kFitted});
  f.caption =
      fmt::format("Grey: coherence below {:g} (the estimate is not the response there){}.", min_coherence,
                  fitted.second > fitted.first
                      ? fmt::format("; blue: the band fitted, {:.3g}-{:.3g} Hz", fitted.first, fitted.second)
                      : "");
  return f;
}

void AddToPlotPage(const std::string& dir, const Figure& figure) {
  static std::map<std::string, std::vector<Figure>> pages;  // this run's figures, by folder
  std::vector<Figure>& figs = pages[dir];
  std::erase_if(figs, [&](const Figure& f) { return f.name == figure.name; });
  figs.push_back(figure);
  ReportPage page("Figures in " + dir);
  page.Html(
      "<p>The figures this run drew, interactive; for papers each is also beside this page as NAME.svg and "
      "NAME.png, drawn by gnuplot from NAME.gp and NAME.dat.</p>\n");
  for (const Figure& f : figs) {
    page.Section(f.title);
    page.Plot(f);
  }
  WriteIntoFolderAtomically(dir, "index.html", page.Render());
}

bool PlotFrequencyResponse(
    const std::string& dir, const std::string& name, const std::string& title,
    const FrequencyResponseEstimate& r,
    const std::vector<std::pair<std::string, std::vector<std::complex<double>>>>& models,
    double min_coherence, std::string* message, std::pair<double, double> fitted) {
  const Figure f = FrequencyResponseFigure(name, title, r, models, min_coherence, "", fitted);
  if (f.panels.empty() || f.panels[0].series[1].x.size() < 2) {
    if (message) *message = "fewer than two frequencies to plot";
    return false;
  }
  AddToPlotPage(dir, f);
  return WriteFigure(dir, f, message);
}

bool PlotLog(const std::string& dir, const std::string& name, const std::string& title, const Dataset& log,
             const std::vector<std::vector<std::string>>& panels, std::string* message) {
  Figure f;
  f.name = name;
  f.title = title;
  f.xlabel = "time (s)";
  int color = 1;
  for (const auto& chans : panels) {
    PlotPanel p;
    std::string label;
    for (const auto& c : chans) {
      if (!log.Has(c)) continue;
      PlotSeries s;
      s.title = c;
      s.x = log.t().ToVector();
      s.y = log.Get(c).ToVector();
      s.color = color++ % 6 + 1;
      p.series.push_back(std::move(s));
      label += (label.empty() ? "" : ", ") + c;
    }
    if (p.series.empty()) continue;
    const std::string* unit = nullptr;
    (void)unit;
    p.ylabel = label;
    f.panels.push_back(std::move(p));
  }
  if (f.panels.empty()) {
    if (message) *message = "none of the channels to plot is in the log";
    return false;
  }
  f.link = "time:" + name;
  AddToPlotPage(dir, f);
  return WriteFigure(dir, f, message);
}

namespace {

// The figures of one report: each drawn on the page where it is called and, for papers, by gnuplot
// into DIR/figures; one gnuplot could not draw leaves the report's `plotted` false with why.
class Figures {
 public:
  Figures(std::string dir, ReportPage* page, ReportResult* out)
      : dir_(std::move(dir)), page_(page), out_(out) {}
  void operator()(const Figure& f) const {
    page_->Plot(f);
    std::string msg;
    if (!WriteFigure(dir_, f, &msg)) {
      out_->plotted = false;
      out_->message = msg;
    }
    out_->figures.push_back(f.name);
  }

 private:
  std::string dir_;
  ReportPage* page_;
  ReportResult* out_;
};

std::string Reasons(const std::vector<std::string>& reasons) {
  std::string r;
  for (const auto& x : reasons) r += (r.empty() ? "" : "; ") + x;
  return r;
}

// What the table says of the residuals' dependence on the input, in the reading's words.
std::string Dependence(const ResidualAnalysis& r) {
  if (!r.dependence_significant) return "none significant";
  return r.independent ? "significant, within the bar" : "above the bar";
}

std::string Verdict(bool pass, const std::vector<std::string>& reasons) {
  return pass ? "<span class=\"pass\">passes</span>"
              : "<span class=\"short\">falls short</span>: " + Html(Reasons(reasons));
}

// The verdict's summary and table: every model and full-model check, with why one falls short.
void WriteVerdict(ReportPage& page, const std::string& vehicle_path, const ValidationReport& rep) {
  page.Section("Verdict");
  page.Html(fmt::format(
      "<p>Vehicle file <code>{}</code>: {}. Each model is simulated on the recorded input from an estimated "
      "initial state (MATLAB <code>compare</code>) and judged by its fit (NRMSE), by whether its residuals "
      "still depend on the input beyond the bar (the share of the output's spread the model misses, at the "
      "tests' confidence) and by its largest error against the vehicle's limit (the thesis's section 3.5 for "
      "its vehicle). The fit the sensor noise allows is shown beside the fit obtained.</p>\n",
      Html(vehicle_path),
      rep.pass ? "<span class=\"pass\">every model passes</span>"
               : "<span class=\"short\">at least one model falls short</span>"));
  ReportTable t;
  t.columns = {{"model", "", true},
               {"log", "", true},
               {"window", "s"},
               {"fit", "%"},
               {"attainable fit", "%"},
               {"model error", "% of spread"},
               {"RMSE", "output's unit"},
               {"max error", "output's unit"},
               {"limit", "output's unit"},
               {"residuals white", ""},
               {"residuals' dependence on the input", ""},
               {"verdict", "", true}};
  for (const auto& m : rep.models) {
    t.rows.push_back({Html(m.model) + (m.holdout ? " (holdout)" : ""), Html(m.log),
                      fmt::format("{:.1f}-{:.1f}", m.t0, m.t1), fmt::format("{:.1f}", m.fit),
                      fmt::format("{:.1f}", m.residuals.attainable_fit),
                      fmt::format("{:.1f}", m.residuals.model_error_percent),
                      fmt::format("{:.3g} {}", m.rmse, Html(m.unit)),
                      fmt::format("{:.3g} {}", m.max_error, Html(m.unit)),
                      std::isfinite(m.limit) ? fmt::format("{:.3g} {}", m.limit, Html(m.unit)) : "-",
                      m.residuals.white ? "yes" : "no", Dependence(m.residuals), Verdict(m.pass, m.reasons)});
  }
  for (const auto& f : rep.full) {
    // Every cell of the row, so that its verdict is under the verdict column; the channels' errors
    // are in the full model's own table.
    t.rows.push_back({fmt::format("full model (gyro {})", Html(f.mode)), Html(f.log), "-", "-", "-", "-", "-",
                      "per channel", "per channel", "-", "-", Verdict(f.pass, f.reasons)});
  }
  page.Table(t);
  if (!rep.models.empty()) page.Text("Error limits: " + rep.models.front().limit_source + ".");
  for (const auto& n : rep.notes) page.Text(n);
}

// A model's parameters with their uncertainties, and its residuals' statistics.
void WriteModelSummary(ReportPage& page, const ModelValidation& m) {
  for (const std::string& n : m.notes) page.Text(n);
  ReportTable t;
  t.columns = {{"parameter", "", true},
               {"unit", "", true},
               {"value"},
               {"std", "parameter's unit"},
               {"relative std", "%"}};
  const std::vector<ParameterInfo> declared = DeclaredParameters(m.estimate);
  const std::vector<double> values = ParameterValues(m.estimate), stds = ParameterValues(m.estimate_std);
  for (std::size_t k = 0; k < declared.size(); ++k) {
    const double sd = stds[k];
    // A relative std exists only for a non-zero value (a delay of 0 has none: issue 31 found a
    // 300-digit number there).
    const bool relative = std::isfinite(sd) && values[k] != 0 && std::abs(sd / values[k]) < 1e6;
    t.rows.push_back({Html(std::string(declared[k].name)), Html(std::string(declared[k].unit)),
                      fmt::format("{:.6g}", values[k]), std::isfinite(sd) ? fmt::format("{:.3g}", sd) : "-",
                      relative ? fmt::format("{:.1f}", 100 * sd / std::abs(values[k])) : "-"});
  }
  page.Table(t);
  const ResidualAnalysis& r = m.residuals;
  // The residual tests' reading says in words what the table's yes/no say.
  page.Text(fmt::format(
      "Residuals: {}, their dependence on the input {} ({}). Noise {:.3g} {} (an AR({}) model of the "
      "residual); fit {:.1f} % "
      "of an attainable {:.1f} %, the model missing {:.1f} % of the output's spread (bar {:g} %; dependence "
      "F = {:.3g}, p = {:.2g}; whiteness Ljung-Box Q = {:.3g}, p = {:.2g}; confidence {:g} %).",
      r.white ? "white" : "coloured", Dependence(r), r.reading, r.noise_std, m.unit, r.noise.order(), m.fit,
      r.attainable_fit, r.model_error_percent, r.max_model_error, r.dependence_f, r.dependence_p,
      r.whiteness_q, r.whiteness_p, 100 * r.confidence));
}

// Measured against simulated (the fit in the legend, as MATLAB's compare), the residual with its
// limit, the residual correlations. The time figures of one log share their axis.
void PlotFitAndResiduals(const ModelValidation& m, const std::string& id, const Figures& plot) {
  Figure fit;
  fit.name = id + "_fit";
  fit.title = m.model + ": measured and simulated";
  fit.xlabel = "time (s)";
  fit.link = "time:" + m.log;
  PlotPanel p1;
  p1.ylabel = m.output_name + " (" + m.unit + ")";
  p1.series.push_back({"measured", m.t, m.y.ToVector(), {}, "lines", 5, 1.2});
  p1.series.push_back({fmt::format("simulated (fit {:.1f} %)", m.fit), m.t, m.yhat, {}, "lines", 2, 1.5});
  PlotPanel p2;
  p2.ylabel = m.input_name + " (input)";
  p2.series.push_back({m.input_name, m.t, m.u.ToVector(), {}, "lines", 3, 1.0});
  fit.panels = {p1, p2};
  plot(fit);
  Figure res;
  res.name = id + "_residuals";
  res.title = m.model + ": residual (measured - simulated) and its limit";
  res.xlabel = "time (s)";
  res.link = fit.link;
  PlotPanel pr;
  pr.ylabel = "residual (" + m.unit + ")";
  std::vector<double> e(m.y.size());
  for (std::size_t k = 0; k < e.size(); ++k) e[k] = m.y[k] - m.yhat[k];
  pr.series.push_back({"residual", m.t, e, {}, "lines", 4, 1.0});
  if (std::isfinite(m.limit)) pr.hlines = {m.limit, -m.limit};  // a process model has none
  res.panels = {pr};
  plot(res);
  Figure corr;
  corr.name = id + "_correlation";
  corr.title =
      fmt::format("{}: residual correlations with their {:g} % bands (the cross-correlation prewhitened)",
                  m.model, 100 * m.residuals.confidence);
  corr.xlabel = "lag (samples)";
  PlotPanel pa, pc;
  std::vector<double> la, lc;
  for (int k = 0; k <= m.residuals.lags; ++k) la.push_back(k);
  for (int k = -m.residuals.lags; k <= m.residuals.lags; ++k) lc.push_back(k);
  pa.ylabel = "autocorrelation of e";
  pa.series.push_back({"whiteness", la, m.residuals.autocorr, {}, "impulses", 1, 3});
  pa.hlines = {m.residuals.band, -m.residuals.band};
  pc.ylabel = "cross-corr. e, " + m.input_name;
  pc.series.push_back(
      {"independence (lag > 0: past input)", lc, m.residuals.crosscorr, {}, "impulses", 3, 3});
  pc.hlines = {m.residuals.band, -m.residuals.band};
  corr.panels = {pa, pc};
  corr.caption =
      "Outside the dashed bands: in the autocorrelation, dynamics the model lacks; in the cross-correlation "
      "at "
      "small positive lags, a wrong delay; at negative lags, feedback.";
  plot(corr);
}

// The input's spectrum: where the flight excited the model.
void PlotInputSpectrum(ReportPage& page, const ModelValidation& m, const std::string& id,
                       const Figures& plot) {
  if (m.u.size() < 64) return;
  const double fs = 1.0 / ((m.t.back() - m.t.front()) / static_cast<double>(m.t.size() - 1));
  const Spectrum sp = WelchSpectrum(m.u, fs, std::min<std::size_t>(512, m.u.size()));
  Figure spec;
  spec.name = id + "_input_spectrum";
  spec.title = fmt::format("{}: input spectrum ({} holds 95 % of its power in {:.2f}-{:.2f} Hz)", m.model,
                           m.input_name, sp.band_lo_hz, sp.band_hi_hz);
  spec.xlabel = "frequency (Hz)";
  spec.logx = true;
  PlotPanel ps;
  ps.ylabel = "PSD (input's unit^2/Hz)";
  ps.logy = true;
  std::vector<double> fx(sp.freq_hz.begin() + 1, sp.freq_hz.end()), py(sp.psd.begin() + 1, sp.psd.end());
  for (double& v : py) v = std::max(v, 1e-16);
  ps.series.push_back({"Welch PSD", fx, py, {}, "lines", 1, 1.5});
  spec.panels = {ps};
  spec.spans.push_back({sp.band_lo_hz, sp.band_hi_hz, XSpan::kFitted});
  spec.caption = "Blue: the band holding 95 % of the input's power.";
  plot(spec);
  page.Text(fmt::format("Excitation: 95 % of the input's power lies in {:.2f}-{:.2f} Hz.", sp.band_lo_hz,
                        sp.band_hi_hz));
}

// The model's Bode plot with its parameters' uncertainty band (not the yaw model's, whose input is
// two signals).
void PlotBode(const ModelValidation& m, const std::string& id, const std::vector<double>& freq,
              const Figures& plot) {
  if (m.model == "yaw") return;
  const Bode b = ModelBode(m.estimate, m.estimate_std, freq);
  Figure bode;
  bode.name = id + "_bode";
  bode.title = m.model + ": Bode plot with the 90 % band of its parameters' uncertainty";
  bode.xlabel = "frequency (Hz)";
  bode.logx = true;
  PlotPanel pm, pp;
  pm.ylabel = "|H| (dB re 1 " + m.unit + "/" + m.input_name + ")";
  pm.series.push_back({"uncertainty (5-95 %)", freq, b.mag_lo, b.mag_hi, "lines", 1, 1});
  pm.series.push_back({"identified", freq, b.mag_db, {}, "lines", 1, 2});
  pp.ylabel = "phase (deg)";
  pp.series.push_back({"uncertainty (5-95 %)", freq, b.phase_lo, b.phase_hi, "lines", 2, 1});
  pp.series.push_back({"identified", freq, b.phase_deg, {}, "lines", 2, 2});
  bode.panels = {pm, pp};
  plot(bode);
}

// The flight's own frequency response (composite, with coherence and random-error bands), the
// identified model drawn over it: the frequency-domain view of the same check. The yaw model's is
// its motors' response conditioned on its second input, p q (as its fit's).
void PlotFlightResponse(ReportPage& page, const ModelValidation& m, const std::string& id,
                        const Figures& plot) {
  const bool two_inputs = !m.w.empty();
  if (m.u.size() < 160 || m.u.size() != m.y.size() || (two_inputs && m.w.size() != m.u.size())) return;
  const double fs = 1.0 / ((m.t.back() - m.t.front()) / static_cast<double>(m.t.size() - 1));
  try {
    const FrequencyResponseEstimate r = two_inputs
                                            ? CompositeTwoInputResponse({{m.u, m.w, m.y}}, fs, {}).Response(0)
                                            : CompositeFrequencyResponse({{m.u, m.y}}, fs, {});
    std::vector<std::complex<double>> hm;
    for (double f : r.freq_hz) hm.push_back(FrequencyResponse(m.estimate, 2 * std::numbers::pi * f));
    plot(FrequencyResponseFigure(
        id + "_frf",
        fmt::format("{}: {} -> {} on {}, and the model", m.model, m.input_name, m.output_name, m.log), r,
        {{"identified", hm}}, 0.6, m.unit + "/" + m.input_name));
  } catch (const Error& e) {
    page.Text(std::string("No frequency response of this flight: ") + e.what() + ".");
  }
}

// The step response of the flight and of the model, both estimated from the record by the same
// deconvolution (frequency/step_response.h, the regularisation cross-validated on the flight), so that
// they differ only by what the model misses: the loop's rise and overshoot as a pilot reads them.
void PlotStep(ReportPage& page, const ModelValidation& m, const std::string& id, const Figures& plot) {
  if (m.u.size() < 160 || m.u.size() != m.y.size() || m.yhat.size() != m.y.size() || !m.w.empty()) return;
  const double fs = 1.0 / ((m.t.back() - m.t.front()) / static_cast<double>(m.t.size() - 1));
  try {
    StepOptions o;
    o.window_s = std::min(2.0, 0.25 * (m.t.back() - m.t.front()));
    o.length_s = std::min(o.window_s / 2, std::max(0.5, 5 * TimeScale(m.estimate) + DelayOf(m.estimate)));
    std::string why;
    if (!o.IsValid(fs, &why)) return;
    // At most two minutes of the record (its middle): a long log's hundreds of windows add nothing a
    // figure shows, and cost the report seconds.
    const std::size_t keep = std::min(m.u.size(), static_cast<std::size_t>(120 * fs));
    const std::size_t at = (m.u.size() - keep) / 2;
    const std::span<const double> u(m.u.data() + at, keep), y(m.y.data() + at, keep),
        yh(m.yhat.data() + at, keep);
    o.regularisation = RegularisationFromData(u, y, fs, o);
    const StepResponse flight = EstimateStepResponseAlone(u, y, fs, o);
    const StepResponse model = EstimateStepResponseAlone(u, yh, fs, o);
    Figure f;
    f.name = id + "_step";
    f.title = fmt::format("{}: step response of the flight and of the model ({} -> {}, {} windows{})",
                          m.model, m.input_name, m.output_name, flight.windows_used,
                          keep < m.u.size() ? " of the log's middle two minutes" : "");
    f.xlabel = "time (s)";
    PlotPanel p;
    p.ylabel = m.output_name + " per unit " + m.input_name + " (" + m.unit + ")";
    p.series.push_back({"flight (95 %)", flight.t, flight.lo, flight.hi, "lines", 5, 1});
    p.series.push_back({"flight", flight.t, flight.mean, {}, "lines", 1, 1.5});
    p.series.push_back({"model", model.t, model.mean, {}, "lines", 2, 1.5});
    f.panels = {p};
    f.caption = fmt::format(
        "Both by the same deconvolution of the record (regularisation {:g}, cross-validated on the flight): "
        "the "
        "flight rises in {:.1f} ms with {:.1f} % overshoot, the model in {:.1f} ms with {:.1f} %.",
        o.regularisation, 1000 * flight.rise_time_s, flight.overshoot_percent, 1000 * model.rise_time_s,
        model.overshoot_percent);
    plot(f);
  } catch (const Error& e) {
    page.Text(std::string("No step response of this flight: ") + e.what() + ".");
  }
}

// A full-model check's section (Figures 3.32-3.35).
void WriteFullModelSection(ReportPage& page, const FullModelCheck& f, std::size_t j, const Figures& plot) {
  page.Subsection(fmt::format("Full model on {} (gyro {} mode; Figures 3.32-3.35)", f.log, f.mode));
  ReportTable t;
  t.columns = {{"channel", "", true}, {"unit", "", true}, {"RMSE"}, {"max error"}, {"limit"}};
  for (std::size_t c = 0; c < f.channels.size(); ++c) {
    t.rows.push_back({Html(f.channels[c]), c < 3 ? "rad/s" : "m/s^2", fmt::format("{:.3g}", f.rmse[c]),
                      fmt::format("{:.3g}", f.max_error[c]), fmt::format("{:.3g}", f.limit[c])});
  }
  page.Table(t);
  Figure fig;
  fig.name = fmt::format("full{}", j + 1);
  fig.title = "gyro-in-the-loop plant on the recorded sticks: measured and predicted";
  fig.xlabel = "time (s)";
  fig.link = "time:" + f.log;
  for (std::size_t c = 0; c < f.channels.size(); ++c) {
    PlotPanel p;
    p.ylabel = f.channels[c] + (c < 3 ? " (rad/s)" : " (m/s^2)");
    p.series.push_back({"measured", f.t, f.measured[c], {}, "lines", 5, 1});
    p.series.push_back({"predicted", f.t, f.predicted[c], {}, "lines", 2, 1.3});
    fig.panels.push_back(p);
  }
  plot(fig);
}

}  // namespace

ReportResult WriteValidationReport(const std::string& dir, const std::string& vehicle_path,
                                   const ValidationReport& rep, const VehicleFile& vehicle) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 && ::mkdir(dir.c_str(), 0777) != 0)
    throw Error(dir, "cannot create the report folder");
  const std::string figures_dir = dir + "/figures";
  if (::stat(figures_dir.c_str(), &st) != 0 && ::mkdir(figures_dir.c_str(), 0777) != 0)
    throw Error(figures_dir, "cannot create the report's figures folder");
  ReportResult out;
  out.index = dir + "/index.html";
  ReportPage page("Validation of " + vehicle_path);
  const Figures plot(figures_dir, &page, &out);
  WriteVerdict(page, vehicle_path, rep);
  std::vector<double> freq;
  for (int i = 0; i <= 120; ++i) freq.push_back(0.05 * std::pow(10.0, 2.4 * i / 120.0));  // 0.05 .. 12.6 Hz
  for (std::size_t i = 0; i < rep.models.size(); ++i) {
    const ModelValidation& m = rep.models[i];
    const std::string id = fmt::format("m{}", i + 1);
    page.Section(fmt::format("{} ({}) on {}", m.model, m.equation, m.log));
    WriteModelSummary(page, m);
    page.Subsection(m.model + ": in time");
    PlotFitAndResiduals(m, id, plot);
    PlotStep(page, m, id, plot);
    page.Subsection(m.model + ": in frequency");
    PlotInputSpectrum(page, m, id, plot);
    PlotBode(m, id, freq, plot);
    PlotFlightResponse(page, m, id, plot);
  }
  if (!rep.full.empty()) page.Section("Full model");
  for (std::size_t j = 0; j < rep.full.size(); ++j) WriteFullModelSection(page, rep.full[j], j, plot);
  page.Section("How to read this page");
  page.Html(
      "<p>See docs/validation.md. Fit is 100 (1 - |y - y&#770;| / |y - mean y|). The figures for papers, "
      "drawn by gnuplot, are in <code>figures/</code> (SVG and PNG, with the numbers in .dat and the script "
      "in .gp to edit and re-run).</p>\n");
  if (!out.plotted) {
    page.Html("<p class=\"short\">The figures in figures/ are not drawn: " + Html(out.message) + ".</p>\n");
  }
  page.Html("<p>Vehicle file format: " +
            Html(vehicle.root["format"] ? vehicle.root["format"].Scalar() : "crossid-params/1") +
            ". Written by crossid validate.</p>\n");
  WriteIntoFolderAtomically(dir, "index.html", page.Render());
  return out;
}

}  // namespace crossid
