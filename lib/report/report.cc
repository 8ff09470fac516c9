#include "report/report.h"

#include <fmt/format.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <random>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "frequency/response.h"
#include "preprocess/signal.h"

namespace crossid {
namespace {

using cd = std::complex<double>;

}  // namespace

std::string HtmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

std::string HtmlPageHead(const std::string& title) {
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + HtmlEscape(title) +
         "</title>\n"
         "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px "
         "8px;text-align:right}"
         "th{background:#f4f4f4}td.l,th.l{text-align:left}.pass{color:#2a7d2a;font-weight:bold}"
         ".short{color:#c0392b;font-weight:bold}figure{margin:1em 0}figure img{width:100%;border:1px solid "
         "#eee}"
         "figcaption{font-size:90%;color:#555}code{background:#f6f6f6;padding:1px "
         "3px}</style></head><body>\n";
}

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

bool PlotFrequencyResponse(
    const std::string& dir, const std::string& name, const std::string& title,
    const FrequencyResponseEstimate& r,
    const std::vector<std::pair<std::string, std::vector<std::complex<double>>>>& models,
    double min_coherence, std::string* message) {
  Figure f;
  f.name = name;
  f.title = title;
  f.xlabel = "frequency (Hz)";
  f.logx = true;
  const std::vector<double> mag = r.MagnitudeDb(), phase = r.PhaseDegUnwrapped(), edb = r.RandomErrorDb(),
                            edeg = r.RandomErrorDeg();
  std::vector<double> x, m, p, mlo, mhi, plo, phi, coh;
  for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
    if (!(r.freq_hz[k] > 0) || !std::isfinite(mag[k])) continue;  // a log axis: no DC
    x.push_back(r.freq_hz[k]);
    m.push_back(mag[k]);
    p.push_back(phase[k]);
    mlo.push_back(mag[k] - edb[k]);
    mhi.push_back(mag[k] + edb[k]);
    plo.push_back(phase[k] - edeg[k]);
    phi.push_back(phase[k] + edeg[k]);
    coh.push_back(r.coherence[k]);
  }
  if (x.size() < 2) {
    if (message) *message = "fewer than two frequencies to plot";
    return false;
  }
  PlotPanel pm{"|H| (dB)", {}, {}, false}, pp{"phase (deg)", {}, {}, false},
      pc{"coherence", {}, {min_coherence}, false};
  pm.series.push_back({"random error", x, mlo, mhi, "lines", 5, 1.0});
  pm.series.push_back({"flights", x, m, {}, "lines", 1, 1.5});
  pp.series.push_back({"random error", x, plo, phi, "lines", 5, 1.0});
  pp.series.push_back({"flights", x, p, {}, "lines", 1, 1.5});
  int color = 2;
  for (const auto& [label, h] : models) {
    std::vector<double> hm, hp;
    double last = 0;
    for (std::size_t k = 0; k < r.freq_hz.size(); ++k) {
      if (!(r.freq_hz[k] > 0) || !std::isfinite(mag[k])) continue;
      hm.push_back(20 * std::log10(std::abs(h[k])));
      // Unwrapped, and placed on the flights' branch at the first frequency.
      double a = std::arg(h[k]) * 180 / std::numbers::pi;
      if (hp.empty()) {
        a += 360 * std::round((p.front() - a) / 360);
      } else {
        a += 360 * std::round((last - a) / 360);
      }
      last = a;
      hp.push_back(a);
    }
    pm.series.push_back({label, x, hm, {}, "lines", color, 1.5});
    pp.series.push_back({label, x, hp, {}, "lines", color, 1.5});
    ++color;
  }
  pc.series.push_back({"gamma^2", x, coh, {}, "lines", 3, 1.5});
  f.panels = {pm, pp, pc};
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
      s.x = log.t();
      s.y = log.Get(c);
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
  return WriteFigure(dir, f, message);
}

