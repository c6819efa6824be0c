cmake_minimum_required(VERSION 3.25)
project(stipple VERSION 0.1.0 LANGUAGES C CXX
  DESCRIPTION "Live stereo acquisition daemon publishing budgeted blue-noise sample clouds")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Options)
include(Warnings)
include(Sanitizers)
include(Dependencies)

# Every target includes from the repository root ("pipeline/match.hpp"), so the
# include rules of DESIGN.md are visible in each #include and checked by a test.
set(STIPPLE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(common)
add_subdirectory(config)
add_subdirectory(drivers)
add_subdirectory(pipeline)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(systemd)

if(STIPPLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# libFuzzer targets (clang only): cmake --preset fuzz, tools/run-fuzz.
if(STIPPLE_BUILD_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
