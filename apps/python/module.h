// The Python module `crossid` (docs/python.md): the C++ part, _crossid, bound with pybind11. Each
// file binds one part: datasets and readers (module_io.cc), commands run in-process and the vehicle
// file (module_run.cc), models (module_model.cc). The Python package (crossid/__init__.py) builds
// the user's API on them.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>
#include <vector>

namespace crossid::python {

namespace py = pybind11;

void BindIo(py::module_& m);
void BindRun(py::module_& m);
void BindModel(py::module_& m);

/// A NumPy array over `values`, owned by them: the vector is moved into the array's capsule (no copy).
py::array_t<double> ArrayOf(std::vector<double>&& values);

}  // namespace crossid::python
