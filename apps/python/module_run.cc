// Commands run in-process (identify, frf, step, margins, simulate, validate, preprocess, tune, ...):
// the program's own code, its options as the command line takes them, datasets in memory read as
// logs (MemoryLogs), stdout and stderr captured; and the vehicle file as Python objects.
#include <fmt/format.h>
#include <pybind11/stl.h>
#include <yaml-cpp/yaml.h>

#include <iostream>
#include <memory>
#include <sstream>

#include "cli.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numbers.h"
#include "dataset/dataset.h"
#include "log/log_reader.h"
#include "module.h"
#include "vehicle/vehicle_file.h"

namespace crossid::python {
namespace {

// std::cout and std::cerr into strings for the object's lifetime.
class Capture {
 public:
  Capture() : out_(std::cout.rdbuf(out_text_.rdbuf())), err_(std::cerr.rdbuf(err_text_.rdbuf())) {}
  ~Capture() {
    std::cout.rdbuf(out_);
    std::cerr.rdbuf(err_);
  }
  Capture(const Capture&) = delete;
  Capture& operator=(const Capture&) = delete;
  std::string out() const { return out_text_.str(); }
  std::string err() const { return err_text_.str(); }

 private:
  std::ostringstream out_text_, err_text_;
  std::streambuf* out_;
  std::streambuf* err_;
};

py::tuple Run(const std::vector<std::string>& command, const std::vector<std::string>& args,
              const std::map<std::string, std::shared_ptr<Dataset>>& logs) {
  if (command.empty()) throw Error("no command given");
  const cli::Command* cmd = command.size() == 2 && command[0] == "identify"
                                ? cli::FindModel(command[0], command[1])
                                : (command.size() == 1 ? cli::FindCommand(command[0]) : nullptr);
  std::string name;
  for (const auto& w : command) name += (name.empty() ? "" : " ") + w;
  if (!cmd) throw Error("no command crossid " + name);
  std::vector<std::pair<std::string, const Dataset*>> memory;
  for (const auto& [n, d] : logs) memory.emplace_back(n, d.get());
  const MemoryLogs registered(std::move(memory));
  const Capture capture;
  const int status = cli::RunCommand(*cmd, name, args);
  return py::make_tuple(status, py::bytes(capture.out()), py::bytes(capture.err()));
}

py::object FromYaml(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: {
      py::dict d;
      for (const auto& kv : n) d[py::str(kv.first.as<std::string>())] = FromYaml(kv.second);
      return d;
    }
    case YAML::NodeType::Sequence: {
      py::list l;
      for (const auto& v : n) l.append(FromYaml(v));
      return l;
    }
    case YAML::NodeType::Scalar: {
      const std::string s = n.Scalar();
      if (n.Tag() != "!" && !s.empty()) {
        if (const auto v = ParseDouble(s)) return py::float_(*v);
        if (s == "true") return py::bool_(true);
        if (s == "false") return py::bool_(false);
      }
      return py::str(s);
    }
    default:
      return py::none();
  }
}

YAML::Node ToYaml(py::handle o, const std::string& where) {
  if (py::isinstance<py::dict>(o)) {
    YAML::Node n(YAML::NodeType::Map);
    for (auto [k, v] : o.cast<py::dict>()) {
      const std::string key = py::str(k);
      n[key] = ToYaml(v, where.empty() ? key : where + "." + key);
    }
    return n;
  }
  if (py::isinstance<py::list>(o) || py::isinstance<py::tuple>(o)) {
    YAML::Node n(YAML::NodeType::Sequence);
    for (auto v : o) n.push_back(ToYaml(v, where));
    return n;
  }
  if (py::isinstance<py::bool_>(o)) return YAML::Node(o.cast<bool>() ? "true" : "false");
  if (py::isinstance<py::int_>(o) || py::isinstance<py::float_>(o)) return NumberNode(o.cast<double>());
  if (py::isinstance<py::str>(o)) return YAML::Node(o.cast<std::string>());
  throw Error(fmt::format("{}: a vehicle file holds numbers, text, lists and dicts, not {}", where,
                          std::string(py::str(o.get_type().attr("__name__")))));
}

}  // namespace

void BindRun(py::module_& m) {
  m.def("_run", &Run, py::arg("command"), py::arg("args"), py::arg("logs"),
        "Runs `crossid COMMAND ARGS...` in this process: (exit status, stdout, stderr).");
  m.def(
      "_load_vehicle",
      [](const std::string& path) {
        const VehicleFile v = VehicleFile::Load(path);  // checked as every command checks it
        return FromYaml(v.root);
      },
      py::arg("path"));
  m.def(
      "_save_vehicle",
      [](py::dict data, const std::string& path) {
        const std::string text = EmitVehicleYaml(ToYaml(data, ""));
        VehicleFile::Parse(text, path);  // nothing is written that the commands would refuse
        WriteFileAtomically(path, text);
      },
      py::arg("data"), py::arg("path"));
}

}  // namespace crossid::python