namespace {

// The figures of one report, written beside its page; a figure gnuplot could not draw leaves the
// report's `plotted` false with why.
class Figures {
 public:
  Figures(const std::string& dir, ReportResult* out) : dir_(dir), out_(out) {}
  void operator()(const Figure& f) const {
    std::string msg;
    if (!WriteFigure(dir_, f, &msg)) {
      out_->plotted = false;
      out_->message = msg;
    }
    out_->figures.push_back(f.name);
  }
  const std::string& dir() const { return dir_; }
  ReportResult* out() const { return out_; }

 private:
  const std::string& dir_;
  ReportResult* out_;
};

// The page's head, style and the verdict's summary.
void WriteHead(std::ostringstream& h, const std::string& vehicle_path, const ValidationReport& rep,
               const ReportResult& out) {
  h << HtmlPageHead("crossid validation");
  h << "<h1>Validation of " << Html(vehicle_path) << "</h1>\n";
  h << "<p>Verdict: "
    << (rep.pass ? "<span class=\"pass\">every model passes</span>"
                 : "<span class=\"short\">"
                   "at least one model falls short</span>")
    << ". Each model is simulated on the recorded input from an estimated initial state (MATLAB "
       "<code>compare</code>) "
       "and judged by its fit (NRMSE) and its largest error against the thesis's limits (section 3.5: body "
       "rates "
       "within &plusmn;1 rad/s, accelerations within &plusmn;5 m/s&sup2;; angles within a few "
       "degrees).</p>\n";
  if (!out.plotted || !GnuplotAvailable()) {
    h << "<p class=\"short\">gnuplot is not installed: the figures' numbers and scripts are written, not the "
         "pictures (apt-get install gnuplot-nox).</p>\n";
  }
}

// The verdict table: every model and full-model check, with why one falls short.
void WriteVerdictTable(std::ostringstream& h, const ValidationReport& rep) {
  h << "<h2>Verdict</h2>\n<p>A model passes within the error limits when its residuals do not depend on "
       "the input beyond the bar (the share of the output's spread the model misses), at the tests' "
       "confidence; the fit the sensor noise allows is shown beside the fit obtained.</p>\n"
       "<table><tr><th class=\"l\">model</th><th class=\"l\">log</th><th>window "
       "(s)</th><th>fit %</th><th>attainable %</th><th>model error %</th>"
       "<th>RMSE</th><th>max error</th><th>limit</th><th>residuals white</th><th>independent of input</th>"
       "<th class=\"l\">verdict</th></tr>\n";
  for (const auto& m : rep.models) {
    h << fmt::format(
        "<tr><td class=\"l\">{}{}</td><td "
        "class=\"l\">{}</td><td>{:.1f}-{:.1f}</td><td>{:.1f}</td><td>{:.1f}</td>"
        "<td>{:.1f}</td><td>{:.3g} {}</td>"
        "<td>{:.3g}</td><td>{:.3g}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>\n",
        Html(m.model), m.holdout ? " (holdout)" : "", Html(m.log), m.t0, m.t1, m.fit,
        m.residuals.attainable_fit, m.residuals.model_error_percent, m.rmse, m.unit, m.max_error, m.limit,
        m.residuals.white ? "yes" : "no", m.residuals.independent ? "yes" : "no",
        m.pass ? "<span class=\"pass\">passes</span>"
               : "<span class=\"short\">falls short</span>: " + Html([&] {
                   std::string r;
                   for (const auto& x : m.reasons) r += (r.empty() ? "" : "; ") + x;
                   return r;
                 }()));
  }
  for (const auto& f : rep.full) {
    h << fmt::format(
        "<tr><td class=\"l\">full model (gyro {})</td><td "
        "class=\"l\">{}</td><td></td><td></td><td></td><td></td>"
        "<td></td><td></td><td></td><td class=\"l\">{}</td></tr>\n",
        f.mode, Html(f.log),
        f.pass ? "<span class=\"pass\">passes</span>"
               : "<span class=\"short\">falls short</span>: " + Html(f.reasons.front()));
  }
  h << "</table>\n";
  for (const auto& n : rep.notes) h << "<p>" << Html(n) << "</p>\n";
}

// A model's parameters with their uncertainties, and its residuals' statistics.
void WriteModelSummary(std::ostringstream& h, const ModelValidation& m) {
  h << "<h2>" << Html(m.model) << " (" << Html(m.equation) << ") on " << Html(m.log) << "</h2>\n";
  // How it was simulated (through the log's controller, validate --closed-loop) and the stretches left in.
  for (const std::string& n : m.notes) h << "<p>" << Html(n) << "</p>\n";
  h << "<table><tr><th class=\"l\">parameter</th><th class=\"l\">unit</th><th>value</th><th>std</th>"
       "<th>relative</th></tr>\n";
  const std::vector<ParameterInfo> declared = DeclaredParameters(m.estimate);
  const std::vector<double> values = ParameterValues(m.estimate), stds = ParameterValues(m.estimate_std);
  for (std::size_t k = 0; k < declared.size(); ++k) {
    const double sd = stds[k];
    // A relative std exists only for a non-zero value (a delay of 0 has none: issue 31 found a
    // 300-digit number there).
    const bool relative = std::isfinite(sd) && values[k] != 0 && std::abs(sd / values[k]) < 1e6;
    h << fmt::format(
        "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{:.6g}</td><td>{}</td><td>{}</td></tr>\n",
        Html(std::string(declared[k].name)), Html(std::string(declared[k].unit)), values[k],
        std::isfinite(sd) ? fmt::format("{:.3g}", sd) : "-",
        relative ? fmt::format("{:.1f} %", 100 * sd / std::abs(values[k])) : "-");
  }
  h << "</table>\n";
  h << fmt::format(
      "<p>Noise {:.3g} {} (an AR({}) model of the residual), fit {:.1f} % of an attainable {:.1f} %, the "
      "model "
      "missing {:.1f} % of the output's spread (bar {:g} %; dependence F = {:.3g}, p = {:.2g}; whiteness "
      "Ljung-Box Q = {:.3g}, p = {:.2g}; confidence {:g} %).</p>\n",
      m.residuals.noise_std, Html(m.unit), m.residuals.noise.order(), m.fit, m.residuals.attainable_fit,
      m.residuals.model_error_percent, m.residuals.max_model_error, m.residuals.dependence_f,
      m.residuals.dependence_p, m.residuals.whiteness_q, m.residuals.whiteness_p,
      100 * m.residuals.confidence);
  h << "<p>Residual tests: " << Html(m.residuals.reading) << ".</p>\n";
}

// Measured against simulated, the residual with its limit, the residual correlations.
void PlotFitAndResiduals(const ModelValidation& m, const std::string& id, const Figures& plot) {
  Figure fit;
  fit.name = id + "_fit";
  fit.title = m.model + ": measured and simulated";
  fit.xlabel = "time (s)";
  PlotPanel p1;
  p1.ylabel = m.output_name + " (" + m.unit + ")";
  p1.series.push_back({"measured", m.t, m.y, {}, "lines", 5, 1.2});
  p1.series.push_back({"simulated", m.t, m.yhat, {}, "lines", 2, 1.5});
  PlotPanel p2;
  p2.ylabel = m.input_name + " (input)";
  p2.series.push_back({m.input_name, m.t, m.u, {}, "lines", 3, 1.0});
  fit.panels = {p1, p2};
  plot(fit);
  Figure res;
  res.name = id + "_residuals";
  res.title = m.model + ": residual (measured - simulated) and its limit";
  res.xlabel = "time (s)";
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
  pc.ylabel = "cross-corr. e, " + m.input_name + " (prewhitened)";
  pc.series.push_back(
      {"independence (lag > 0: past input)", lc, m.residuals.crosscorr, {}, "impulses", 3, 3});
  pc.hlines = {m.residuals.band, -m.residuals.band};
  corr.panels = {pa, pc};
  plot(corr);
}

// The input's spectrum: where the flight excited the model.
void PlotInputSpectrum(std::ostringstream& h, const ModelValidation& m, const std::string& id,
                       const Figures& plot) {
  if (m.u.size() >= 64) {
    const double fs = 1.0 / ((m.t.back() - m.t.front()) / static_cast<double>(m.t.size() - 1));
    const Spectrum sp = WelchSpectrum(m.u, fs, std::min<std::size_t>(512, m.u.size()));
    Figure spec;
    spec.name = id + "_input_spectrum";
    spec.title = fmt::format("{}: input spectrum ({} holds 95 % of its power in {:.2f}-{:.2f} Hz)", m.model,
                             m.input_name, sp.band_lo_hz, sp.band_hi_hz);
    spec.xlabel = "frequency (Hz)";
    PlotPanel ps;
    ps.ylabel = "PSD (1/Hz)";
    ps.logy = true;
    std::vector<double> fx(sp.freq_hz.begin() + 1, sp.freq_hz.end()), py(sp.psd.begin() + 1, sp.psd.end());
    for (double& v : py) v = std::max(v, 1e-16);
    ps.series.push_back({"Welch PSD", fx, py, {}, "lines", 1, 1.5});
    spec.panels = {ps};
    plot(spec);
    h << fmt::format("<p>Excitation: 95 % of the input's power lies in {:.2f}-{:.2f} Hz.</p>\n",
                     sp.band_lo_hz, sp.band_hi_hz);
  }
}

// The model's Bode plot with its parameters' uncertainty band (not the yaw model's, whose input is
// two signals).
void PlotBode(const ModelValidation& m, const std::string& id, const std::vector<double>& freq,
              const Figures& plot) {
  if (m.model != "yaw") {
    const Bode b = ModelBode(m.estimate, m.estimate_std, freq);
    Figure bode;
    bode.name = id + "_bode";
    bode.title = m.model + ": Bode plot with the 90 % band of its parameters' uncertainty";
    bode.xlabel = "frequency (Hz)";
    bode.logx = true;
    PlotPanel pm, pp;
    pm.ylabel = "magnitude (dB)";
    pm.series.push_back({"uncertainty (5-95 %)", freq, b.mag_lo, b.mag_hi, "lines", 1, 1});
    pm.series.push_back({"identified", freq, b.mag_db, {}, "lines", 1, 2});
    pp.ylabel = "phase (deg)";
    pp.series.push_back({"uncertainty (5-95 %)", freq, b.phase_lo, b.phase_hi, "lines", 2, 1});
    pp.series.push_back({"identified", freq, b.phase_deg, {}, "lines", 2, 2});
    bode.panels = {pm, pp};
    plot(bode);
  }
}

// The flight's own frequency response (composite, with coherence and random-error bands),
void PlotFlightResponse(std::ostringstream& h, const ModelValidation& m, const std::string& id,
                        const Figures& plot) {
  const std::string& dir = plot.dir();
  ReportResult& out = *plot.out();
  // the identified model drawn over it: the frequency-domain view of the same check. The yaw
  // model's is its motors' response conditioned on its second input, p q (as its fit's).
  const bool two_inputs = !m.w.empty();
  if (m.u.size() >= 160 && m.u.size() == m.y.size() && (!two_inputs || m.w.size() == m.u.size())) {
    const double fs = 1.0 / ((m.t.back() - m.t.front()) / static_cast<double>(m.t.size() - 1));
    try {
      const FrequencyResponseEstimate r =
          two_inputs ? CompositeTwoInputResponse({{m.u, m.w, m.y}}, fs, {}).Response(0)
                     : CompositeFrequencyResponse({{m.u, m.y}}, fs, {});
      std::vector<std::complex<double>> hm;
      for (double f : r.freq_hz) hm.push_back(FrequencyResponse(m.estimate, 2 * std::numbers::pi * f));
      std::string msg;
      if (!PlotFrequencyResponse(
              dir, id + "_frf",
              fmt::format("{}: {} -> {} on {}, and the model", m.model, m.input_name, m.output_name, m.log),
              r, {{"identified", hm}}, 0.6, &msg)) {
        out.plotted = false;
        out.message = msg;
      }
      out.figures.push_back(id + "_frf");
    } catch (const Error& e) {
      h << "<p>No frequency response of this flight: " << Html(e.what()) << ".</p>\n";
    }
  }
}

// One model's section: its summary, its figures, and the list of them.
void WriteModelSection(std::ostringstream& h, const ModelValidation& m, std::size_t i,
                       const std::vector<double>& freq, const Figures& plot) {
  const std::string id = fmt::format("m{}", i + 1);
  WriteModelSummary(h, m);
  PlotFitAndResiduals(m, id, plot);
  PlotInputSpectrum(h, m, id, plot);
  PlotBode(m, id, freq, plot);
  PlotFlightResponse(h, m, id, plot);
  const ReportResult& out = *plot.out();
  for (const char* kind : {"_fit", "_residuals", "_correlation", "_input_spectrum", "_bode", "_frf"}) {
    const std::string stem = id + kind;
    if (std::find(out.figures.begin(), out.figures.end(), stem) == out.figures.end()) continue;
    h << "<figure><a href=\"" << stem << ".png\"><img src=\"" << stem << ".svg\" alt=\"" << stem
      << "\"></a><figcaption>" << stem
      << ".svg (also .png; numbers in .dat, script in .gp)</figcaption></figure>\n";
  }
}

// A full-model check's section (Figures 3.32-3.35).
void WriteFullModelSection(std::ostringstream& h, const FullModelCheck& f, std::size_t j,
                           const Figures& plot) {
  const std::string id = fmt::format("full{}", j + 1);
  h << "<h2>Full model on " << Html(f.log) << " (gyro " << f.mode << " mode; Figures 3.32-3.35)</h2>\n";
  h << "<table><tr><th class=\"l\">channel</th><th>RMSE</th><th>max error</th><th>limit</th></tr>\n";
  for (std::size_t c = 0; c < f.channels.size(); ++c) {
    h << fmt::format("<tr><td class=\"l\">{}</td><td>{:.3g}</td><td>{:.3g}</td><td>{:.3g}</td></tr>\n",
                     f.channels[c], f.rmse[c], f.max_error[c], f.limit[c]);
  }
  h << "</table>\n";
  Figure fig;
  fig.name = id;
  fig.title = "gyro-in-the-loop plant on the recorded sticks: measured and predicted";
  fig.xlabel = "time (s)";
  for (std::size_t c = 0; c < f.channels.size(); ++c) {
    PlotPanel p;
    p.ylabel = f.channels[c] + (c < 3 ? " (rad/s)" : " (m/s^2)");
    p.series.push_back({"measured", f.t, f.measured[c], {}, "lines", 5, 1});
    p.series.push_back({"predicted", f.t, f.predicted[c], {}, "lines", 2, 1.3});
    fig.panels.push_back(p);
  }
  plot(fig);
  h << "<figure><a href=\"" << id << ".png\"><img src=\"" << id << ".svg\" alt=\"" << id
    << "\"></a></figure>\n";
}

}  // namespace

