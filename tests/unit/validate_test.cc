#include "validate/validate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <random>

#include "common/error.h"
#include "log/log_reader.h"
#include "report/report.h"
#include "test_util.h"

namespace crossid {
namespace {

const std::string kSrc = CROSSID_SOURCE_DIR;

Dataset Flight(const std::string& name) { return ReadLog(kSrc + "/data/flights/" + name).data; }

VehicleFile Thesis() { return VehicleFile::Load(kSrc + "/data/vehicles/thesis.yaml"); }

VehicleFile Edited(const std::string& from, const std::string& to) {
  std::string text = test::ReadText(kSrc + "/data/vehicles/thesis.yaml");
  const auto p = text.find(from);
  EXPECT_NE(p, std::string::npos);
  text.replace(p, from.size(), to);
  return VehicleFile::Parse(text, "edited.yaml");
}

TEST(Residuals, WhiteNoiseStaysInsideTheBandAndTheBandIsZOverSqrtN) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> e(4000), u(4000);
  for (auto& x : e) x = g(rng);
  for (auto& x : u) x = g(rng);
  const ResidualAnalysis r = AnalyseResiduals(e, u, 25);
  EXPECT_NEAR(r.band, 2.5758293035489 / std::sqrt(4000.0), 1e-12);
  EXPECT_DOUBLE_EQ(r.autocorr[0], 1.0);
  EXPECT_TRUE(r.white);
  EXPECT_TRUE(r.independent);
  ASSERT_EQ(r.crosscorr.size(), 51u);
}

TEST(Residuals, HandComputedCorrelations) {
  // A sinusoid's autocorrelation at lag k is cos(w k) (up to the end effect); a residual that is
  // the input three samples earlier peaks at lag 3 and reads as a wrong delay.
  const std::size_t n = 20000;
  std::vector<double> e(n), u(n);
  const double w = 0.3;
  for (std::size_t k = 0; k < n; ++k) e[k] = std::sin(w * static_cast<double>(k));
  ResidualAnalysis r = AnalyseResiduals(e, e, 5);
  for (int k = 0; k <= 5; ++k)
    EXPECT_NEAR(r.autocorr[static_cast<std::size_t>(k)], std::cos(w * k) * (1.0 - k / 20000.0), 2e-3) << k;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 1);
  for (auto& x : u) x = g(rng);
  for (std::size_t k = 0; k < n; ++k) e[k] = (k >= 3 ? u[k - 3] : 0.0) + 0.1 * g(rng);
  r = AnalyseResiduals(e, u, 25);
  EXPECT_EQ(r.cross_peak_lag, 3);
  EXPECT_FALSE(r.independent);
  EXPECT_NE(r.reading.find("the delay is probably wrong"), std::string::npos) << r.reading;
  // Feedback: the input follows the residual.
  for (std::size_t k = 0; k < n; ++k) u[k] = (k >= 2 ? e[k - 2] : 0.0);
  r = AnalyseResiduals(e, u, 25);
  EXPECT_GT(r.cross_future_outside, 0);
  EXPECT_NE(r.reading.find("feedback"), std::string::npos);
}

// Feedback is sized: a controller acting on the residual by a fraction a of the input's spread is
// said (with its size, about 100 a %) above the 5 % bar; a trace that a million samples find
// significant (a = 1 %) is not, though its lags lie outside the band.
TEST(Residuals, FeedbackIsSizedNotOnlySignificant) {
  const std::size_t n = 1000000;
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> e(n), free(n), u(n);
  for (std::size_t k = 0; k < n; ++k) {
    e[k] = g(rng);
    free[k] = g(rng);
  }
  for (const auto& [a, said] : {std::pair{0.3, true}, std::pair{0.01, false}}) {
    SCOPED_TRACE(a);
    const double b = std::sqrt(1 - a * a);  // the input's spread stays 1
    for (std::size_t k = 0; k < n; ++k) u[k] = b * free[k] + a * (k >= 2 ? e[k - 2] : 0.0);
    const ResidualAnalysis r = AnalyseResiduals(e, u, 25);
    EXPECT_GT(r.cross_future_outside, 0);  // significant either way
    EXPECT_NEAR(r.feedback_percent, 100 * a, 100 * a * 0.3 + 0.5);
    EXPECT_EQ(r.feedback, said);
    EXPECT_EQ(r.reading.find("feedback") != std::string::npos, said) << r.reading;
  }
}

