# The one program. Only apps/ links Boost.ProgramOptions. Its commands are a library of their own
# (crossid_cli) so that the Python module (apps/python) runs the very same code in-process.
add_library(crossid_cli STATIC cli.cc cmd_info.cc cmd_preprocess.cc cmd_segment.cc cmd_chirp.cc
  cmd_identify.cc identify_fit.cc cmd_identify_closed_loop.cc cmd_simulate.cc cmd_simulate_process.cc cmd_controller_px4.cc cmd_validate.cc cmd_ground.cc cmd_ulog.cc
  cmd_import.cc cmd_serial.cc cmd_frf.cc cmd_dataflash.cc cmd_step.cc cmd_margins.cc cmd_tune.cc cmd_tune_firmware.cc cmd_controller.cc cmd_controller_ardupilot.cc cmd_view.cc cli_docs.cc
  cmd_batch.cc batch_worker.cc cmd_trend.cc)
target_include_directories(crossid_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(crossid_cli PUBLIC crossid::log crossid::vehicle crossid::preprocess
  crossid::excitation crossid::fit crossid::frequency crossid::flight crossid::flight_process crossid::tune crossid::validate crossid::report crossid::ground crossid::importers crossid::serial crossid::dataflash crossid::blackbox crossid::controller crossid::fleet Boost::program_options fmt::fmt
  nlohmann_json::nlohmann_json)
add_executable(crossid main.cc)
target_compile_definitions(crossid PRIVATE CROSSID_VERSION="${PROJECT_VERSION}")
target_link_libraries(crossid PRIVATE crossid_cli)
install(TARGETS crossid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The man page and the shell completions, generated from the command table by the program itself,
# installed with the documentation and the bundled data.
set(gen ${CMAKE_CURRENT_BINARY_DIR})
add_custom_command(OUTPUT ${gen}/crossid.1 ${gen}/crossid.bash ${gen}/_crossid
  COMMAND crossid --man > ${gen}/crossid.1
  COMMAND crossid --completion bash > ${gen}/crossid.bash
  COMMAND crossid --completion zsh > ${gen}/_crossid
  DEPENDS crossid COMMENT "Generating the man page and the shell completions")
add_custom_target(crossid_docs ALL DEPENDS ${gen}/crossid.1 ${gen}/crossid.bash ${gen}/_crossid)
install(FILES ${gen}/crossid.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${gen}/crossid.bash DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME crossid)
install(FILES ${gen}/_crossid DESTINATION ${CMAKE_INSTALL_DATADIR}/zsh/vendor-completions)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/crossid/data)
