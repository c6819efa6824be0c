# GoogleTest suites mirroring the source tree, integration tests with real processes
# and sockets, and repository checks. Test data and its provenance: tests/data/README.md.
include(GoogleTest)

add_library(stipple_test_support STATIC support/test_support.cpp pipeline/middlebury.cpp)
target_include_directories(stipple_test_support PUBLIC ${STIPPLE_ROOT})
target_compile_definitions(stipple_test_support PUBLIC
  STIPPLE_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  STIPPLE_SOURCE_DIR="${STIPPLE_ROOT}"
  STIPPLE_STIPPLED="$<TARGET_FILE:stippled>"
  STIPPLE_STIPPLE="$<TARGET_FILE:stipple>")
target_link_libraries(stipple_test_support PUBLIC stipple::drivers stipple::pipeline opencv_core opencv_imgcodecs
  GTest::gtest)

# stipple_test(<name> SOURCES ... LIBS ... [LABELS ...] [PROPERTIES ...])
# PROPERTIES: more ctest properties of every discovered test (RESOURCE_LOCK, TIMEOUT).
function(stipple_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS;PROPERTIES" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE stipple_test_support ${T_LIBS} GTest::gtest_main)
  stipple_set_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}" ${T_PROPERTIES})
endfunction()

stipple_test(common_test
  SOURCES common/json_reader_test.cpp common/samples_message_test.cpp
  LIBS stipple::common stipple::wire nlohmann_json::nlohmann_json
  LABELS unit)
stipple_test(config_test SOURCES config/config_test.cpp LIBS stipple::config LABELS unit)
stipple_test(drivers_test
  SOURCES drivers/calibration_test.cpp drivers/capture_test.cpp drivers/rig_sync_test.cpp drivers/replay_test.cpp
          drivers/pfm_test.cpp drivers/ground_truth_test.cpp
  LIBS stipple::drivers opencv_calib3d opencv_imgcodecs
  LABELS unit)
stipple_test(pipeline_test
  SOURCES pipeline/match_triangulate_test.cpp pipeline/naive2d_test.cpp pipeline/geodesic_test.cpp pipeline/normals_classify_test.cpp pipeline/paper_sampler_test.cpp pipeline/fast_sampler_test.cpp pipeline/thinning_test.cpp pipeline/spectrum_test.cpp
    pipeline/synth_features_test.cpp
  LIBS stipple::pipeline stipple::cli opencv_imgproc opencv_ximgproc nlohmann_json::nlohmann_json
  LABELS unit)
stipple_test(runner_test SOURCES pipeline/runner_test.cpp LIBS stipple::pipeline LABELS unit)
stipple_test(tools_test SOURCES tools/ply_test.cpp tools/cli_test.cpp tools/synth_test.cpp tools/quality_test.cpp
  LIBS stipple::cli nlohmann_json::nlohmann_json opencv_calib3d opencv_imgcodecs LABELS unit)
add_dependencies(tools_test stipple stippled)
stipple_test(integration_test
  SOURCES integration/daemon_replay_test.cpp integration/faults_test.cpp
  LIBS stipple::wire cppzmq
  LABELS integration)
add_dependencies(integration_test stipple stippled)

# stippled as a service: signals, reloads, control, subscribers, CURVE, sd_notify,
# the unit file and `cmake --install` (real processes and sockets).
stipple_test(daemon_test
  SOURCES daemon/service_test.cpp daemon/systemd_test.cpp
  LIBS stipple::wire cppzmq nlohmann_json::nlohmann_json
  LABELS integration
  PROPERTIES TIMEOUT 240)
target_compile_definitions(daemon_test PRIVATE STIPPLE_BINARY_DIR="${CMAKE_BINARY_DIR}"
  STIPPLE_CMAKE_COMMAND="${CMAKE_COMMAND}")
add_dependencies(daemon_test stipple stippled)