TEST(Validate, TheTrueVehiclePassesOnTheFlightCoresFlights) {
  ValidateOptions o;
  o.full_model = true;
  const ValidationReport r = Validate(
      Thesis(), {Flight("hover_roll_val.log"), Flight("cruise_pitch_val.log"), Flight("hover_yaw_val.log")},
      o);
  ASSERT_EQ(r.models.size(), 3u);
  for (const auto& m : r.models) {
    EXPECT_TRUE(m.pass) << m.model << ": " << (m.reasons.empty() ? "" : m.reasons[0]);
    EXPECT_GT(m.fit, 75);
  }
  ASSERT_EQ(r.full.size(), 3u);
  for (const auto& f : r.full) EXPECT_TRUE(f.pass) << f.log;
  EXPECT_TRUE(r.pass);
  // Thrust on its own flight, from the full model.
  o.models = {IdentifiedModel::kThrust};
  o.full_model = false;
  EXPECT_TRUE(Validate(Thesis(), {Flight("throttle_val.log")}, o).pass);
}

TEST(Validate, AGainThirtyPercentOffOrADelayTwiceTooLongFallsShort) {
  ValidateOptions o;
  o.full_model = false;
  const Dataset log = Flight("hover_roll_val.log");
  const ValidationReport k = Validate(Edited("K: -0.8628,", "K: -0.60396,"), {log}, o);
  ASSERT_EQ(k.models.size(), 1u);
  EXPECT_FALSE(k.models[0].pass);
  EXPECT_FALSE(k.pass);
  // Not by a fit bar: the residuals follow the input, and the model misses far more than 5 %.
  EXPECT_NE(k.models[0].reasons[0].find("the residuals depend on the input"), std::string::npos)
      << k.models[0].reasons[0];
  EXPECT_GT(k.models[0].residuals.model_error_percent, 20);
  EXPECT_EQ(k.models[0].decided_by, std::vector<std::string>{"independence"});
  // The user's own bar still counts when given.
  ValidateOptions bar = o;
  bar.min_fit = 99;
  const ValidationReport kb = Validate(Thesis(), {log}, bar);
  EXPECT_FALSE(kb.models[0].pass);
  EXPECT_NE(kb.models[0].reasons.back().find("below the minimum 99 % (--min-fit"), std::string::npos);
  const ValidationReport d =
      Validate(Edited("tau2: 0.076615, delay: 0.1}", "tau2: 0.076615, delay: 0.2}"), {log}, o);
  EXPECT_FALSE(d.models[0].pass);
  EXPECT_LT(d.models[0].fit, k.models[0].fit);
  // The residuals then correlate with past inputs, at a lag near the 0.1 s of extra delay.
  EXPECT_FALSE(d.models[0].residuals.independent);
  // An error limit is a reason of its own.
  o.max_error = 0.01;
  const ValidationReport e = Validate(Thesis(), {log}, o);
  EXPECT_FALSE(e.models[0].pass);
  EXPECT_NE(e.models[0].reasons.back().find("beyond the limit of 0.01 rad"), std::string::npos);
}

TEST(Validate, HoldoutFitsOnTheFirstPartAndValidatesOnTheRest) {
  ValidateOptions o;
  o.full_model = false;
  o.holdout = 0.3;
  const ValidationReport r = Validate(Thesis(), {Flight("cruise_roll_est.log")}, o);
  ASSERT_EQ(r.models.size(), 1u);
  EXPECT_TRUE(r.models[0].holdout);
  EXPECT_GT(r.models[0].t0, 90.0);
  EXPECT_NEAR(std::get<FirstOrderRate<>>(r.models[0].estimate).K, -2.3167, 0.05 * 2.3167);
  EXPECT_TRUE(r.models[0].pass);
}