ReportResult WriteValidationReport(const std::string& dir, const std::string& vehicle_path,
                                   const ValidationReport& rep, const VehicleFile& vehicle) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 && ::mkdir(dir.c_str(), 0777) != 0)
    throw Error(dir, "cannot create the report folder");
  ReportResult out;
  out.index = dir + "/index.html";
  const Figures plot(dir, &out);
  std::ostringstream h;
  WriteHead(h, vehicle_path, rep, out);
  WriteVerdictTable(h, rep);
  std::vector<double> freq;
  for (int i = 0; i <= 120; ++i) freq.push_back(0.05 * std::pow(10.0, 2.4 * i / 120.0));  // 0.05 .. 12.6 Hz
  for (std::size_t i = 0; i < rep.models.size(); ++i) WriteModelSection(h, rep.models[i], i, freq, plot);
  for (std::size_t j = 0; j < rep.full.size(); ++j) WriteFullModelSection(h, rep.full[j], j, plot);
  h << "<h2>How to read this page</h2><p>See docs/validation.md. Fit is 100 (1 - |y - y&#770;| / |y - mean "
       "y|); the "
       "residual correlations should stay inside the dashed 99 % bands: outside in the autocorrelation means "
       "dynamics the model lacks, in the cross-correlation at small positive lags a wrong delay, at negative "
       "lags "
       "feedback.</p>\n";
  h << "<p>Vehicle file format: "
    << Html(vehicle.root["format"] ? vehicle.root["format"].Scalar() : "crossid-params/1")
    << ". Written by crossid validate.</p>\n</body></html>\n";
  WriteFileAtomically(out.index, h.str());
  return out;
}

}  // namespace crossid
