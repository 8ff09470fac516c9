// An interactive report page: one self-contained index.html (it opens offline from its file) with
// a header naming the version, command line and date, a table of contents, sections, tables whose
// columns carry their units, and figures drawn in the browser by uPlot (MIT, embedded): zoom by
// dragging or Ctrl+wheel, pan with Shift+drag, double-click to see everything, values under the
// cursor, series toggled from the legend, the time axes of one flight linked. A figure's series
// travel as min/max envelopes at a few resolutions (report/envelope.h), so a 1.2 M-sample log
// draws at once and the page stays a few MB; the Figure is the one gnuplot draws for papers.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "report/plot.h"

namespace crossid {

struct TableColumn {
  TableColumn(std::string n, std::string u = "", bool t = false)
      : name(std::move(n)), unit(std::move(u)), text(t) {}
  std::string name;
  std::string unit;   ///< shown as "name (unit)"; empty: a number without unit or a text
  bool text = false;  ///< left-aligned
};

struct ReportTable {
  std::vector<TableColumn> columns;
  std::vector<std::vector<std::string>> rows;  ///< cells as HTML (escape text with HtmlEscape)
};

class ReportPage {
 public:
  /// `title` heads the page; the command line (common/run_info.h), version and date are recorded.
  explicit ReportPage(std::string title);

  void Section(const std::string& title);     ///< an <h2> listed in the contents
  void Subsection(const std::string& title);  ///< an <h3> listed under the section
  void Text(const std::string& text);         ///< a paragraph (escaped)
  void Html(const std::string& html);         ///< as given
  void Table(const ReportTable& table);
  /// The figure, interactive, where it is called. Series whose x differs share the panel (joined).
  void Plot(const Figure& figure);

  int figures() const { return static_cast<int>(figures_.size()); }

  /// The whole page.
  std::string Render() const;

 private:
  struct Heading {
    int level;
    std::string id, title;
  };
  std::string title_, command_, version_, date_;
  std::vector<Heading> headings_;
  std::vector<std::string> parts_;    ///< body HTML in order
  std::vector<std::string> figures_;  ///< each figure's JSON
};

/// `s` with <, >, & and " escaped for an HTML page.
std::string HtmlEscape(const std::string& s);

}  // namespace crossid