// Issue 29: a process.NAME model of the vehicle file is validated as the thesis's are: the cruise
// roll rate written as the P1D identify process writes it (the truth, eq. 3.27) passes on the
// flight core's cruise-roll flight, its channels read from the section; a gain 30 % off falls
// short for what the residuals then follow; the holdout fit refits the same structure; an absent
// name is an error naming the file and the process models it has.
TEST(Validate, AProcessModelOfTheVehicleFileIsValidatedAsTheThesissAre) {
  const std::string process =
      "process:\n  roll:\n    structure: P1D\n    input: ua\n    output: p\n    K: {K}\n    Tp1: 0.033855\n"
      "    Td: 0\n    std: {{K: 0.006, Tp1: 0.0009, Td: 0.0007}}\n";
  auto vehicle = [&](const std::string& K) {
    std::string text = test::ReadText(kSrc + "/data/vehicles/thesis.yaml");
    std::string p = process;
    p.replace(p.find("{K}"), 3, K);
    p.replace(p.find("{{"), 2, "{");
    p.replace(p.find("}}"), 2, "}");
    return VehicleFile::Parse(text + p, "edited.yaml");
  };
  const VehicleFile good = vehicle("-2.3167");
  ASSERT_EQ(good.params.processes.count("roll"), 1u);
  EXPECT_EQ(good.params.processes.at("roll").structure, "P1D");
  ValidateOptions o;
  o.full_model = false;
  o.processes = {ProcessSpec(good, "roll")};
  // Its channels, and the motors the regime check reads.
  EXPECT_EQ(ChannelsValidated(o), (std::vector<std::string>{"m1", "m2", "m3", "m4", "p", "ua"}));
  const Dataset log = Flight("cruise_roll_val.log");
  const ValidationReport r = Validate(good, {log}, o);
  ASSERT_EQ(r.models.size(), 1u);
  const ModelValidation& m = r.models[0];
  EXPECT_EQ(m.model, "process.roll");
  EXPECT_EQ(m.equation, "P1D");
  EXPECT_EQ(m.unit, "rad/s");
  EXPECT_TRUE(m.pass) << (m.reasons.empty() ? "" : m.reasons[0]);
  EXPECT_TRUE(std::isinf(m.limit));  // the thesis's limits are its own models'
  EXPECT_NEAR(m.fit, m.residuals.attainable_fit, 1.0);
  // The same flight against the thesis's own cruise roll model: the same model, the same fit.
  ValidateOptions thesis = o;
  thesis.processes.clear();
  thesis.models = {IdentifiedModel::kGyroCruiseRoll};
  EXPECT_NEAR(Validate(good, {log}, thesis).models[0].fit, m.fit, 0.05);
  const ValidationReport bad = Validate(vehicle("-1.6217"), {log}, o);
  EXPECT_FALSE(bad.models[0].pass);
  EXPECT_EQ(bad.models[0].decided_by, std::vector<std::string>{"independence"});
  ValidateOptions h = o;
  h.holdout = 0.3;
  const ValidationReport hr = Validate(vehicle("-1.6217"), {Flight("cruise_roll_est.log")}, h);
  ASSERT_TRUE(std::holds_alternative<ProcessP1<>>(hr.models[0].estimate));
  EXPECT_NEAR(std::get<ProcessP1<>>(hr.models[0].estimate).K, -2.3167, 0.05 * 2.3167);
  EXPECT_TRUE(hr.models[0].pass);
  try {
    ProcessSpec(good, "pitch");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(
        e.what(),
        "edited.yaml: process.pitch is missing: identify it first (crossid identify process); the file "
        "has process.roll");
  }
}

TEST(Validate, ModelsFromTheLogsMetadata) {
  const auto m = ModelsForLog(Flight("rudder_val.log"), Thesis().params);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0], IdentifiedModel::kGyroHoverYaw);
  EXPECT_EQ(m[1], IdentifiedModel::kYaw);
  EXPECT_EQ(ModelsForLog(Flight("cruise_pitch_est.log"), Thesis().params)[0],
            IdentifiedModel::kGyroCruisePitch);
  Dataset flat("flat.log");
  flat.mutable_t() = {0, 0.02, 0.04};
  flat.AddChannel("ua", {0.066, 0.066, 0.067});
  EXPECT_THROW(ModelsForLog(flat, Thesis().params), Error);
}

