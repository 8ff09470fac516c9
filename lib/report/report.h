// The validation report: index.html (no network needed) with the verdict table, the
// parameters with their uncertainties and the figures.
#pragma once

#include <complex>
#include <string>
#include <utility>
#include <vector>

#include "frequency/response.h"
#include "report/page.h"
#include "report/plot.h"
#include "validate/validate.h"

namespace crossid {

/// Bode magnitude (dB) and phase (deg) of a model at `freq_hz` (its own H(jw), lib/model), with
/// a band from a seeded Monte Carlo over its parameters' standard deviations `std` (a model of
/// the same type; NaN ones are not drawn), 5th-95th percentile.
struct Bode {
  std::vector<double> freq_hz, mag_db, phase_deg, mag_lo, mag_hi, phase_lo, phase_hi;
};
Bode ModelBode(const ProcessModel& model, const ProcessModel& std, const std::vector<double>& freq_hz,
               int samples = 200);

struct ReportResult {
  std::string index;                 ///< path of index.html (interactive)
  std::vector<std::string> figures;  ///< stems of the gnuplot figures written in DIR/figures
  bool plotted = true;
  std::string message;  ///< why figures are missing, when they are
};

/// Writes DIR/index.html (interactive, report/page.h) and the same figures for papers, drawn by
/// gnuplot into DIR/figures. Creates DIR. Throws crossid::Error when it cannot.
ReportResult WriteValidationReport(const std::string& dir, const std::string& vehicle_path,
                                   const ValidationReport& report, const VehicleFile& vehicle);

/// The phase of a response in degrees for a figure: unwrapped through the points whose coherence is
/// at least `min_coherence`, each other point on the branch nearest the last coherent one (noise
/// where nothing was measured does not carry the curve down by turns), the first coherent point
/// within (-180, 180].
std::vector<double> PhaseForFigure(const FrequencyResponseEstimate& r, double min_coherence);

/// The Bode figure of a response estimated from flights: magnitude (dB of `h_unit`, e.g. "rad/s per
/// unit") with its random-error band, phase (deg) with its band, coherence with the `min_coherence`
/// line, the stretches below it greyed (CIFER), `fitted` (lo, hi Hz; ignored when hi <= lo) shaded
/// blue; each model in `models` drawn over magnitude and phase.
Figure FrequencyResponseFigure(
    const std::string& name, const std::string& title, const FrequencyResponseEstimate& response,
    const std::vector<std::pair<std::string, std::vector<std::complex<double>>>>& models,
    double min_coherence, const std::string& h_unit = "", std::pair<double, double> fitted = {0, 0});

/// A Bode figure of a response estimated from flights (crossid frf --plot, identify --domain
/// frequency --plot): magnitude (dB) with its random-error band, phase (deg, unwrapped) with its
/// band, and the coherence with the `min_coherence` line; each model in `models` (a name and its
/// H(jw) at the response's frequencies) drawn over magnitude and phase. Returns what WriteFigure
/// returned.
/// `fitted` (lo, hi Hz), when hi > lo, is shaded as the band a model was fitted on. The figure is
/// also added to DIR/index.html (AddToPlotPage).
bool PlotFrequencyResponse(
    const std::string& dir, const std::string& name, const std::string& title,
    const FrequencyResponseEstimate& response,
    const std::vector<std::pair<std::string, std::vector<std::complex<double>>>>& models,
    double min_coherence, std::string* message, std::pair<double, double> fitted = {0, 0});

/// The interactive page of a `--plot DIR` folder (report/page.h): DIR/index.html holding every figure
/// this run has drawn into DIR so far, rewritten with each (a folder's figures are few and small).
void AddToPlotPage(const std::string& dir, const Figure& figure);

/// Figures for `crossid simulate --plot` and `crossid chirp --plot`: the named channels of a
/// log against time, one panel each, also added to DIR/index.html. Returns what WriteFigure returned.
bool PlotLog(const std::string& dir, const std::string& name, const std::string& title, const Dataset& log,
             const std::vector<std::vector<std::string>>& panels, std::string* message);

}  // namespace crossid
