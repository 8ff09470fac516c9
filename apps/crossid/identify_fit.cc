#include "identify_fit.h"

#include <fmt/format.h>

#include <iostream>
#include <variant>

#include "common/numbers.h"
#include "report/report.h"

namespace crossid::cli {

// What to do about a fit that is not usable, by the options this job's command has: a gyro model
// its mode and axis, --delay (first order) and --tie-poles (hover roll and pitch); thrust --delay;
// a process model its --structure and channels.
std::string WhatToDo(const FitJob& job, const FitProblem& p) {
  const IdentifiedModel m = job.spec.model;
  const bool process = m == IdentifiedModel::kProcess, thrust = m == IdentifiedModel::kThrust,
             yaw = m == IdentifiedModel::kYaw, gyro = !process && !thrust && !yaw;
  const bool two_poles = job.structure.kind == ModelKind::kSecondOrder;
  // The options that add what the model may lack, as this command names them.
  std::string more;
  if (process) {
    more = "try another --structure (D for a delay, another pole, a zero)";
  } else if (two_poles) {
    more = "try --tie-poles";
  } else if ((gyro || thrust) && !job.structure.estimate_delay) {
    more = "try --delay";
  }
  const std::string channels = gyro      ? "check the gyro mode and axis"
                               : process ? "check --input and --output"
                               : thrust  ? "check the motor channels (docs/log-format.md)"
                                         : "check the rotor numbering (docs/log-format.md)";
  const auto list = [](std::initializer_list<std::string> parts) {
    std::string out;
    for (const std::string& x : parts) {
      if (!x.empty()) out += (out.empty() ? "" : ", ") + x;
    }
    return out;
  };
  switch (p.kind) {
    case FitProblem::Kind::kNotConverged:
      return "check that the log holds the model's input and output, or try --lowpass to remove noise";
    case FitProblem::Kind::kAtLowerBound:
      return process ? "try a structure with fewer poles, or sample faster" : "sample faster";
    case FitProblem::Kind::kAtUpperBound:
      return list({channels, "choose a window with --range"});
    case FitProblem::Kind::kDelayAtRangeEnd:
      return "raise --max-delay, or check that input and output belong together";
    case FitProblem::Kind::kBelowMinimumFit:
      return list({"try --lowpass", more, "lower --min-fit"}) + "; nothing written";
    case FitProblem::Kind::kWrongSign:
      return "";
    case FitProblem::Kind::kInputDependent:
      return list({channels, more, "fly a longer sweep"}) + "; nothing written";
    case FitProblem::Kind::kUndetermined:
      if (p.message.find("below one sample") != std::string::npos)  // verdict.h: a lag the rate cannot see
        return process ? "fit a --structure with one pole fewer, or sample faster; nothing written"
                       : "sample faster; nothing written";
      return "fly a longer or stronger sweep of this axis, or fit several logs together; nothing written";
    case FitProblem::Kind::kAboveMaximumCost:
      return "";
    case FitProblem::Kind::kNotOneRegime:
      return "cut the flight to the range named (--range), or fit the flight's other logs; nothing written";
  }
  return "";
}

// An experiment's irregular stretches (preprocess/regimes.h), for --json: kind, times, channel, peak.
nlohmann::json IrregularJson(const Experiment& e) {
  nlohmann::json out = nlohmann::json::array();
  for (const IrregularStretch& s : e.irregular) {
    const char* kind = s.kind == IrregularStretch::Kind::kFullScale    ? "full-scale"
                       : s.kind == IrregularStretch::Kind::kMotorLimit ? "motor-limit"
                                                                       : "idle";
    out.push_back({{"kind", kind},
                   {"t0", e.t0 + static_cast<double>(s.begin) * e.h},
                   {"t1", e.t0 + static_cast<double>(s.end - 1) * e.h},
                   {"channel", s.channel},
                   {"peak", s.peak}});
  }
  return out;
}

// A refused time-domain fit whose residuals show the input reacting to the output by more than the
// feedback bar: the data are closed-loop, which biases every time-domain structure (issue 28: on an
// X8's SystemID flight every structure was refused, fit 2-6 %), so the advice is the frequency
// domain over the excited band, through the loop's reference where the command takes one.
std::string ClosedLoopAdvice(const FitJob& job, const FitResult& r) {
  if (!r.analysed || !r.residuals.feedback) return "";
  return fmt::format(
      " (and the input reacts to the output, {:.0f} % of it: the data are closed-loop, the input a "
      "controller's answer to the output, which biases every time-domain structure; fit in the frequency "
      "domain over the excited band: --domain frequency{})",
      r.residuals.feedback_percent,
      job.spec.model == IdentifiedModel::kYaw
          ? ""
          : ", with --reference CH for the loop's setpoint or injected sweep");
}

// The problems' messages, for --json's "reasons" (both domains' fits).
std::vector<std::string> Reasons(const std::vector<FitProblem>& problems) {
  std::vector<std::string> out;
  for (const FitProblem& p : problems) out.push_back(p.message);
  return out;
}

// The text output's last line: where the fit went, or why it did not.
std::string WrittenLine(bool usable, bool dry, const std::string& vpath, const std::string& section) {
  const char* what = !usable ? "not written (not usable)" : dry ? "not written (--dry-run)" : "written to";
  return fmt::format("  {} {}: {}\n", what, vpath, section);
}

// The vehicle-file update of a fit, from the typed writers of lib/vehicle.
YAML::Node VehicleUpdate(const FitJob& job, const FitResult& r, const FitRecord& rec) {
  const bool with_delay = job.structure.estimate_delay;
  YAML::Node sec;
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        const M& sd = std::get<M>(r.model_std);
        if constexpr (std::is_same_v<M, GyroHover<>>) {
          sec = GyroHoverSection(m, sd, rec);
        } else if constexpr (std::is_same_v<M, FirstOrderRate<>>) {
          sec = FirstOrderRateSection(m, sd, with_delay, rec);
        } else if constexpr (std::is_same_v<M, RotorThrust<>>) {
          sec = RotorThrustKeys(m, sd, with_delay, rec);
        } else if constexpr (requires { M::kStructure; }) {
          if (IsReduced(m)) {  // P1 with its lag below a sample: written as the P0 it reduces to
            const ProcessModel gain = Reduced(m);
            const std::vector<double> s = ParameterValues(sd);  // K, Tp1 (none), Td
            sec = ProcessSection(gain, WithParameterValues(gain, {s.front(), s.back()}), with_delay,
                                 with_delay ? "P0D" : "P0", job.spec.input, job.spec.output, rec);
          } else {
            sec = ProcessSection(m, sd, with_delay, job.spec.equation, job.spec.input, job.spec.output, rec);
          }
        } else {
          sec = YawTorqueKeys(m, sd, rec);
        }
      },
      r.model);
  return UpdateAt(job.section, sec);
}

