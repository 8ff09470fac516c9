# One target per pipeline stage; each links only what it needs.
#   common  -> errors, atomic file writes, number formatting
#   dataset -> channels by name on one time base (what every stage consumes)
#   log     -> crossid text log reader and writer (produces / consumes a dataset)
#   vehicle -> the vehicle parameter file (yaml-cpp)
function(crossid_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(crossid_${name} ${ARG_SOURCES})
  add_library(crossid::${name} ALIAS crossid_${name})
  set_target_properties(crossid_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME crossid_${name})
  target_include_directories(crossid_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/lib>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/crossid>)
  target_link_libraries(crossid_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  install(TARGETS crossid_${name} EXPORT crossidTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  file(GLOB headers ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.h)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/crossid/${name})
endfunction()

crossid_library(common SOURCES common/error.cc common/atomic_file.cc common/numbers.cc common/csv.cc common/suggest.cc
  common/limits.cc common/text.cc common/ticker.cc common/memory.cc common/dot.cc common/run_info.cc
  PRIVATE_DEPS fmt::fmt ZLIB::ZLIB)
target_compile_definitions(crossid_common PRIVATE CROSSID_LIBRARY_VERSION="${PROJECT_VERSION}")
crossid_library(dataset SOURCES dataset/channels.cc dataset/dataset.cc dataset/samples.cc dataset/timing.cc dataset/summary.cc
  DEPS crossid::common PRIVATE_DEPS fmt::fmt)
crossid_library(log SOURCES log/log_reader.cc log/log_writer.cc
  DEPS crossid::dataset PRIVATE_DEPS fmt::fmt Threads::Threads)
crossid_library(vehicle SOURCES vehicle/vehicle_file.cc
  DEPS crossid::common crossid::model yaml-cpp PRIVATE_DEPS fmt::fmt)

# Preprocessing: filters, detrend, resampling, spectra, segments, hover trim (Eigen only).

crossid_library(preprocess SOURCES preprocess/filter.cc preprocess/signal.cc preprocess/preprocess.cc
  preprocess/segment.cc preprocess/trim.cc preprocess/regimes.cc
  DEPS crossid::dataset Eigen3::Eigen PRIVATE_DEPS fmt::fmt)

# Excitation: chirp profiles (eq. 3.21); no Ceres (the fit of a flown sweep is in fit/).
crossid_library(excitation SOURCES excitation/chirp.cc
  DEPS crossid::dataset PRIVATE_DEPS fmt::fmt Threads::Threads)

# Controller: the firmwares' own rate controllers as models (Betaflight 4.2's PID), read from a log's
# header and replayed on its setpoint and gyro (issue 29's closed-loop identification goes through
# them). Only the numbers: the logs are read by their readers.
crossid_library(controller SOURCES controller/betaflight_rate.cc controller/loop.cc controller/ardupilot_rate.cc controller/px4_rate.cc controller/thesis_autopilot.cc
  DEPS crossid::common Eigen3::Eigen PRIVATE_DEPS fmt::fmt)

# Model: each process model written once (named parameters, state-space matrices templated on
# the scalar, H(jw), packing) and their exact discretisation. The estimator, the flight core,
# validate, the report and the vehicle file all use it; no Ceres here.
crossid_library(model SOURCES model/models.cc model/simulate.cc DEPS Eigen3::Eigen)

# Fit: output-error identification with Ceres. The non-template core (estimator.cc: entry points;
# levenberg_marquardt, covariance, start, verdict) and two translation units per model kind,
# generated here: kind_I.cc instantiates fit/kind_fit.h for kind I, kind_I_reference.cc the dense
# Ceres reference and checks, so the kinds build in parallel. The kinds are the ProcessModel
# variant's models, then those with a tied packing (fit/kinds.h); estimator.cc checks that this
# count is theirs, so a model added to the variant without raising it fails to compile, saying so.
set(CROSSID_FIT_KIND_COUNT 14)
set(CROSSID_FIT_KINDS "")
math(EXPR last_kind "${CROSSID_FIT_KIND_COUNT} - 1")
foreach(KIND RANGE ${last_kind})
  foreach(unit kind kind_reference)
    string(REPLACE kind "kind_${KIND}" out ${unit})
    configure_file(fit/kinds/${unit}.cc.in ${CMAKE_CURRENT_BINARY_DIR}/fit/kinds/${out}.cc @ONLY)
    list(APPEND CROSSID_FIT_KINDS ${CMAKE_CURRENT_BINARY_DIR}/fit/kinds/${out}.cc)
  endforeach()
endforeach()
set_property(SOURCE fit/estimator.cc APPEND PROPERTY COMPILE_DEFINITIONS
  CROSSID_FIT_KIND_COUNT=${CROSSID_FIT_KIND_COUNT})
crossid_library(fit SOURCES fit/estimator.cc fit/levenberg_marquardt.cc fit/covariance.cc fit/start.cc
  fit/verdict.cc fit/regime_verdict.cc ${CROSSID_FIT_KINDS} fit/residuals.cc fit/experiments.cc fit/chirp_fit.cc fit/oscillation.cc
  fit/solver.cc fit/closed_loop.cc fit/closed_loop_log.cc
  DEPS crossid::dataset crossid::model crossid::excitation crossid::preprocess crossid::controller PRIVATE_DEPS Ceres::ceres fmt::fmt
  Boost::headers)

# The frequency domain: responses with coherence and random error (Welch, the composite's windows,
# two inputs, the closed loop), margins and handling qualities, step responses, and the fit of a
# model to a response (CIFER's cost) with the same verdict as the time-domain fit.
crossid_library(frequency SOURCES frequency/response.cc frequency/margins.cc frequency/step_response.cc
  frequency/fit.cc
  DEPS crossid::preprocess crossid::model crossid::fit crossid::controller PRIVATE_DEPS Ceres::ceres fmt::fmt)
# The frequency responses' FFT: pocketfft (BSD; NumPy's and SciPy's), which Debian ships as a C++
# header in python3-pythran; Eigen's kissfft when it is missing or CROSSID_POCKETFFT is OFF.
option(CROSSID_POCKETFFT "Use pocketfft's header for the frequency responses when found" ON)
find_path(CROSSID_POCKETFFT_DIR pythran/pythonic/numpy/fft/pocketfft.hpp
  HINTS /usr/lib/python3/dist-packages /usr/local/lib/python3/dist-packages)
if(CROSSID_POCKETFFT AND CROSSID_POCKETFFT_DIR)
  message(STATUS "crossid: frequency responses with pocketfft (${CROSSID_POCKETFFT_DIR})")
  target_include_directories(crossid_frequency SYSTEM PRIVATE ${CROSSID_POCKETFFT_DIR})
  set_property(SOURCE frequency/response.cc APPEND PROPERTY COMPILE_DEFINITIONS CROSSID_HAVE_POCKETFFT=1)
else()
  message(STATUS "crossid: frequency responses with Eigen's FFT (pocketfft not found or off)")
endif()

# Flight core: the full model, the gyro-in-the-loop plant, sensors, wind, pilot, autopilot and
# the simulator. No Ceres.
crossid_library(flight SOURCES flight/gyro_plant.cc flight/environment.cc flight/control.cc flight/simulator.cc
  DEPS crossid::dataset crossid::model crossid::vehicle crossid::excitation Eigen3::Eigen PRIVATE_DEPS fmt::fmt)

# The flight core flying identified process models through a flight's own controller: the closed-loop
# fit's simulation (so Ceres, kept out of crossid::flight) and the rigid body's rotation.
crossid_library(flight_process SOURCES flight/process_flight.cc
  DEPS crossid::fit crossid::controller Eigen3::Eigen PRIVATE_DEPS fmt::fmt)

# Tune: the robust design of the controllers' gains on the identified models (issue 30): loops
# linear in their gains, margins and time responses, Ceres on the targets' hinges; the chapter-4
# autopilot's loops as tuning problems.
crossid_library(tune SOURCES tune/loop_responses.cc tune/design.cc tune/autopilot_loops.cc tune/verify.cc tune/firmware_loops.cc
  DEPS crossid::flight crossid::frequency crossid::vehicle crossid::controller crossid::dataset PRIVATE_DEPS Ceres::ceres fmt::fmt)

# Validation: models against flights, residual tests, the full-model check, a verdict.
crossid_library(validate SOURCES validate/validate.cc
  DEPS crossid::fit crossid::flight crossid::vehicle crossid::log PRIVATE_DEPS fmt::fmt)

# The interactive reports' browser plotting library, uPlot (MIT), pinned in report/web/package-lock.json:
# npm installs it into the build folder at configure time and the program embeds it with the page's
# own script and style, so that a report opens offline from its file.
set(CROSSID_WEB_DIR ${CMAKE_CURRENT_BINARY_DIR}/report-web)
set(CROSSID_UPLOT ${CROSSID_WEB_DIR}/node_modules/uplot)
set(lock ${CMAKE_CURRENT_SOURCE_DIR}/report/web/package-lock.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${lock} ${CMAKE_CURRENT_SOURCE_DIR}/report/web/package.json)
if(NOT EXISTS ${CROSSID_UPLOT}/dist/uPlot.iife.min.js OR ${lock} IS_NEWER_THAN ${CROSSID_UPLOT}/package.json)
  find_program(CROSSID_NPM npm)
  if(NOT CROSSID_NPM)
    message(FATAL_ERROR "npm is needed to install the reports' plotting library (apt-get install npm; scripts/setup.sh does)")
  endif()
  file(COPY report/web/package.json report/web/package-lock.json DESTINATION ${CROSSID_WEB_DIR})
  execute_process(COMMAND ${CROSSID_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${CROSSID_WEB_DIR} RESULT_VARIABLE npm_rc)
  if(NOT npm_rc EQUAL 0 OR NOT EXISTS ${CROSSID_UPLOT}/dist/uPlot.iife.min.js)
    message(FATAL_ERROR "npm ci in ${CROSSID_WEB_DIR} failed: the reports' plotting library (uplot, lib/report/web/package-lock.json) is not installed")
  endif()
endif()
set(report_assets
  kUplotJs=${CROSSID_UPLOT}/dist/uPlot.iife.min.js kUplotCss=${CROSSID_UPLOT}/dist/uPlot.min.css
  kUplotLicense=${CROSSID_UPLOT}/LICENSE
  kPageJs=${CMAKE_CURRENT_SOURCE_DIR}/report/web/report.js kPageCss=${CMAKE_CURRENT_SOURCE_DIR}/report/web/report.css)
set(asset_files)
foreach(a ${report_assets})
  string(REGEX REPLACE "^[^=]*=" "" f "${a}")
  list(APPEND asset_files ${f})
endforeach()
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc
  COMMAND ${CMAKE_COMMAND} "-DASSETS=${report_assets}" -DOUT=${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc
    -P ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  DEPENDS ${asset_files} ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  COMMENT "Embedding the report's uPlot and page script" VERBATIM)

# Report: the interactive page (uPlot, data decimated to min/max envelopes) and gnuplot figures (SVG +
# PNG, with their .gp and .dat) for papers.
crossid_library(report SOURCES report/plot.cc report/envelope.cc report/page.cc report/report.cc report/tune_report.cc report/view.cc
  ${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc
  DEPS crossid::validate crossid::frequency crossid::tune PRIVATE_DEPS crossid::preprocess fmt::fmt)

# Ground experiments: trifilar inertia, CG, thrust stand (section 3.3.1).
crossid_library(ground SOURCES ground/ground.cc
  DEPS crossid::log yaml-cpp Eigen3::Eigen PRIVATE_DEPS crossid::fit fmt::fmt)

# PX4 ULog reader (from the public file-format specification).
crossid_library(ulog SOURCES ulog/ulog.cc DEPS crossid::common PRIVATE_DEPS fmt::fmt)
# ArduPilot DataFlash (.bin) logs: the self-describing FMT format.
crossid_library(dataflash SOURCES dataflash/dataflash.cc DEPS crossid::common PRIVATE_DEPS fmt::fmt)

# Betaflight / INAV blackbox (.bbl, .BFL) logs: the predictor / encoding format.
crossid_library(blackbox SOURCES blackbox/blackbox.cc DEPS crossid::common PRIVATE_DEPS fmt::fmt)

# Importers: PX4 ULog, PX4 ulog2csv CSV, ArduPilot DataFlash and Betaflight blackbox_decode CSV to a
# crossid dataset.
crossid_library(importers SOURCES importers/importers.cc
  DEPS crossid::dataset crossid::ulog crossid::dataflash crossid::blackbox PRIVATE_DEPS crossid::controller fmt::fmt)

# Fleet: a manifest's jobs, their results database (SQLite) and the drift of each vehicle's parameters
# over its flights (EWMA and CUSUM charts); above every stage, it runs identifications, not their numbers.
crossid_library(fleet SOURCES fleet/manifest.cc fleet/content_hash.cc fleet/results_db.cc fleet/trend.cc
  DEPS crossid::common PRIVATE_DEPS SQLite::SQLite3 OpenSSL::Crypto yaml-cpp fmt::fmt)

# Serial driver: the INS packet codec, the Pololu servo protocols (pure), the POSIX port. No Ceres.
crossid_library(serial SOURCES serial/ins_packet.cc serial/ins_log.cc serial/servo.cc serial/port.cc
  DEPS crossid::common crossid::log PRIVATE_DEPS fmt::fmt)

# Under the sanitizers, UBSan's null, alignment, vptr, object-size and pointer-overflow checks on
# every reference into Eigen's and Ceres' Jet templates more than double the numeric stages'
# compile (a model kind's unit 81 s -> 36 s at -O1 here): those stages are built without them (ASan
# still checks every access, and the rest of UBSan, overflow, bounds, shifts, division, enums,
# unreachable and return, stays on). The readers of logs and files, whose input is anybody's, and
# the program keep all of UBSan.
if(CROSSID_SANITIZE)
  foreach(stage fit preprocess flight ground model validate report tune)
    if(TARGET crossid_${stage})
      target_compile_options(crossid_${stage} PRIVATE ${CROSSID_NUMERIC_SANITIZE_EXCEPTIONS})
    endif()
  endforeach()
endif()
