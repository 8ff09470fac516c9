include(GoogleTest)

# Parser tests: built in every configuration, including the sanitizer build.
add_executable(crossid_parser_tests unit/numbers_test.cc unit/log_reader_test.cc unit/log_reader_parallel_test.cc unit/log_writer_test.cc
  unit/dataset_test.cc unit/vehicle_file_test.cc unit/atomic_file_test.cc)
target_link_libraries(crossid_parser_tests PRIVATE crossid::log crossid::vehicle fmt::fmt GTest::gtest_main)
target_compile_definitions(crossid_parser_tests PRIVATE
  CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(crossid_parser_tests DISCOVERY_TIMEOUT 60)

if(NOT CROSSID_PARSERS_ONLY)
  # The numeric stages' unit tests (filters, the estimator, the flight core, tune, validate, ground) run
  # in the Release build; the sanitised build runs the readers' tests, the fleet's, and the program
  # itself through every CLI test (which drive the same numeric code): the two-core CI stays well under
  # its 30 minutes (scripts/test.sh).
  if(NOT CROSSID_SANITIZE)
    add_executable(crossid_preprocess_tests unit/filter_test.cc unit/preprocess_test.cc unit/chirp_test.cc
      unit/frequency_response_test.cc unit/step_response_test.cc unit/regimes_test.cc
      unit/frequency_coverage_test.cc)
    target_link_libraries(crossid_preprocess_tests PRIVATE crossid::preprocess crossid::frequency crossid::excitation crossid::fit GTest::gtest_main)
    target_compile_definitions(crossid_preprocess_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(crossid_preprocess_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_fit_tests unit/estimator_test.cc unit/verdict_test.cc unit/process_test.cc
      unit/frequency_fit_test.cc unit/regime_verdict_test.cc)
    target_link_libraries(crossid_fit_tests PRIVATE crossid::fit crossid::frequency crossid::vehicle crossid::log Ceres::ceres fmt::fmt GTest::gtest_main)
    gtest_discover_tests(crossid_fit_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_closed_loop_tests unit/closed_loop_test.cc)
    target_link_libraries(crossid_closed_loop_tests PRIVATE crossid::flight_process crossid::fit crossid::frequency crossid::controller GTest::gtest_main)
    gtest_discover_tests(crossid_closed_loop_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_flight_tests unit/flight_test.cc unit/model_test.cc)
    target_link_libraries(crossid_flight_tests PRIVATE crossid::flight crossid::frequency crossid::fit crossid::log Ceres::ceres GTest::gtest_main)
    target_compile_definitions(crossid_flight_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(crossid_flight_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_tune_tests unit/tune_test.cc unit/tune_firmware_test.cc)
    target_link_libraries(crossid_tune_tests PRIVATE crossid::tune crossid::flight GTest::gtest_main)
    target_compile_definitions(crossid_tune_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(crossid_tune_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_validate_tests unit/validate_test.cc unit/report_page_test.cc)
    target_link_libraries(crossid_validate_tests PRIVATE crossid::report crossid::log nlohmann_json::nlohmann_json
      GTest::gtest_main)
    target_compile_definitions(crossid_validate_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(crossid_validate_tests DISCOVERY_TIMEOUT 60)

    add_executable(crossid_ground_tests unit/ground_test.cc)
    target_link_libraries(crossid_ground_tests PRIVATE crossid::ground crossid::fit crossid::log GTest::gtest_main)
    gtest_discover_tests(crossid_ground_tests DISCOVERY_TIMEOUT 60)
  endif()

  add_executable(crossid_ulog_tests unit/ulog_test.cc)
  target_link_libraries(crossid_ulog_tests PRIVATE crossid::ulog GTest::gtest_main)
  gtest_discover_tests(crossid_ulog_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_import_tests unit/import_test.cc)
  target_link_libraries(crossid_import_tests PRIVATE crossid::importers crossid::log ZLIB::ZLIB GTest::gtest_main)
  gtest_discover_tests(crossid_import_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_dataflash_tests unit/dataflash_test.cc)
  target_link_libraries(crossid_dataflash_tests PRIVATE crossid::dataflash fmt::fmt GTest::gtest_main)
  target_compile_definitions(crossid_dataflash_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(crossid_dataflash_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_blackbox_tests unit/blackbox_test.cc unit/controller_test.cc)
  target_link_libraries(crossid_blackbox_tests PRIVATE crossid::blackbox crossid::controller crossid::importers fmt::fmt
    GTest::gtest_main)
  target_compile_definitions(crossid_blackbox_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(crossid_blackbox_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_real_log_tests unit/real_logs_test.cc)
  target_link_libraries(crossid_real_log_tests PRIVATE crossid::importers crossid::validate crossid::frequency crossid::fit GTest::gtest_main)
  target_compile_definitions(crossid_real_log_tests PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(crossid_real_log_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_fleet_tests unit/fleet_test.cc)
  target_link_libraries(crossid_fleet_tests PRIVATE crossid::fleet GTest::gtest_main)
  gtest_discover_tests(crossid_fleet_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_serial_tests unit/serial_test.cc)
  target_link_libraries(crossid_serial_tests PRIVATE crossid::serial crossid::log GTest::gtest_main util)
  gtest_discover_tests(crossid_serial_tests DISCOVERY_TIMEOUT 60)

  add_test(NAME UlogCsvEqualsPyulog COMMAND bash ${PROJECT_SOURCE_DIR}/tests/scripts/ulog_vs_pyulog.sh)
  set_tests_properties(UlogCsvEqualsPyulog PROPERTIES SKIP_RETURN_CODE 77
    ENVIRONMENT "CROSSID=$<TARGET_FILE:crossid>" WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

  if(NOT CROSSID_SANITIZE)  # (a data regeneration check: the Release run's)
    add_test(NAME BundledFlightsAreReproducible COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-data.sh)
    set_tests_properties(BundledFlightsAreReproducible PROPERTIES
      ENVIRONMENT "CROSSID=$<TARGET_FILE:crossid>" WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  endif()

  add_executable(make_synthetic_log tools/make_synthetic_log.cc)
  target_link_libraries(make_synthetic_log PRIVATE crossid::log crossid::fit)

  add_executable(crossid_cli_tests cli/cli_test.cc cli/tune_cli_test.cc cli/view_cli_test.cc cli/help_test.cc cli/checks_cli_test.cc
    cli/batch_cli_test.cc)
  target_link_libraries(crossid_cli_tests PRIVATE crossid::log fmt::fmt GTest::gtest_main util pthread
    nlohmann_json::nlohmann_json)
  target_compile_definitions(crossid_cli_tests PRIVATE
    CROSSID_EXE="$<TARGET_FILE:crossid>" CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SYNTH_EXE="$<TARGET_FILE:make_synthetic_log>")
  add_dependencies(crossid_cli_tests crossid make_synthetic_log)
  gtest_discover_tests(crossid_cli_tests DISCOVERY_TIMEOUT 60)

  add_executable(crossid_reliability_tests cli/reliability_test.cc)
  target_link_libraries(crossid_reliability_tests PRIVATE GTest::gtest_main pthread nlohmann_json::nlohmann_json fmt::fmt)
  target_compile_definitions(crossid_reliability_tests PRIVATE
    CROSSID_EXE="$<TARGET_FILE:crossid>" CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CROSSID_EXE_SANITIZED=$<BOOL:${CROSSID_SANITIZE}>)
  add_dependencies(crossid_reliability_tests crossid)
  gtest_discover_tests(crossid_reliability_tests DISCOVERY_TIMEOUT 60)

  if(CROSSID_BUILD_BENCHMARKS)
    find_package(benchmark REQUIRED)
    add_executable(bench_log_reader bench/bench_log_reader.cc)
    target_link_libraries(bench_log_reader PRIVATE crossid::log crossid::dataflash crossid::blackbox
      benchmark::benchmark)
    target_compile_definitions(bench_log_reader PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_executable(bench_filter bench/bench_filter.cc)
    target_link_libraries(bench_filter PRIVATE crossid::preprocess crossid::frequency benchmark::benchmark)
    add_executable(bench_flight bench/bench_flight.cc)
    target_link_libraries(bench_flight PRIVATE crossid::flight benchmark::benchmark)
    target_compile_definitions(bench_flight PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_executable(bench_tune bench/bench_tune.cc)
    target_link_libraries(bench_tune PRIVATE crossid::tune benchmark::benchmark)
    target_compile_definitions(bench_tune PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_executable(bench_ulog bench/bench_ulog.cc)
    target_link_libraries(bench_ulog PRIVATE crossid::ulog benchmark::benchmark)
    target_compile_definitions(bench_ulog PRIVATE CROSSID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_executable(bench_serial bench/bench_serial.cc)
    target_link_libraries(bench_serial PRIVATE crossid::serial benchmark::benchmark)
    add_executable(bench_identify bench/bench_identify.cc)
    target_link_libraries(bench_identify PRIVATE crossid::fit benchmark::benchmark)
  endif()
endif()

# The numeric stages' tests are built as those stages are under the sanitizers (lib/CMakeLists.txt).
if(CROSSID_SANITIZE)
  foreach(t crossid_preprocess_tests crossid_fit_tests crossid_flight_tests crossid_validate_tests
            crossid_ground_tests)
    if(TARGET ${t})
      target_compile_options(${t} PRIVATE ${CROSSID_NUMERIC_SANITIZE_EXCEPTIONS})
    endif()
  endforeach()
endif()