std::string Join(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// The fit as one JSON object (docs/identification.md).
nlohmann::json FitJson(const FitJob& job, const FitResult& r, const std::vector<Experiment>& ex,
                       const std::string& vpath, bool dry) {
  nlohmann::json j;
  j["model"] = job.spec.name;
  j["equation"] = job.spec.equation;
  j["vehicle"] = vpath;
  j["section"] = job.section;
  j["written"] = !dry && r.IsUsable();
  std::vector<std::string> names;
  for (const ParameterEstimate& p : r.parameters) {
    j["parameters"][p.name] = {
        {"value", p.value},
        {"std", JsonNumber(p.std)},
        {"std_corrected", JsonNumber(p.std)},  // the spec's name for the corrected one, which "std" is
        {"std_white", JsonNumber(p.std_white)}};
    names.push_back(p.name);
  }
  nlohmann::json corr = nlohmann::json::array();
  for (Eigen::Index a = 0; a < r.correlation.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < r.correlation.cols(); ++b) row.push_back(JsonNumber(r.correlation(a, b)));
    corr.push_back(row);
  }
  j["correlation"] = {{"names", names}, {"matrix", corr}};
  j["fit"] = r.fit_percent;
  j["rmse"] = r.rmse;
  j["noise_std"] = r.noise_std;
  j["iterations"] = r.iterations;
  j["usable"] = r.IsUsable();
  // A one-pole model whose lag is below a sample and undetermined: fitted and written as the gain
  // with a delay it reduces to (tau 0; a process model as P0 / P0D).
  j["reduced"] = IsReduced(r.model);
  std::vector<std::string> decided;
  for (const auto& p : r.problems) decided.push_back(p.Test());
  if (decided.empty())
    decided.push_back(r.analysed ? "all tests passed"
                                 : "all tests passed (record too short "
                                   "for the residual tests)");
  j["decided_by"] = decided;
  j["reasons"] = Reasons(r.problems);  // why it is not usable: empty when it is
  if (r.analysed) {
    j["attainable_fit"] = JsonNumber(r.residuals.attainable_fit);
    j["residuals"] = ResidualJson(r.residuals);
  }
  std::vector<std::string> warnings;
  for (const auto& w : r.warnings) warnings.push_back(w.message);
  j["warnings"] = warnings;
  nlohmann::json exps = nlohmann::json::array();
  for (std::size_t k = 0; k < ex.size(); ++k) {
    nlohmann::json e = {{"log", ex[k].source},
                        {"t0", ex[k].t0},
                        {"t1", ex[k].t1},
                        {"samples", ex[k].y.size()},
                        {"fit", r.fit_per_experiment[k]}};
    if (!r.offset_name.empty()) e["initial"][r.offset_name] = r.initial[k].offset;  // none: not estimated
    for (std::size_t i = 0; i < r.state_names.size(); ++i)
      e["initial"][r.state_names[i]] = r.initial[k].state[i];
    e["irregular"] = IrregularJson(ex[k]);
    exps.push_back(e);
  }
  j["experiments"] = exps;
  return j;
}

