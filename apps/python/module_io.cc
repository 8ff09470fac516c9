// Datasets and readers: every format crossid reads, as NumPy arrays. A Dataset's channels are
// viewed, not copied (the arrays keep the Dataset alive); a reader's columns are moved into their
// arrays.
#include <fmt/format.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>

#include "blackbox/blackbox.h"
#include "cli.h"
#include "common/csv.h"
#include "common/error.h"
#include "dataflash/dataflash.h"
#include "dataset/channels.h"
#include "dataset/dataset.h"
#include "importers/importers.h"
#include "log/log_reader.h"
#include "log/log_writer.h"
#include "module.h"
#include "ulog/ulog.h"

namespace crossid::python {
namespace {

using DatasetPtr = std::shared_ptr<Dataset>;

// A read-only view of `v` whose base is `owner` (the Python Dataset): no copy, and the Dataset
// lives as long as the array does.
py::array_t<double> View(std::span<const double> v, py::handle owner) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size())}, {sizeof(double)}, v.data(), owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A channel from an array. An array of float64 in one contiguous block is not copied: the samples
// are its memory, and the dataset holds a reference to it (released with the GIL held, whichever
// thread lets the last samples go). Any other array (ints, float32, a strided slice, a list) is
// converted once by NumPy into a new array, which the dataset then holds the same way. `copy`: the
// dataset's own copy, whatever the array.
Samples FromArray(py::handle obj, const std::string& what, bool copy) {
  const DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw Error(what + ": not an array of numbers");
  if (a.ndim() != 1) throw Error(what + ": a one-dimensional array is needed");
  const std::span<const double> values(a.data(), static_cast<std::size_t>(a.size()));
  if (copy) return std::vector<double>(values.begin(), values.end());
  auto* ref = new py::object(a);
  const std::shared_ptr<const void> owner(ref, [](const py::object* r) {
    if (!Py_IsInitialized()) return;  // the interpreter is gone with its arrays
    const py::gil_scoped_acquire gil;
    delete r;
  });
  return Samples::Borrow(values, owner);
}

py::dict MetadataOf(const Dataset& d) {
  py::dict out;
  for (const auto& [k, v] : d.metadata().entries()) out[py::str(k)] = v;
  return out;
}

DatasetPtr FromArrays(py::object t, py::dict channels, py::dict metadata, std::string source, bool copy) {
  auto d = std::make_shared<Dataset>(source);
  d->set_t(FromArray(t, source + ": t", copy));
  for (auto [k, v] : channels) {
    const std::string name = py::str(k);
    Samples values = FromArray(v, source + ": " + name, copy);
    if (values.size() != d->size())
      throw Error(source, fmt::format("channel {} has {} samples, t has {}", name, values.size(), d->size()));
    d->AddChannel(name, std::move(values));
  }
  for (auto [k, v] : metadata) d->metadata().Set(py::str(k), py::str(v));
  // The same checks as a log read from a file: t strictly increasing and finite.
  for (std::size_t i = 0; i < d->size(); ++i) {
    if (!std::isfinite(d->t()[i]) || (i > 0 && !(d->t()[i] > d->t()[i - 1])))
      throw Error(source, fmt::format("t must be finite and strictly increasing (sample {})", i));
  }
  return d;
}

py::dict UlogToPython(UlogFile&& u) {
  py::dict topics;
  for (UlogTopic& t : u.topics) {
    if (t.Rows() == 0) continue;  // subscribed, never logged: pyulog lists only topics with data
    py::dict cols;
    for (std::size_t j = 0; j < t.fields.size() && j < t.columns.size(); ++j)
      cols[py::str(t.fields[j].name)] = ArrayOf(std::move(t.columns[j]));
    const std::string key = t.multi_id == 0 ? t.name : fmt::format("{}_{}", t.name, t.multi_id);
    topics[py::str(key)] = cols;
  }
  py::list messages;
  for (const auto& msg : u.messages) messages.append(py::make_tuple(msg.timestamp, msg.level, msg.text));
  py::dict out;
  out["topics"] = topics;
  out["parameters"] = u.parameters;
  out["info"] = u.info;
  out["messages"] = messages;
  out["warnings"] = u.warnings;
  out["start_timestamp"] = u.start_timestamp;
  out["dropouts"] = u.dropouts;
  return out;
}

py::dict DataflashToPython(const DataflashLog& log) {
  py::dict types;
  for (const DataflashType& t : log.types) {
    if (!t.decodable || !t.kept || t.count == 0) continue;
    py::dict cols;
    for (std::size_t c = 0; c < t.columns.size(); ++c) {
      const char f = t.format[c];
      const int ci = static_cast<int>(c);
      if (f == 'n' || f == 'N' || f == 'Z' || f == 'a') {
        py::list texts;
        for (std::size_t r = 0; r < t.count; ++r) texts.append(log.Text(t, r, ci));
        cols[py::str(t.columns[c])] = texts;
      } else {
        std::vector<double> v(t.count);
        for (std::size_t r = 0; r < t.count; ++r) v[r] = log.Value(t, r, ci);
        cols[py::str(t.columns[c])] = ArrayOf(std::move(v));
      }
    }
    types[py::str(t.name)] = cols;
  }
  py::dict out;
  out["types"] = types;
  out["parameters"] = log.parameters;
  out["warnings"] = log.warnings;
  return out;
}

}  // namespace