# stipple record (replay rig: SIGKILL, disk full on a tmpfs, progress) and stipple
# calibrate (opencv-doc's chessboards; skips without opencv-doc).
stipple_test(record_test SOURCES tools/record_test.cpp LIBS stipple::drivers opencv_core
  LABELS integration PROPERTIES TIMEOUT 600)
add_dependencies(record_test stipple)
stipple_test(calibrate_test SOURCES tools/calibrate_test.cpp
  LIBS stipple::drivers stipple::pipeline opencv_calib3d opencv_imgcodecs opencv_imgproc
  LABELS integration PROPERTIES TIMEOUT 600)
add_dependencies(calibrate_test stipple)

# The V4L2 and libcamera drivers through their seams: a fake kernel, a fake camera.
# The few tests on this machine's kernel and libcamera skip what is absent.
stipple_test(v4l2_test SOURCES drivers/v4l2_test.cpp drivers/fake_v4l2.cpp
  LIBS stipple::drivers opencv_imgproc opencv_imgcodecs LABELS unit)
add_dependencies(v4l2_test stipple)  # StippleCameras runs the tool
stipple_test(libcamera_test SOURCES drivers/libcamera_test.cpp drivers/fake_libcamera.cpp
  LIBS stipple::drivers spdlog::spdlog LABELS unit)
if(STIPPLE_WITH_LIBCAMERA_FOUND)
  target_link_libraries(libcamera_test PRIVATE PkgConfig::STIPPLE_WITH_LIBCAMERA_PC)
endif()

add_test(NAME include_rules COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/include_rules.py ${STIPPLE_ROOT})
set_tests_properties(include_rules PROPERTIES LABELS repo)

# The Aravis driver over real GVCP/GVSP on loopback, against GigE Vision simulators
# (support/fake_gv_camera). They all use UDP port 3956 on 127.0.0.1/127.0.0.2, so
# they never run in parallel with each other (RESOURCE_LOCK).
if(STIPPLE_WITH_ARAVIS_FOUND)
  add_executable(fake_gv_camera support/fake_gv_camera.cpp)
  target_link_libraries(fake_gv_camera PRIVATE PkgConfig::STIPPLE_WITH_ARAVIS_PC opencv_core opencv_imgcodecs opencv_imgproc)
  stipple_set_warnings(fake_gv_camera)

  add_executable(aravis_test drivers/aravis_test.cpp integration/daemon_aravis_test.cpp)
  target_link_libraries(aravis_test PRIVATE stipple_test_support stipple::drivers stipple::wire cppzmq opencv_imgproc
    opencv_imgcodecs GTest::gtest_main)
  target_compile_definitions(aravis_test PRIVATE STIPPLE_FAKE_GV_CAMERA="$<TARGET_FILE:fake_gv_camera>")
  stipple_set_warnings(aravis_test)
  add_dependencies(aravis_test fake_gv_camera stipple stippled)
  gtest_discover_tests(aravis_test DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS aravis RESOURCE_LOCK aravis_gvcp_port TIMEOUT 60)

  # Record the simulators with stipple record, replay the recording: the same pixels,
  # and the live daemon's payloads bit for bit.
  stipple_test(record_replay_test SOURCES integration/record_replay_test.cpp
    LIBS stipple::drivers stipple::wire cppzmq opencv_imgcodecs opencv_imgproc
    LABELS aravis PROPERTIES RESOURCE_LOCK aravis_gvcp_port TIMEOUT 300)
  target_compile_definitions(record_replay_test PRIVATE STIPPLE_FAKE_GV_CAMERA="$<TARGET_FILE:fake_gv_camera>")
  add_dependencies(record_replay_test fake_gv_camera stipple stippled)
endif()

if(STIPPLE_BUILD_BENCH)
  # Microbenchmarks (not run by ctest): speed is measured, never asserted.
  add_executable(pipeline_bench bench/pipeline_bench.cpp)
  target_link_libraries(pipeline_bench PRIVATE stipple_test_support stipple::cli stipple::pipeline stipple::common
    benchmark::benchmark)
  stipple_set_warnings(pipeline_bench)
endif()