// With the models chosen, validate reads a log's sticks, then what the models of their axis read
// (ReadLogForValidation): the same models and verdicts as one read of every candidate's channels,
// on a log of each axis, with and without the full-model check; with fewer columns parsed.
TEST(Validate, ChoosingFromTheSticksReadsLessAndValidatesTheSame) {
  for (const char* name :
       {"cruise_roll_val.log", "hover_pitch_val.log", "rudder_val.log", "throttle_val.log"}) {
    for (bool full : {false, true}) {
      SCOPED_TRACE(testing::Message() << name << (full ? ", full model" : ""));
      ValidateOptions o;
      o.full_model = full;
      const std::string path = kSrc + "/data/flights/" + name;
      LogReadOptions every;
      every.columns = ChannelsValidated(o);
      const Dataset one = ReadLog(path, every).data;
      const LogReadResult two = ReadLogForValidation(path, o, false);
      EXPECT_EQ(two.data.t(), one.t());
      EXPECT_LE(two.data.channels().size(), one.channels().size());
      // (The thrust model reads the motors, and every model the regime check's body rates and
      // motors: on the throttle log that is every column validated.)
      if (!full && std::string(name) != "throttle_val.log") {
        EXPECT_LT(two.data.channels().size(), one.channels().size());
      }
      const ValidationReport a = Validate(Thesis(), {one}, o), b = Validate(Thesis(), {two.data}, o);
      ASSERT_EQ(a.models.size(), b.models.size());
      EXPECT_EQ(a.pass, b.pass);
      for (std::size_t i = 0; i < a.models.size(); ++i) {
        EXPECT_EQ(a.models[i].model, b.models[i].model);
        EXPECT_EQ(a.models[i].fit, b.models[i].fit);
        EXPECT_EQ(a.models[i].rmse, b.models[i].rmse);
        EXPECT_EQ(a.models[i].reasons, b.models[i].reasons);
      }
    }
  }
}

// A bad number in a column only the second read parses, with skip_bad_lines: the two reads keep
// different lines, and the log is read once with every candidate's channels instead.
TEST(Validate, ReadsThatKeepDifferentLinesFallBackToOneRead) {
  std::string text = test::ReadText(kSrc + "/data/flights/cruise_roll_val.log");
  std::size_t at = 0;
  for (int n = 0; n < 300; ++n) at = text.find('\n', at) + 1;  // a data line well inside
  std::size_t field = at;
  for (int f = 0; f < 13; ++f) field = text.find(' ', field) + 1;  // its 14th field, p
  text.replace(field, text.find(' ', field) - field, "abc");
  test::TempDir dir;
  test::WriteText(dir.File("bad.log"), text);
  ValidateOptions o;
  o.full_model = false;
  LogReadOptions every;
  every.columns = ChannelsValidated(o);
  every.skip_bad_lines = true;
  const LogReadResult one = ReadLog(dir.File("bad.log"), every);
  ASSERT_EQ(one.report.skipped_count, 1u);
  const LogReadResult two = ReadLogForValidation(dir.File("bad.log"), o, true);
  EXPECT_EQ(two.data, one.data);
  EXPECT_EQ(two.report.skipped_count, 1u);
}

bool StartsWith(const std::string& s, const std::string& p) { return s.compare(0, p.size(), p) == 0; }

