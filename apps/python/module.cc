#include "module.h"

#include "common/error.h"

namespace crossid::python {

py::array_t<double> ArrayOf(std::vector<double>&& values) {
  auto* owned = new std::vector<double>(std::move(values));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  return py::array_t<double>({static_cast<py::ssize_t>(owned->size())}, {sizeof(double)}, owned->data(),
                             free_when_done);
}

}  // namespace crossid::python

PYBIND11_MODULE(_crossid, m) {
  namespace py = pybind11;
  m.doc() = "crossid's library: readers, identification, frequency responses, the vehicle file";
  // crossid::Error (bad input: the one-line message naming the file) as crossid.Error; the command
  // wrappers raise UsageError (exit status 2) and VerdictError (3) from the Python side.
  static py::exception<crossid::Error> error(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const crossid::Error& e) {
      error(e.what());
    }
  });
  crossid::python::BindIo(m);
  crossid::python::BindRun(m);
  crossid::python::BindModel(m);
}
