# stipple::drivers — the per-camera driver interface, one folder per driver, the rig
# synchronizer, calibration and capture-file reading/writing.
add_library(stipple_drivers STATIC
  calibration.cpp
  capture.cpp
  rig_sync.cpp
  rig.cpp
  replay/replay_driver.cpp)
add_library(stipple::drivers ALIAS stipple_drivers)
target_link_libraries(stipple_drivers
  PUBLIC stipple::types
  PRIVATE stipple::common opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d spdlog::spdlog Threads::Threads)
stipple_set_warnings(stipple_drivers)
