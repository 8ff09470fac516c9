#include "report/page.h"

#include <fmt/format.h>

#include <algorithm>
#include <boost/archive/iterators/base64_from_binary.hpp>
#include <boost/archive/iterators/transform_width.hpp>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "common/run_info.h"
#include "report/envelope.h"

namespace crossid {
namespace report_assets {
extern const unsigned char kUplotJs[], kUplotCss[], kUplotLicense[], kPageJs[], kPageCss[];
extern const std::size_t kUplotJs_size, kUplotCss_size, kUplotLicense_size, kPageJs_size, kPageCss_size;
}  // namespace report_assets

namespace {

std::string Asset(const unsigned char* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

std::string Base64(const void* data, std::size_t bytes) {
  using namespace boost::archive::iterators;
  using It = base64_from_binary<transform_width<const char*, 6, 8>>;
  const char* p = static_cast<const char*>(data);
  std::string out(It(p), It(p + bytes));
  out.append((3 - bytes % 3) % 3, '=');
  return out;
}

std::string Floats(const std::vector<double>& v) {
  std::vector<float> f(v.size());
  std::transform(v.begin(), v.end(), f.begin(), [](double d) { return static_cast<float>(d); });
  return Base64(f.data(), f.size() * sizeof(float));
}

std::string Doubles(const std::vector<double>& v) { return Base64(v.data(), v.size() * sizeof(double)); }

// JSON inside a script element: no '<' (so no "</script" nor "<!--", which would end or change the
// element); in a JSON string "\u003c" is the same character.
std::string ScriptSafeJson(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    if (c == '<')
      o += "\\u003c";
    else
      o += c;
  }
  return o;
}

std::string Slug(int n) { return fmt::format("s{}", n); }

// The series of one figure grouped by their x: one table per distinct x, its columns the series'
// y (and band tops), shipped at the envelope's levels.
struct TableBuild {
  const std::vector<double>* x;
  std::vector<std::span<const double>> cols;
};

int TableOf(std::vector<TableBuild>& tables, const std::vector<double>& x) {
  for (std::size_t t = 0; t < tables.size(); ++t) {
    const std::vector<double>& o = *tables[t].x;
    if (o.size() == x.size() &&
        (o.empty() || std::memcmp(o.data(), x.data(), x.size() * sizeof(double)) == 0))
      return static_cast<int>(t);
  }
  tables.push_back({&x, {}});
  return static_cast<int>(tables.size() - 1);
}

}  // namespace

std::string HtmlEscape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

ReportPage::ReportPage(std::string title)
    : title_(std::move(title)), command_(CommandLine()), version_(Version()), date_(UtcNow()) {}

void ReportPage::Section(const std::string& title) {
  headings_.push_back({2, Slug(static_cast<int>(headings_.size()) + 1), title});
  parts_.push_back(fmt::format("<h2 id=\"{}\">{}</h2>\n", headings_.back().id, HtmlEscape(title)));
}

void ReportPage::Subsection(const std::string& title) {
  headings_.push_back({3, Slug(static_cast<int>(headings_.size()) + 1), title});
  parts_.push_back(fmt::format("<h3 id=\"{}\">{}</h3>\n", headings_.back().id, HtmlEscape(title)));
}

void ReportPage::Text(const std::string& text) {
  parts_.push_back(fmt::format("<p>{}</p>\n", HtmlEscape(text)));
}

void ReportPage::Html(const std::string& html) { parts_.push_back(html); }

void ReportPage::Table(const ReportTable& t) {
  std::string h = "<table><tr>";
  for (const TableColumn& c : t.columns) {
    h += fmt::format("<th{}>{}{}</th>", c.text ? " class=\"l\"" : "", HtmlEscape(c.name),
                     c.unit.empty() ? std::string() : fmt::format(" ({})", HtmlEscape(c.unit)));
  }
  h += "</tr>\n";
  for (const auto& row : t.rows) {
    h += "<tr>";
    for (std::size_t c = 0; c < row.size(); ++c) {
      const bool text = c < t.columns.size() && t.columns[c].text;
      h += fmt::format("<td{}>{}</td>", text ? " class=\"l\"" : "", row[c]);
    }
    h += "</tr>\n";
  }
  parts_.push_back(h + "</table>\n");
}

void ReportPage::Plot(const Figure& f) {
  const std::string id = fmt::format("fig{}", figures_.size() + 1);
  nlohmann::json j;
  j["id"] = id;
  j["name"] = f.name;
  j["title"] = f.title;
  j["xlabel"] = f.xlabel;
  j["logx"] = f.logx;
  j["link"] = f.link;
  j["spans"] = nlohmann::json::array();
  for (const XSpan& s : f.spans) j["spans"].push_back({s.lo, s.hi, s.kind == XSpan::kFitted ? 1 : 0});
  std::vector<TableBuild> tables;
  // Band tops and points of a log axis that cannot be drawn (x <= 0) are left to the page.
  j["panels"] = nlohmann::json::array();
  for (const PlotPanel& p : f.panels) {
    nlohmann::json pj;
    pj["ylabel"] = p.ylabel;
    pj["logy"] = p.logy;
    pj["hlines"] = p.hlines;
    pj["series"] = nlohmann::json::array();
    for (const PlotSeries& s : p.series) {
      if (s.x.size() != s.y.size() || (!s.y_high.empty() && s.y_high.size() != s.y.size()) || s.x.empty())
        continue;
      const int t = TableOf(tables, s.x);
      tables[static_cast<std::size_t>(t)].cols.push_back(s.y);
      const int col = static_cast<int>(tables[static_cast<std::size_t>(t)].cols.size()) - 1;
      int hi = -1;
      if (!s.y_high.empty()) {
        tables[static_cast<std::size_t>(t)].cols.push_back(s.y_high);
        hi = col + 1;
      }
      pj["series"].push_back({{"label", s.title},
                              {"color", std::clamp(s.color, 0, 6)},
                              {"width", s.width},
                              {"style", s.style},
                              {"t", t},
                              {"c", col},
                              {"hi", hi}});
    }
    j["panels"].push_back(pj);
  }
  j["tables"] = nlohmann::json::array();
  for (const TableBuild& t : tables) {
    nlohmann::json tj;
    tj["levels"] = nlohmann::json::array();
    for (const EnvelopeTable& lv : EnvelopeLevels(*t.x, t.cols)) {
      nlohmann::json lj;
      lj["x"] = Doubles(lv.x);
      lj["y"] = nlohmann::json::array();
      for (const auto& y : lv.y) lj["y"].push_back(Floats(y));
      lj["envelope"] = lv.decimated;
      tj["levels"].push_back(lj);
    }
    j["tables"].push_back(tj);
  }
  figures_.push_back(j.dump());
  std::string h =
      fmt::format("<figure class=\"plot\" id=\"{}\"><div class=\"ftitle\">{}</div>", id, HtmlEscape(f.title));
  h += "<div class=\"panels\"></div>";
  if (!f.caption.empty()) h += fmt::format("<figcaption>{}</figcaption>", HtmlEscape(f.caption));
  parts_.push_back(h + "</figure>\n");
}

std::string ReportPage::Render() const {
  using namespace report_assets;
  std::string h = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"generator\" "
      "content=\"crossid {}\">\n<title>{}</title>\n<style>\n{}\n{}\n</style></head><body>\n",
      HtmlEscape(version_), HtmlEscape(title_), Asset(kUplotCss, kUplotCss_size),
      Asset(kPageCss, kPageCss_size));
  h += fmt::format("<header><h1>{}</h1>\n<p class=\"meta\">crossid {} &middot; {}</p>\n", HtmlEscape(title_),
                   HtmlEscape(version_), HtmlEscape(date_));
  if (!command_.empty())
    h += fmt::format("<p class=\"meta\">command: <code>{}</code></p>\n", HtmlEscape(command_));
  h += "</header>\n";
  if (!headings_.empty()) {
    h += "<nav class=\"contents\"><h2>Contents</h2><ul>\n";
    for (const Heading& hd : headings_) {
      h += fmt::format("<li class=\"h{}\"><a href=\"#{}\">{}</a></li>\n", hd.level, hd.id,
                       HtmlEscape(hd.title));
    }
    h += "</ul></nav>\n";
  }
  if (!figures_.empty()) {
    h += "<p class=\"hint\">Figures: drag to zoom, Shift+drag to pan, Ctrl+wheel to zoom about the cursor, "
         "double-click to see everything; click a legend entry to hide or show its series. Time axes of one "
         "flight move together. Long series are drawn as min/max envelopes (no spike lost); zoom in for more "
         "detail.</p>\n";
  }
  for (const std::string& p : parts_) h += p;
  h += fmt::format(
      "<footer><details><summary>uPlot licence (the plotting library this page embeds)</summary><pre>{}</pre>"
      "</details></footer>\n",
      HtmlEscape(Asset(kUplotLicense, kUplotLicense_size)));
  h += fmt::format("<script>{}</script>\n", Asset(kUplotJs, kUplotJs_size));
  h += "<script type=\"application/json\" id=\"crossid-figures\">[";
  for (std::size_t k = 0; k < figures_.size(); ++k) {
    if (k) h.push_back(',');
    h.append(ScriptSafeJson(figures_[k]));
  }
  h += fmt::format("]</script>\n<script>{}</script>\n</body></html>\n", Asset(kPageJs, kPageJs_size));
  return h;
}

}  // namespace crossid
