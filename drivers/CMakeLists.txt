# stipple::drivers — the per-camera driver interface, one folder per driver, the rig
# synchronizer, calibration and capture-file reading/writing.
add_library(stipple_drivers STATIC
  calibration.cpp
  capture.cpp
  ground_truth.cpp
  pfm.cpp
  rig_sync.cpp
  rig.cpp
  replay/replay_driver.cpp
  pixel_layout.cpp
  v4l2/v4l2_syscalls.cpp
  v4l2/v4l2_formats.cpp
  v4l2/v4l2_driver.cpp
  libcamera/libcamera_driver.cpp)
add_library(stipple::drivers ALIAS stipple_drivers)
target_link_libraries(stipple_drivers
  PUBLIC stipple::types nlohmann_json::nlohmann_json  # ground_truth.hpp holds a nlohmann::json
  PRIVATE stipple::common opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d spdlog::spdlog Threads::Threads)
stipple_set_warnings(stipple_drivers)

# The Aravis driver (GigE Vision / USB3 Vision), only where Aravis was found. Its
# header (options) is always there; STIPPLE_HAVE_ARAVIS says the driver is built.
if(STIPPLE_WITH_ARAVIS_FOUND)
  target_sources(stipple_drivers PRIVATE aravis/aravis_driver.cpp aravis/aravis_frames.cpp)
  target_compile_definitions(stipple_drivers PUBLIC STIPPLE_HAVE_ARAVIS)
  target_link_libraries(stipple_drivers PRIVATE PkgConfig::STIPPLE_WITH_ARAVIS_PC)
endif()

# The libcamera driver's logic is always built (tests drive it through a fake); only
# the lc::Manager over the real libcamera needs it. STIPPLE_HAVE_LIBCAMERA says it is
# built, and with it driver "libcamera".
if(STIPPLE_WITH_LIBCAMERA_FOUND)
  target_sources(stipple_drivers PRIVATE libcamera/libcamera_system.cpp)
  target_compile_definitions(stipple_drivers PUBLIC STIPPLE_HAVE_LIBCAMERA)
  target_link_libraries(stipple_drivers PRIVATE PkgConfig::STIPPLE_WITH_LIBCAMERA_PC)
endif()
