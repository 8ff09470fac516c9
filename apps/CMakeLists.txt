add_subdirectory(crossid)
# The Python module (docs/python.md): built when pybind11 and Python's headers are found.
option(CROSSID_PYTHON "Build the Python module (pybind11)" ON)
if(CROSSID_PYTHON AND NOT CROSSID_SANITIZE)
  add_subdirectory(python)
endif()
