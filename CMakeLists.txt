# crossid: system identification workbench for a cross-style quadrotor.
cmake_minimum_required(VERSION 3.22)
project(crossid VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CROSSID_BUILD_TESTS "Build the unit and CLI tests" ON)
option(CROSSID_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(CROSSID_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(CROSSID_WERROR "Treat compiler warnings as errors (scripts/test.sh builds with it)" OFF)
option(CROSSID_PARSERS_ONLY "Build only the parser libraries and their tests (sanitizer build)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(CROSSID_WERROR)
  add_compile_options(-Werror)
endif()
if(CROSSID_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
  # The checks the numeric stages and their tests are built without (lib/CMakeLists.txt says why).
  set(CROSSID_NUMERIC_SANITIZE_EXCEPTIONS -fno-sanitize=alignment,null,vptr,object-size,pointer-overflow)
endif()

include(GNUInstallDirs)
find_package(fmt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
# The fleet's results database (SQLite) and its content hashes (OpenSSL's libcrypto, SHA-256).
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
# Boost: Math's distributions (the residual tests' quantiles) in lib/, ProgramOptions in apps/.
find_package(Boost REQUIRED)

add_subdirectory(lib)
if(NOT CROSSID_PARSERS_ONLY)
  find_package(Boost REQUIRED COMPONENTS program_options)
  add_subdirectory(apps)
endif()

if(CROSSID_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

# Installation: the program, the libraries, their headers and a CMake package config so
# that another project can find_package(crossid) and link crossid::log, crossid::vehicle ...
include(CMakePackageConfigHelpers)
install(EXPORT crossidTargets NAMESPACE crossid:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/crossid)
configure_package_config_file(cmake/crossidConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/crossidConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/crossid)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/crossidConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/crossidConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/crossidConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/crossid)