void BindIo(py::module_& m) {
  py::class_<Dataset, DatasetPtr>(m, "Dataset", R"(A flight: named channels on one time base t (seconds).

Channels are NumPy views of the dataset's own memory (read-only, no copy); a view keeps the
dataset alive.)")
      .def_static(
          "from_arrays", &FromArrays, py::arg("t"), py::arg("channels"), py::arg("metadata") = py::dict(),
          py::arg("source") = "<memory>", py::arg("copy") = false,
          "A dataset from arrays: float64 contiguous arrays are shared, not copied (copy=True: copied).")
      .def_property_readonly("source", &Dataset::source)
      .def_property_readonly("t", [](py::object self) { return View(self.cast<const Dataset&>().t(), self); })
      .def_property_readonly("channels",
                             [](const Dataset& d) {
                               std::vector<std::string> names;
                               for (const auto& c : d.channels()) names.push_back(c.name);
                               return names;
                             })
      .def_property_readonly("metadata", &MetadataOf)
      .def_property_readonly("units",
                             [](const Dataset& d) {
                               py::dict out;
                               out["t"] = "s";
                               for (const auto& c : d.channels()) {
                                 const std::string_view u = ChannelUnit(c.name);
                                 if (!u.empty()) out[py::str(c.name)] = std::string(u);
                               }
                               return out;
                             })
      .def(
          "__getitem__",
          [](py::object self, const std::string& name) {
            return View(self.cast<const Dataset&>().Get(name), self);
          },
          py::arg("name"))
      .def("__contains__",
           [](const Dataset& d, const std::string& name) { return name == "t" || d.Has(name); })
      .def("__len__", &Dataset::size)
      .def("__repr__",
           [](const Dataset& d) {
             return fmt::format("<crossid.Dataset {}: {} samples, {} channels>", d.source(), d.size(),
                                d.channels().size());
           })
      .def(
          "write", [](const Dataset& d, const std::string& path) { WriteLogFile(d, path); }, py::arg("path"),
          "Writes the dataset as a crossid log (atomically; numbers round-trip exactly).");

  m.def(
      "_read_log",
      [](const std::string& path, std::vector<std::string> columns, bool skip_bad_lines) {
        LogReadOptions o;
        o.columns = std::move(columns);
        o.skip_bad_lines = skip_bad_lines;
        LogReadResult r = ReadLog(path, o);
        const std::vector<std::string> warnings =
            cli::ReadWarnings(path, r.report);  // as the program says them
        return py::make_tuple(std::make_shared<Dataset>(std::move(r.data)), warnings);
      },
      py::arg("path"), py::arg("columns"), py::arg("skip_bad_lines"));
  m.def(
      "_read_ulog", [](const std::string& path) { return UlogToPython(ReadUlog(path)); }, py::arg("path"));
  m.def(
      "_read_dataflash",
      [](const std::string& path, std::vector<std::string> types) {
        return DataflashToPython(ReadDataflash(path, {std::move(types)}));
      },
      py::arg("path"), py::arg("types"));
  m.def(
      "_read_blackbox",
      [](const std::string& path, int log) {
        std::vector<BlackboxLog> logs = ReadBlackboxLogs(path, false);
        if (log < 1 || static_cast<std::size_t>(log) > logs.size())
          throw Error(path, fmt::format("has {} logs: log must be 1 to {}", logs.size(), logs.size()));
        const BlackboxLog& l = logs[static_cast<std::size_t>(log - 1)];
        py::dict fields;
        for (std::size_t j = 0; j < l.i.size(); ++j) {
          std::vector<double> v(l.rows());
          for (std::size_t r = 0; r < l.rows(); ++r) v[r] = static_cast<double>(l.Value(r, j));
          fields[py::str(l.i.names[j])] = ArrayOf(std::move(v));
        }
        py::dict headers;
        for (const auto& [k, v] : l.headers) headers[py::str(k)] = v;
        py::dict out;
        out["fields"] = fields;
        out["headers"] = headers;
        out["warnings"] = l.warnings;
        out["logs"] = logs.size();
        return out;
      },
      py::arg("path"), py::arg("log"));
  m.def(
      "_read_csv",
      [](const std::string& path) {
        CsvOptions o;
        o.allow_text_columns = true;
        CsvTable t = ReadCsv(path, o);
        py::dict out;
        for (std::size_t i = 0; i < t.names.size(); ++i)
          out[py::str(t.names[i])] = ArrayOf(std::move(t.columns[i]));
        return out;
      },
      py::arg("path"));
  m.def(
      "_import_flight",
      [](const std::vector<std::string>& files, double rate, const std::map<std::string, int>& instances,
         int systemid, int log, const std::string& profile) {
        ImportOptions o;
        o.rate_hz = rate;
        o.instances = instances;
        o.systemid = systemid;
        o.log = log;
        o.profile = profile == "px4"          ? ImportProfile::kPx4
                    : profile == "betaflight" ? ImportProfile::kBetaflight
                                              : ImportProfile::kAuto;
        return std::make_shared<Dataset>(ImportFlight(files, o));
      },
      py::arg("files"), py::arg("rate"), py::arg("instances"), py::arg("systemid"), py::arg("log"),
      py::arg("profile"));
}

}  // namespace crossid::python
