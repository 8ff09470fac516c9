# The one program. Only apps/ links Boost.ProgramOptions.
add_executable(crossid main.cc cli.cc cmd_info.cc cmd_preprocess.cc cmd_segment.cc cmd_chirp.cc
  cmd_identify.cc identify_fit.cc cmd_identify_closed_loop.cc cmd_simulate.cc cmd_simulate_process.cc cmd_controller_px4.cc cmd_validate.cc cmd_ground.cc cmd_ulog.cc
  cmd_import.cc cmd_serial.cc cmd_frf.cc cmd_dataflash.cc cmd_step.cc cmd_margins.cc cmd_tune.cc cmd_tune_firmware.cc cmd_controller.cc cmd_controller_ardupilot.cc cmd_view.cc)
target_compile_definitions(crossid PRIVATE CROSSID_VERSION="${PROJECT_VERSION}")
target_link_libraries(crossid PRIVATE crossid::log crossid::vehicle crossid::preprocess
  crossid::excitation crossid::fit crossid::frequency crossid::flight crossid::flight_process crossid::tune crossid::validate crossid::report crossid::ground crossid::importers crossid::serial crossid::dataflash crossid::blackbox crossid::controller Boost::program_options fmt::fmt
  nlohmann_json::nlohmann_json)
install(TARGETS crossid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
