#include "report/view.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dataset/channels.h"
#include "dataset/summary.h"
#include "preprocess/signal.h"
#include "report/page.h"

namespace crossid {
namespace {

std::string UnitOf(const std::string& name) {
  const std::string_view u = ChannelUnit(name);
  return u.empty() ? std::string("?") : std::string(u);
}

// The channel's longest stretch of finite samples (a spectrum needs one without gaps).
std::pair<std::size_t, std::size_t> LongestFinite(std::span<const double> v) {
  std::size_t best_a = 0, best_b = 0, a = 0;
  for (std::size_t k = 0; k <= v.size(); ++k) {
    if (k == v.size() || !std::isfinite(v[k])) {
      if (k - a > best_b - best_a) best_a = a, best_b = k;
      a = k + 1;
    }
  }
  return {best_a, best_b};
}

std::size_t SpectrumSegment(std::size_t n) {
  std::size_t s = 64;
  while (s * 2 <= n / 4 && s < 8192) s *= 2;  // at least 8 half-overlapping segments when there are
  return std::min(s, n);
}

}  // namespace

LogViewResult WriteLogView(const std::string& dir, const std::string& path, const Dataset& log,
                           const LogViewOptions& o) {
  if (log.size() < 2) throw Error(path, "the log has fewer than two samples: nothing to view");
  LogViewResult out;
  std::vector<std::string> wanted = o.channels;
  if (wanted.empty()) {
    for (const Channel& c : log.channels()) {
      if (wanted.size() < o.max_channels)
        wanted.push_back(c.name);
      else
        out.left.push_back(c.name);
    }
  }
  for (const std::string& c : wanted) {
    if (!log.Has(c)) throw Error(path, "no channel " + c);
  }
  const Samples& t = log.t();
  const double fs = log.NominalRate();
  // Channels of one unit share panels, in the order the units first appear.
  std::vector<std::string> units;
  std::map<std::string, std::vector<std::string>> by_unit;
  for (const std::string& c : wanted) {
    const Samples& v = log.Get(c);
    if (std::none_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); })) {
      out.silent.push_back(c);
      continue;
    }
    const std::string u = UnitOf(c);
    if (!by_unit.count(u)) units.push_back(u);
    by_unit[u].push_back(c);
    out.shown.push_back(c);
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir, "cannot create the folder: " + ec.message());
  ReportPage page("Log " + path);
  page.Section("The log");
  page.Html(fmt::format(
      "<p><code>{}</code>: {} samples over {:.3f} s ({:.3f} to {:.3f} s), {:.6g} Hz, {} channels.</p>\n",
      HtmlEscape(path), log.size(), log.Duration(), t.front(), t.back(), fs, log.channels().size()));
  ReportTable ct;
  ct.columns = {{"channel", "", true}, {"unit", "", true}, {"min"}, {"max"}, {"mean"}, {"std"},
                {"finite", "%"}};
  for (const Channel& c : log.channels()) {
    const ChannelSummary m = Summarise(c.values);
    const auto num = [](double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string("-"); };
    ct.rows.push_back(
        {HtmlEscape(c.name), HtmlEscape(UnitOf(c.name)), num(m.min), num(m.max), num(m.mean), num(m.std),
         fmt::format("{:.1f}", 100.0 * static_cast<double>(m.finite) / static_cast<double>(log.size()))});
  }
  page.Table(ct);
  if (!out.left.empty()) {
    std::string names;
    for (const auto& c : out.left) names += (names.empty() ? "" : " ") + c;
    page.Text(fmt::format("{} more channels are not drawn (give them as CHANNELS to see them): {}.",
                          out.left.size(), names));
  }
  if (!out.silent.empty()) {
    std::string names;
    for (const auto& c : out.silent) names += (names.empty() ? "" : " ") + c;
    page.Text("Without a finite sample, not drawn: " + names + ".");
  }
  if (!log.metadata().empty()) {
    // What the log says of itself: the firmware, its loop's rates, PIDs and filters as imported.
    page.Subsection("What the log says of itself");
    ReportTable mt;
    mt.columns = {{"key", "", true}, {"value", "", true}};
    for (const auto& [k, v] : log.metadata().entries()) mt.rows.push_back({HtmlEscape(k), HtmlEscape(v)});
    page.Table(mt);
  }
  if (out.shown.empty()) {
    page.Text("No channel to draw.");
  } else {
    page.Section("Channels over time");
    Figure f;
    f.name = "channels";
    f.title = "the channels over time (zoom one panel: every panel follows)";
    f.xlabel = "time (s)";
    f.link = "time:" + path;
    int color = 1;
    for (const std::string& u : units) {
      const std::vector<std::string>& cs = by_unit[u];
      for (std::size_t a = 0; a < cs.size(); a += static_cast<std::size_t>(o.per_panel)) {
        PlotPanel p;
        std::string label;
        for (std::size_t k = a; k < std::min(cs.size(), a + static_cast<std::size_t>(o.per_panel)); ++k) {
          p.series.push_back(
              {cs[k], t.ToVector(), log.Get(cs[k]).ToVector(), {}, "lines", color++ % 6 + 1, 1.2});
          label += (label.empty() ? "" : ", ") + cs[k];
        }
        p.ylabel = label + " (" + u + ")";
        f.panels.push_back(std::move(p));
      }
    }
    page.Plot(f);
    page.Section("Spectra");
    page.Text(fmt::format(
        "Power spectral density of each channel (Welch, Hann windows, half overlapping, on its longest "
        "stretch "
        "without gaps; mean removed), up to the Nyquist frequency {:.6g} Hz: where the flight's motion, the "
        "excitation and the noise lie (a gyro's motor-noise peaks are what its filters must remove).",
        fs / 2));
    Figure s;
    s.name = "spectra";
    s.title = "power spectral densities";
    s.xlabel = "frequency (Hz)";
    s.logx = true;
    color = 1;
    for (const std::string& u : units) {
      const std::vector<std::string>& cs = by_unit[u];
      for (std::size_t a = 0; a < cs.size(); a += static_cast<std::size_t>(o.per_panel)) {
        PlotPanel p;
        p.logy = true;
        std::string label;
        for (std::size_t k = a; k < std::min(cs.size(), a + static_cast<std::size_t>(o.per_panel)); ++k) {
          const Samples& v = log.Get(cs[k]);
          const auto [i0, i1] = LongestFinite(v);
          const int col = color++;  // the channel's colour over time
          if (i1 - i0 < 16) continue;
          std::vector<double> x(v.begin() + static_cast<std::ptrdiff_t>(i0),
                                v.begin() + static_cast<std::ptrdiff_t>(i1));
          double mean = 0;
          for (double q : x) mean += q;
          mean /= static_cast<double>(x.size());
          for (double& q : x) q -= mean;
          const Spectrum sp = WelchSpectrum(x, fs, SpectrumSegment(x.size()));
          std::vector<double> fx(sp.freq_hz.begin() + 1, sp.freq_hz.end()),
              py(sp.psd.begin() + 1, sp.psd.end());
          // 240 dB below the peak at most: a log axis has room for what matters (and none for 0).
          const double floor = 1e-24 * std::max(1e-300, *std::max_element(py.begin(), py.end()));
          for (double& q : py) q = std::max(q, floor);
          p.series.push_back({cs[k], fx, py, {}, "lines", col % 6 + 1, 1.2});
          label += (label.empty() ? "" : ", ") + cs[k];
        }
        if (p.series.empty()) continue;
        p.ylabel = "PSD of " + label + " (" + u + "^2/Hz)";
        s.panels.push_back(std::move(p));
      }
    }
    if (!s.panels.empty()) page.Plot(s);
  }
  out.index = (std::filesystem::path(dir) / "index.html").string();
  WriteIntoFolderAtomically(dir, "index.html", page.Render());
  return out;
}

}  // namespace crossid
