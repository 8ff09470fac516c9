#include "report/plot.h"

#include <fmt/format.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "report/envelope.h"

namespace crossid {
namespace {

const char* kColors[] = {"#1f77b4", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#7f7f7f", "#9467bd"};

std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string GnuString(const std::string& s) {  // a gnuplot double-quoted string
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

bool GnuplotAvailable() { return std::system("gnuplot --version >/dev/null 2>&1") == 0; }

std::vector<XSpan> LowCoherenceSpans(const std::vector<double>& f, const std::vector<double>& coh,
                                     double min_coherence) {
  std::vector<XSpan> spans;
  const std::size_t n = std::min(f.size(), coh.size());
  for (std::size_t k = 0; k < n; ++k) {
    if (!(coh[k] < min_coherence)) continue;
    // Halfway to the neighbours (geometrically: the axes are logarithmic).
    auto mid = [&](std::size_t a, std::size_t b) {
      return f[a] > 0 && f[b] > 0 ? std::sqrt(f[a] * f[b]) : 0.5 * (f[a] + f[b]);
    };
    const double lo = k > 0 ? mid(k - 1, k) : f[k], hi = k + 1 < n ? mid(k, k + 1) : f[k];
    if (!spans.empty() && spans.back().hi >= lo) {
      spans.back().hi = hi;
    } else {
      spans.push_back({lo, hi, XSpan::kLowCoherence});
    }
  }
  return spans;
}

bool WriteFigure(const std::string& dir, const Figure& f, std::string* message) {
  // The numbers: one block per series (gnuplot's "index").
  std::string dat;
  int block = 0;
  std::vector<std::vector<int>> index(f.panels.size());
  for (std::size_t p = 0; p < f.panels.size(); ++p) {
    for (const PlotSeries& full : f.panels[p].series) {
      dat += fmt::format("# {} ({})\n", full.title, f.panels[p].ylabel);
      // A picture f.width pixels wide shows no more than the envelope of as many columns.
      std::size_t n = std::min(full.x.size(), full.y.size());
      if (!full.y_high.empty()) n = std::min(n, full.y_high.size());
      std::vector<std::span<const double>> cols{std::span<const double>(full.y).first(n)};
      if (!full.y_high.empty()) cols.push_back(std::span<const double>(full.y_high).first(n));
      const bool impulses = full.style == "impulses";
      const EnvelopeTable s = MinMaxEnvelope(std::span<const double>(full.x).first(n), cols,
                                             impulses ? 0 : static_cast<std::size_t>(f.width));
      for (std::size_t k = 0; k < s.x.size(); ++k) {
        if (!std::isfinite(s.x[k])) continue;
        dat += FormatDouble(s.x[k]) + " " +
               (std::isfinite(s.y[0][k]) ? FormatDouble(s.y[0][k]) : std::string("NaN"));
        if (s.y.size() > 1) {
          dat += ' ';  // (not " " + string: GCC 12's -Wrestrict misfires on it, GCC bug 105329)
          dat += FormatDouble(s.y[1][k]);
        }
        dat += '\n';
      }
      dat += "\n\n";
      index[p].push_back(block++);
    }
  }
  WriteIntoFolderAtomically(dir, f.name + ".dat", dat);
  const int h = f.height ? f.height : static_cast<int>(300 * f.panels.size() + 60);
  std::ostringstream gp;
  gp << "# " << f.title << ": edit and re-run with  gnuplot " << f.name << ".gp\n";
  gp << "set datafile missing 'NaN'\n";
  gp << "set grid lc rgb '#dddddd'\nset key outside right top box opaque\nset border lw 1\nset autoscale "
        "xfix\n";
  if (f.logx) gp << "set logscale x\n";
  int object = 1;
  for (const XSpan& sp : f.spans) {
    gp << "set object " << object++ << " rect from first " << FormatDouble(sp.lo) << ", graph 0 to first "
       << FormatDouble(sp.hi) << ", graph 1 behind fc rgb '"
       << (sp.kind == XSpan::kFitted ? "#e3eefa" : "#e6e6e6") << "' fs solid noborder\n";
  }
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 0)
      gp << "set terminal svg size " << f.width << "," << h
         << " dynamic noenhanced font 'Sans,12' background '#ffffff'\n"
         << "set output '" << f.name << ".svg'\n";
    else
      gp << "set terminal pngcairo size " << f.width << "," << h
         << " noenhanced font 'Sans,10' background '#ffffff'\n"
         << "set output '" << f.name << ".png'\n";
    gp << "set multiplot layout " << f.panels.size() << ",1 title " << GnuString(f.title) << "\n";
    for (std::size_t p = 0; p < f.panels.size(); ++p) {
      const PlotPanel& pn = f.panels[p];
      gp << "set ylabel " << GnuString(pn.ylabel) << "\n";
      gp << (p + 1 == f.panels.size() ? "set xlabel " + GnuString(f.xlabel) : std::string("unset xlabel"))
         << "\n";
      gp << (pn.logy ? "set logscale y\n" : "unset logscale y\n");
      gp << "unset arrow\n";
      int a = 1;
      for (double v : pn.hlines) {
        gp << "set arrow " << a++ << " from graph 0, first " << FormatDouble(v) << " to graph 1, first "
           << FormatDouble(v) << " nohead dt 2 lc rgb '#d62728' lw 1.2\n";
      }
      gp << "plot ";
      for (std::size_t s = 0; s < pn.series.size(); ++s) {
        const PlotSeries& ps = pn.series[s];
        const char* color = kColors[std::clamp(ps.color, 0, 6)];
        if (s) gp << ", \\\n     ";
        gp << "'" << f.name << ".dat' index " << index[p][s];
        if (!ps.y_high.empty()) {
          gp << " using 1:2:3 with filledcurves fc rgb '" << color << "' fs transparent solid 0.25 noborder";
        } else {
          gp << " using 1:2 with " << ps.style << " lc rgb '" << color << "' lw " << ps.width;
        }
        gp << " title " << GnuString(ps.title);
      }
      gp << "\n";
    }
    gp << "unset multiplot\n";
  }
  WriteIntoFolderAtomically(dir, f.name + ".gp", gp.str());
  if (!GnuplotAvailable()) {
    if (message)
      *message =
          "gnuplot is not installed (apt-get install gnuplot-nox): the figures' .dat and .gp are written";
    return false;
  }
  const std::string cmd = "cd " + Quote(dir) + " && gnuplot " + Quote(f.name + ".gp") + " >/dev/null 2>" +
                          Quote(f.name + ".gnuplot-errors.txt");
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    if (message)
      *message = fmt::format("gnuplot failed on {}/{}.gp (see {}.gnuplot-errors.txt)", dir, f.name, f.name);
    return false;
  }
  std::remove((dir + "/" + f.name + ".gnuplot-errors.txt").c_str());
  return true;
}

}  // namespace crossid