TEST(Report, EveryFigureExistsIsValidAndIsReferenced) {
  if (!GnuplotAvailable()) GTEST_SKIP() << "gnuplot is not installed";
  ValidateOptions o;
  // The hover roll's delay 0 with a std: its relative std does not exist (it printed 300 digits).
  const VehicleFile v =
      Edited("tau2: 0.076615, delay: 0.1}", "tau2: 0.076615, delay: 0, std: {delay: 0.0005}}");
  const ValidationReport r = Validate(v, {Flight("hover_roll_val.log")}, o);
  test::TempDir dir;
  const std::string out = dir.File("report");
  const ReportResult rr = WriteValidationReport(out, "thesis.yaml", r, v);
  EXPECT_TRUE(rr.plotted) << rr.message;
  const std::string html = test::ReadText(rr.index);
  EXPECT_TRUE(StartsWith(html, "<!DOCTYPE html>"));
  for (const char* fetch : {"src=\"http", "href=\"http", "url(http", "@import"})  // nothing to fetch
    EXPECT_EQ(html.find(fetch), std::string::npos) << fetch;
  // The parameter tables have units, and no number of over 30 digits (a zero delay's relative
  // std, issue 31).
  EXPECT_NE(html.find("<th class=\"l\">unit</th>"), std::string::npos);
  EXPECT_NE(html.find("<th>relative std (%)</th>"), std::string::npos);
  EXPECT_NE(html.find("<th>fit (%)</th>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"l\">rad per unit input</td>"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"l\">delay</td><td class=\"l\">s</td><td>0</td><td>0.0005</td><td>-</td>"),
            std::string::npos);
  for (std::size_t p = html.find("<td>"); p != std::string::npos; p = html.find("<td>", p + 1))
    EXPECT_LT(html.find('<', p + 4) - p, 40u) << html.substr(p, 60);
  // Every row of the verdict table has as many cells as its header (the full model's were short).
  const std::size_t verdict = html.find("<table>"), verdict_end = html.find("</table>", verdict);
  const auto cells = [&](std::size_t row) {
    const std::size_t end = html.find("</tr>", row);
    int n = 0;
    for (std::size_t c = html.find("<t", row + 3); c < end; c = html.find("<t", c + 1))
      n += html[c + 2] == 'd' || html[c + 2] == 'h';
    return n;
  };
  int header = -1, rows = 0;
  for (std::size_t row = html.find("<tr>", verdict); row < verdict_end;
       row = html.find("<tr>", row + 1), ++rows) {
    if (header < 0) header = cells(row);
    EXPECT_EQ(cells(row), header) << html.substr(row, 200);
  }
  EXPECT_GE(rows, 3);  // the header, the model, the full model
  // The page says what made it, and has contents.
  EXPECT_NE(html.find("<nav class=\"contents\">"), std::string::npos);
  EXPECT_NE(html.find("<p class=\"meta\">crossid "), std::string::npos);
  // Its figures are interactive (uPlot in the page) and, for papers, drawn by gnuplot in figures/.
  EXPECT_NE(html.find("var uPlot="), std::string::npos);
  EXPECT_NE(html.find("id=\"crossid-figures\""), std::string::npos);
  EXPECT_NE(html.find("\"name\":\"m1_fit\""), std::string::npos);
  EXPECT_NE(html.find("simulated (fit "), std::string::npos);  // the fit in the legend
  ASSERT_GE(rr.figures.size(), 6u);
  for (const auto& f : rr.figures) {
    EXPECT_NE(html.find("\"name\":\"" + f + "\""), std::string::npos) << f;
    const std::string svg = test::ReadText(out + "/figures/" + f + ".svg");
    const std::string png = test::ReadText(out + "/figures/" + f + ".png");
    EXPECT_NE(svg.find("<svg"), std::string::npos) << f;
    EXPECT_NE(svg.find("</svg>"), std::string::npos) << f;
    ASSERT_GT(png.size(), 8u) << f;
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << f;
    EXPECT_FALSE(test::ReadText(out + "/figures/" + f + ".gp").empty());
    EXPECT_FALSE(test::ReadText(out + "/figures/" + f + ".dat").empty());
  }
  // The flight's own frequency response with its coherence, the model over it, and the step responses.
  ASSERT_NE(std::find(rr.figures.begin(), rr.figures.end(), "m1_frf"), rr.figures.end());
  EXPECT_NE(std::find(rr.figures.begin(), rr.figures.end(), "m1_step"), rr.figures.end());
  const std::string frf = test::ReadText(out + "/figures/m1_frf.gp");
  EXPECT_NE(frf.find("coherence"), std::string::npos);
  EXPECT_NE(frf.find("title \"identified\""), std::string::npos) << frf;
  // Axis labels with units, and legends.
  const std::string fit = test::ReadText(out + "/figures/m1_fit.gp");
  EXPECT_NE(fit.find("set ylabel \"phi (rad)\""), std::string::npos);
  EXPECT_NE(fit.find("set xlabel \"time (s)\""), std::string::npos);
  EXPECT_NE(fit.find("title \"measured\""), std::string::npos);
  // A headless browser renders the page, when one is installed.
  if (std::system("command -v chromium >/dev/null 2>&1") == 0) {
    const std::string shot = dir.File("shot.png");
    const std::string cmd =
        "chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
        "--disable-background-networking --disable-component-update --disable-sync "
        "--user-data-dir=" +
        dir.File("chrome") + " --screenshot=" + shot + " --window-size=1000,2000 file://" + rr.index +
        " >/dev/null 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0);
    EXPECT_GT(test::ReadText(shot).size(), 10000u);
  }
}

// The yaw model's figure of the flight's own response: its motors' response conditioned on p q,
// the model over it.
TEST(Report, TheYawModelsFrequencyResponseIsConditionedOnPq) {
  if (!GnuplotAvailable()) GTEST_SKIP() << "gnuplot is not installed";
  ValidateOptions o;
  o.models = {IdentifiedModel::kYaw};
  o.full_model = false;
  const ValidationReport r = Validate(Thesis(), {Flight("rudder_val.log")}, o);
  ASSERT_EQ(r.models.size(), 1u);
  EXPECT_EQ(r.models[0].w.size(), r.models[0].u.size());
  test::TempDir dir;
  const ReportResult rr = WriteValidationReport(dir.File("report"), "thesis.yaml", r, Thesis());
  EXPECT_TRUE(rr.plotted) << rr.message;
  ASSERT_NE(std::find(rr.figures.begin(), rr.figures.end(), "m1_frf"), rr.figures.end());
  EXPECT_NE(test::ReadText(dir.File("report") + "/figures/m1_frf.gp").find("title \"identified\""),
            std::string::npos);
}

