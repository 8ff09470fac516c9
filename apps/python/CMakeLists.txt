# The Python module `crossid` (docs/python.md): _crossid (pybind11) and the package around it, laid
# out in the build tree as it is installed (build/python/crossid/), so PYTHONPATH=build/python runs it.
# Debian's python3 (whose NumPy and pandas the module is used with) unless another is named.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 CONFIG QUIET)
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "crossid: the Python module is not built (pybind11-dev and python3-dev are needed)")
  return()
endif()
set(pkg ${CMAKE_BINARY_DIR}/python/crossid)
pybind11_add_module(_crossid NO_EXTRAS module.cc module_io.cc module_run.cc module_model.cc)
target_link_libraries(_crossid PRIVATE crossid_cli)
set_target_properties(_crossid PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${pkg})
set(py_files __init__.py __init__.pyi py.typed)
foreach(f ${py_files})
  configure_file(crossid/${f} ${pkg}/${f} COPYONLY)
endforeach()
# Where Debian's python3 looks under the install prefix (/usr/local/lib/python3.11/dist-packages).
set(CROSSID_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
  CACHE STRING "where the Python package is installed, under the prefix")
install(TARGETS _crossid LIBRARY DESTINATION ${CROSSID_PYTHON_INSTALL_DIR}/crossid COMPONENT python)
foreach(f ${py_files})
  install(FILES ${pkg}/${f} DESTINATION ${CROSSID_PYTHON_INSTALL_DIR}/crossid COMPONENT python)
endforeach()
