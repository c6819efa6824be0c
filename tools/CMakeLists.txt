# The `stipple` command-line tool. Its commands form a library so that tests link them.
add_library(stipple_cli STATIC ply.cpp pictures.cpp plot.cpp quality.cpp cmd_sub.cpp cmd_sample.cpp cmd_analyze.cpp cmd_bench.cpp bench_daemon.cpp bench_scenes.cpp
  synth.cpp cmd_synth.cpp cmd_cameras.cpp cmd_record.cpp cmd_calibrate.cpp cmd_keygen.cpp)
add_library(stipple::cli ALIAS stipple_cli)
target_link_libraries(stipple_cli
  PUBLIC stipple::types CLI11::CLI11
  PRIVATE stipple::config stipple::drivers stipple::pipeline stipple::wire stipple::common cppzmq
          nlohmann_json::nlohmann_json spdlog::spdlog opencv_imgproc opencv_imgcodecs opencv_calib3d)
target_compile_definitions(stipple_cli PRIVATE STIPPLE_DATA_DIR="${STIPPLE_ROOT}/tests/data" STIPPLE_SOURCE_DIR="${STIPPLE_ROOT}")
stipple_set_warnings(stipple_cli)

add_executable(stipple main.cpp)
target_link_libraries(stipple PRIVATE stipple::cli stipple::common CLI11::CLI11)
stipple_set_warnings(stipple)
install(TARGETS stipple RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS stipple_client.py DESTINATION ${CMAKE_INSTALL_DATADIR}/stipple/examples)