TEST(Report, ModelBodeIsTheTransferFunction) {
  const FirstOrderRate<> m{-2.0, 0.1, 0.0}, sd{0.1, 0.01, std::nan("")};
  const Bode b = ModelBode(m, sd, {0.01, 1.0 / (2 * std::numbers::pi * 0.1)});
  EXPECT_NEAR(b.mag_db[0], 20 * std::log10(2.0), 1e-3);
  EXPECT_NEAR(b.mag_db[1], 20 * std::log10(2.0 / std::sqrt(2.0)), 1e-9);  // the corner: -3 dB
  EXPECT_LT(b.mag_lo[1], b.mag_db[1]);
  EXPECT_GT(b.mag_hi[1], b.mag_db[1]);
}

}  // namespace
}  // namespace crossid

namespace crossid {
namespace {

// The error limits a vehicle is judged by (issue 31): its file's, the thesis's for its vehicle, else a
// quarter of each output's range.
TEST(ValidateLimits, ComeFromTheVehicleFileTheThesisOrTheOutputsRange) {
  ValidateOptions o;
  LimitsFromVehicle(Thesis(), &o);
  EXPECT_TRUE(IsThesisVehicle(Thesis()));
  EXPECT_FALSE(o.relative_limit);
  EXPECT_EQ(o.rate_limit, 1.0);
  const VehicleFile racer =
      VehicleFile::Parse("format: crossid-params/1\nvehicle: {mass: 0.65, arm_length: 0.11}\n", "racer.yaml");
  EXPECT_FALSE(IsThesisVehicle(racer));
  ValidateOptions r;
  LimitsFromVehicle(racer, &r);
  ASSERT_TRUE(r.relative_limit);
  EXPECT_EQ(*r.relative_limit, kDefaultRelativeLimit);
  const VehicleFile set = VehicleFile::Parse(
      "format: crossid-params/1\nvehicle: {mass: 1.37, arm_length: 0.325}\nvalidation: {limits: {rate: 3, "
      "angle: 0.2}}\n",
      "set.yaml");
  ValidateOptions s;
  LimitsFromVehicle(set, &s);
  EXPECT_EQ(s.rate_limit, 3);
  EXPECT_EQ(s.angle_limit, 0.2);
  EXPECT_EQ(s.accel_limit, 5);
  EXPECT_FALSE(s.relative_limit);
  EXPECT_EQ(s.limit_source, "the vehicle file's validation.limits");
  for (const char* bad : {"{rate: -1}", "{rate: abc}", "{relative: 0}", "{angle: .nan}"}) {
    ValidateOptions x;
    try {  // (the file's reader refuses a non-finite number itself)
      const VehicleFile b = VehicleFile::Parse(
          std::string("format: crossid-params/1\nvalidation: {limits: ") + bad + "}\n", "bad.yaml");
      LimitsFromVehicle(b, &x);
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("bad.yaml: validation.limits."), std::string::npos) << e.what();
    }
  }
}

TEST(ValidateLimits, ARelativeLimitIsAShareOfTheOutputsRange) {
  ValidateOptions o;
  o.full_model = false;
  o.models = {IdentifiedModel::kGyroCruiseRoll};
  o.relative_limit = 0.25;
  o.limit_source = "a quarter";
  const ValidationReport r = Validate(Thesis(), {Flight("cruise_roll_val.log")}, o);
  ASSERT_EQ(r.models.size(), 1u);
  const ModelValidation& m = r.models[0];
  const double range = *std::max_element(m.y.begin(), m.y.end()) - *std::min_element(m.y.begin(), m.y.end());
  EXPECT_NEAR(m.limit, 0.25 * range, 1e-12);
  EXPECT_EQ(m.limit_source, "a quarter");
  // A limit below the largest error is a reason that names where it came from.
  o.relative_limit = 0.25 * m.max_error / range;
  const ValidationReport tight = Validate(Thesis(), {Flight("cruise_roll_val.log")}, o);
  ASSERT_FALSE(tight.models[0].pass);
  EXPECT_NE(tight.models[0].reasons.front().find("(a quarter)"), std::string::npos)
      << tight.models[0].reasons.front();
}

}  // namespace
}  // namespace crossid
