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

struct Figure {
  std::string name;  ///< file stem
  std::string title;
  std::string xlabel;
  std::vector<PlotPanel> panels;  ///< stacked, sharing the x axis
  bool logx = false;
  int width = 960, height = 0;  ///< pixels; height 0: 300 per panel + 60
};

/// True when `gnuplot` can be run.
bool GnuplotAvailable();

/// Writes the figure into `dir` (which must exist). Returns true when gnuplot drew the SVG and
/// PNG; false (and `message` says why) when it could not, the .dat and .gp written anyway.
bool WriteFigure(const std::string& dir, const Figure& figure, std::string* message = nullptr);

}  // namespace crossid
