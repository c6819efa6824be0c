# Code shared by several subsystems, depending on nothing of theirs: the plain data
# types of drivers and pipeline (header-only), strict JSON reading and logging set-up,
# and the wire codec. See README.md, "Layout", for why this folder exists.
add_library(stipple_types INTERFACE)
add_library(stipple::types ALIAS stipple_types)
target_include_directories(stipple_types INTERFACE ${STIPPLE_ROOT})
target_link_libraries(stipple_types INTERFACE opencv_core)
target_compile_features(stipple_types INTERFACE cxx_std_20)

add_library(stipple_common STATIC json/json_reader.cpp log/logging.cpp log/memory.cpp)
add_library(stipple::common ALIAS stipple_common)
target_link_libraries(stipple_common PUBLIC stipple::types nlohmann_json::nlohmann_json spdlog::spdlog)
stipple_set_warnings(stipple_common)

add_library(stipple_wire STATIC wire/samples_message.cpp wire/status_message.cpp wire/calibration_message.cpp
  wire/curve_keys.cpp)
add_library(stipple::wire ALIAS stipple_wire)
target_link_libraries(stipple_wire PUBLIC stipple::types PRIVATE stipple::common nlohmann_json::nlohmann_json)
stipple_set_warnings(stipple_wire)

configure_file(version.hpp.in ${CMAKE_BINARY_DIR}/generated/common/version.hpp @ONLY)
target_include_directories(stipple_types INTERFACE ${CMAKE_BINARY_DIR}/generated)
