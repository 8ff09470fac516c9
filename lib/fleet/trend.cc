#include "fleet/trend.h"

#include <algorithm>
#include <cmath>

namespace crossid::fleet {

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  double x = v[m];
  if (v.size() % 2 == 0)
    x = 0.5 * (x + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
  return x;
}

// The flight-to-flight scatter from successive differences: a slow drift barely moves it (a drift of
// delta per flight adds delta to a difference, not its whole run). For white Gaussian estimates
// |x[i+1] - x[i]| has the median 0.6745 sqrt(2) sigma = 0.9539 sigma: that robust first guess drops
// the differences beyond 4 sqrt(2) of it (an odd flight), and the mean square of the rest gives sigma
// (the mean square successive difference, twice as efficient as the median).
double SuccessiveScatter(const std::vector<TrendPoint>& p) {
  std::vector<double> d;
  for (std::size_t i = 1; i < p.size(); ++i) d.push_back(p[i].value - p[i - 1].value);
  std::vector<double> a(d.size());
  std::transform(d.begin(), d.end(), a.begin(), [](double x) { return std::abs(x); });
  const double s0 = Median(a) / 0.9539;
  double ss = 0;
  std::size_t n = 0;
  for (double x : d) {
    if (std::abs(x) > 4 * std::sqrt(2.0) * s0) continue;
    ss += x * x;
    ++n;
  }
  return n ? std::sqrt(ss / (2.0 * static_cast<double>(n))) : s0;
}

// The flights the level is the mean of: --baseline, or half a shorter series (at least one).
std::size_t BaselineFlights(std::size_t n, const TrendOptions& o) {
  return std::clamp<std::size_t>(std::min(o.baseline, n / 2), 1, std::max<std::size_t>(n, 1));
}

double Level(const std::vector<TrendPoint>& p, std::size_t b) {
  double level = 0;
  for (std::size_t i = 0; i < b; ++i) level += p[i].value / static_cast<double>(b);
  return level;
}

}  // namespace

std::vector<TrendSeries> AnalyseTrends(
    const std::map<std::pair<std::string, std::string>, std::vector<TrendPoint>>& series,
    const TrendOptions& o) {
  std::vector<TrendSeries> out;
  // Each series' scatter (with enough flights), and the fleet's relative scatter per parameter: the
  // median over those vehicles of their scatter over their level.
  std::map<std::pair<std::string, std::string>, double> scatter;
  std::map<std::string, std::vector<double>> relative;
  for (const auto& [id, pts] : series) {
    if (pts.size() < o.min_scatter_flights) continue;
    const double sc = scatter[id] = SuccessiveScatter(pts);
    const double level = Level(pts, BaselineFlights(pts.size(), o));
    if (level != 0) relative[id.second].push_back(sc / std::abs(level));
  }
  for (const auto& [id, pts] : series) {
    TrendSeries s;
    s.vehicle = id.first;
    s.parameter = id.second;
    s.points = pts;
    const std::size_t n = pts.size();
    if (n == 0) continue;
    const std::size_t b = BaselineFlights(n, o);
    s.level = Level(pts, b);
    std::vector<double> own;
    for (const auto& p : pts)
      if (std::isfinite(p.std)) own.push_back(p.std);
    s.sigma_own = Median(own);
    const auto rel = relative.find(id.second);
    s.sigma_fleet = rel == relative.end() ? 0 : Median(rel->second) * std::abs(s.level);
    const auto sc = scatter.find(id);
    s.sigma_scatter = sc == scatter.end() ? 0 : sc->second;
    // The largest of the three: a vehicle whose flights scatter more than their error bars say, or
    // more than the fleet's, is judged on its own scatter; the fleet's (a median over many series,
    // precise where one series' is not) keeps a series that happens to scatter little from alarming
    // on its noise, and stands in for a vehicle with too few flights.
    s.sigma = std::max({s.sigma_own, s.sigma_scatter, s.sigma_fleet});
    if (!(s.sigma > 0)) s.sigma = std::max(s.sigma_fleet, 1e-12 * std::max(1.0, std::abs(s.level)));
    const double lam = o.ewma_lambda, sig = s.sigma, base_var = 1.0 / static_cast<double>(b);
    double z = s.level, up = 0, down = 0;
    std::size_t up_from = 0, down_from = 0;
    bool alarmed = false;
    for (std::size_t i = 0; i < n; ++i) {
      const double x = pts[i].value;
      z = lam * x + (1 - lam) * z;
      // The EWMA's variance after i+1 flights, with the baseline mean's own (it is estimated).
      const double var =
          lam / (2 - lam) * (1 - std::pow(1 - lam, 2.0 * static_cast<double>(i + 1))) + base_var;
      const double limit = o.ewma_limit * sig * std::sqrt(var);
      s.ewma.push_back(z);
      s.ewma_limit.push_back(limit);
      const double st = (x - s.level) / (sig * std::sqrt(1 + base_var));
      if (up == 0) up_from = i;
      if (down == 0) down_from = i;
      up = std::max(0.0, up + st - o.cusum_k);
      down = std::max(0.0, down - st - o.cusum_k);
      s.cusum_up.push_back(up);
      s.cusum_down.push_back(down);
      const bool by_ewma = std::abs(z - s.level) > limit;
      const bool by_cusum = up > o.cusum_h || down > o.cusum_h;
      if (!alarmed && n >= o.min_flights && (by_ewma || by_cusum)) {
        alarmed = true;
        s.alarm = i;
        s.alarm_by = by_ewma && by_cusum ? "ewma+cusum" : by_ewma ? "ewma" : "cusum";
        const bool rising = by_cusum ? up > o.cusum_h : z > s.level;
        s.change_from = rising ? up_from : down_from;
      }
    }
    s.too_few = n < o.min_flights;
    s.shift_sigma = (z - s.level) / sig;
    s.shift_percent = s.level != 0 ? 100 * (z - s.level) / std::abs(s.level) : 0;
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace crossid::fleet
