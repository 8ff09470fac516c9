// An identified model as the estimator's ProcessModel: its frequency response (the model's own
// state-space matrices, lib/model/models.h) and its response from rest (lib/model/simulate.h).
#include <fmt/format.h>
#include <pybind11/complex.h>
#include <pybind11/stl.h>

#include <map>
#include <utility>

#include "common/error.h"
#include "fit/estimator.h"
#include "fit/experiments.h"
#include "model/models.h"
#include "model/simulate.h"
#include "module.h"

namespace crossid::python {
namespace {

template <std::size_t... I>
ProcessModel AlternativeAt(int index, std::index_sequence<I...>) {
  ProcessModel out;
  ((index == static_cast<int>(I) ? (out = std::variant_alternative_t<I, ProcessModel>{}, 0) : 0), ...);
  return out;
}

// The model identify names ("gyro-cruise-roll", "thrust", or a process model's structure "P2D") with
// the parameters it reported.
ProcessModel ModelOf(const std::string& model, const std::string& structure,
                     const std::map<std::string, double>& parameters) {
  int index = 0;
  if (!structure.empty()) {
    bool delay = false;
    const auto s = ParseProcessStructure(structure, &delay);
    if (!s) throw Error(fmt::format("structure {}: not one of {}", structure, ProcessStructureSyntax()));
    index = ProcessKind(*s).model;
  } else {
    const IdentifiedModel id = ParseModelName(model);
    if (id == IdentifiedModel::kYaw)
      throw Error(
          "the yaw model (eq. 3.23) needs the vehicle's inertias and rotor: simulate it with "
          "crossid.simulate on the vehicle file");
    index = SpecOf(id).kind.model;
  }
  const ProcessModel like =
      AlternativeAt(index, std::make_index_sequence<std::variant_size_v<ProcessModel>>());
  std::vector<double> values;
  for (const std::string& n : ParameterNames(like)) {
    const auto it = parameters.find(n);
    if (it == parameters.end()) {
      // A structure without a delay has none to give; every other parameter must be there.
      if (n == "Td" || n == "delay" || n == "delay_f") {
        values.push_back(0.0);
        continue;
      }
      throw Error(fmt::format("the model's parameter {} is missing", n));
    }
    values.push_back(it->second);
  }
  return WithParameterValues(like, values);
}

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

}  // namespace

void BindModel(py::module_& m) {
  m.def(
      "_frequency_response",
      [](const std::string& model, const std::string& structure, const std::map<std::string, double>& p,
         Array w) {
        const ProcessModel pm = ModelOf(model, structure, p);
        py::array_t<std::complex<double>> out(w.size());
        auto o = out.mutable_unchecked<1>();
        const double* wp = w.data();
        for (py::ssize_t k = 0; k < w.size(); ++k) o(k) = FrequencyResponse(pm, wp[k]);
        return out;
      },
      py::arg("model"), py::arg("structure"), py::arg("parameters"), py::arg("w"));
  m.def(
      "_simulate_model",
      [](const std::string& model, const std::string& structure, const std::map<std::string, double>& p,
         Array u, double h, bool zoh) {
        const ProcessModel pm = ModelOf(model, structure, p);
        try {
          return ArrayOf(SimulateFromRest(
              pm, std::span<const double>(u.data(), static_cast<std::size_t>(u.size())), h, {}, zoh));
        } catch (const std::invalid_argument& e) {
          throw Error(e.what());
        }
      },
      py::arg("model"), py::arg("structure"), py::arg("parameters"), py::arg("u"), py::arg("h"),
      py::arg("zoh"));
}

}  // namespace crossid::python
