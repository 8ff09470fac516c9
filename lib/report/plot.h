// Figures drawn by gnuplot: each figure is written as NAME.dat (the numbers), NAME.gp (the
// script, which a user can edit and re-run with `gnuplot NAME.gp`) and, when gnuplot is
// installed, NAME.svg and NAME.png.
#pragma once

#include <string>
#include <vector>

namespace crossid {

struct PlotSeries {
  std::string title;
  std::vector<double> x, y;
  std::vector<double> y_high;   ///< when set: a shaded band from y to y_high
  std::string style = "lines";  ///< gnuplot style: lines, points, impulses, steps
  int color = 1;                ///< 1 blue, 2 orange, 3 green, 4 red, 5 grey
  double width = 1.5;
};

struct PlotPanel {
  std::string ylabel;
  std::vector<PlotSeries> series;
  std::vector<double> hlines;  ///< dashed horizontal lines (limits, bands)
  bool logy = false;
};

/// A stretch of the x axis shaded across every panel: a band of low coherence (grey, as CIFER greys
/// gamma^2 < 0.6) or the band a model was fitted on (blue).
struct XSpan {
  double lo = 0, hi = 0;
  enum Kind { kLowCoherence, kFitted } kind = kLowCoherence;
};

struct Figure {
  std::string name;  ///< file stem
  std::string title;
  std::string xlabel;
  std::vector<PlotPanel> panels;  ///< stacked, sharing the x axis
  bool logx = false;
  int width = 960, height = 0;  ///< pixels; height 0: 300 per panel + 60
  std::vector<XSpan> spans;
  /// In an interactive page, figures with the same non-empty link share their x axis: zoom,
  /// pan and cursor move together (the time axes of one flight).
  std::string link;
  std::string caption;  ///< a sentence under the figure
};

/// True when `gnuplot` can be run.
bool GnuplotAvailable();

/// The low-coherence spans of a response: the stretches of `freq` between neighbours where
/// `coherence` is below `min_coherence` (each point's span reaches halfway to its neighbours').
std::vector<XSpan> LowCoherenceSpans(const std::vector<double>& freq, const std::vector<double>& coherence,
                                     double min_coherence);

/// Writes the figure into `dir` (which must exist). Series longer than two points per pixel are
/// drawn from their min/max envelope (report/envelope.h): the same picture from a .dat of a few
/// thousand lines. Returns true when gnuplot drew the SVG and
/// PNG; false (and `message` says why) when it could not, the .dat and .gp written anyway.
bool WriteFigure(const std::string& dir, const Figure& figure, std::string* message = nullptr);

}  // namespace crossid