// The fit as text: the parameters with their uncertainties, the fit, where it was written.
void PrintFitText(const FitJob& job, const FitResult& r, const std::vector<Experiment>& ex,
                  const std::string& vpath, bool dry, bool written_line) {
  std::size_t samples = 0;
  for (const auto& e : ex) samples += e.y.size();
  std::cout << fmt::format("{} ({}): {} experiment{}, {} samples at {:g} Hz, {} iterations\n", job.spec.name,
                           job.spec.equation, ex.size(), ex.size() > 1 ? "s" : "", samples, 1.0 / ex[0].h,
                           r.iterations);
  for (const ParameterEstimate& p : r.parameters) {
    // A relative uncertainty exists only for a non-zero estimate: "-" otherwise.
    std::cout << fmt::format("  {:<6} {:>12.6g}  +- {:<10.3g} ({}; {:.3g} if the residuals were white)\n",
                             p.name, p.value, p.std, RelativeUncertaintyText(p.value, p.std), p.std_white);
  }
  std::vector<std::string> per;
  for (double f : r.fit_per_experiment) per.push_back(fmt::format("{:.1f}", f));
  std::cout << fmt::format("  fit {:.1f} %{}, RMSE {:.4g}, residual std {:.4g}\n", r.fit_percent,
                           ex.size() > 1 ? " (per experiment " + Join(per, ", ") + ")" : "", r.rmse,
                           r.noise_std);
  if (r.analysed) {
    const ResidualAnalysis& a = r.residuals;
    std::cout << fmt::format(
        "  fit {:.1f} % of an attainable {:.1f} %: noise {:.4g} (AR({})), model error {:.1f} % of the output "
        "(bar {:g} %)\n  residuals: {}\n",
        r.fit_percent, a.attainable_fit, a.noise_std, a.noise.order(), a.model_error_percent,
        a.max_model_error, a.reading);
  }
  if (written_line) std::cout << WrittenLine(r.IsUsable(), dry, vpath, job.section);
}

void SetSectionKey(YAML::Node& update, const std::string& section, const std::string& key,
                   const YAML::Node& value) {
  // (yaml-cpp: assigning a Node writes into the node it refers to; reset moves the reference.)
  YAML::Node leaf;
  leaf.reset(update);
  std::string rest = section;
  for (std::size_t dot; (dot = rest.find('.')) != std::string::npos; rest = rest.substr(dot + 1))
    leaf.reset(leaf[rest.substr(0, dot)]);
  leaf.reset(leaf[rest]);
  leaf[key] = value;
}

}  // namespace crossid::cli
