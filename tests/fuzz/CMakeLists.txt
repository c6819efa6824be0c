# libFuzzer targets, one per parser of outside input (tools/run-fuzz; README, "Tests").
# Included only with STIPPLE_BUILD_FUZZ=ON and clang (cmake --preset fuzz): every
# library is compiled with -fsanitize=fuzzer-no-link,address,undefined
# (cmake/Sanitizers.cmake) and each target links libFuzzer's main (-fsanitize=fuzzer).
# Build them all: cmake --build --preset fuzz (target stipple_fuzz), which builds only
# the libraries they link (no daemon, tools or tests).
#
# corpus/<target>/      seeds: small real inputs (config/, tests/data/) and, for the
#                       wire messages, what fuzz_wire_seeds writes with the encoders
# regressions/<target>/ every input that once crashed a target (fixed since)
# <target>.dict         optional libFuzzer dictionary (keys and tokens of the format)
#
# ctest (label fuzz) replays the seeds and the regressions through each target once.
set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions)
add_custom_target(stipple_fuzz)

function(stipple_fuzz_target name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_include_directories(${name} PRIVATE ${STIPPLE_ROOT})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  stipple_set_warnings(${name})
  add_dependencies(stipple_fuzz ${name})
  set(dirs ${corpus}/${name})
  if(EXISTS ${regressions}/${name})
    list(APPEND dirs ${regressions}/${name})
  endif()
  # -runs=0: run every input of the directories once, fuzz nothing.
  add_test(NAME ${name}_replay COMMAND ${name} -runs=0 ${dirs})
  set_tests_properties(${name}_replay PROPERTIES LABELS fuzz TIMEOUT 300
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endfunction()

stipple_fuzz_target(fuzz_config LIBS stipple::config)
stipple_fuzz_target(fuzz_opencv_calibration LIBS stipple::drivers)
stipple_fuzz_target(fuzz_middlebury_calibration LIBS stipple::drivers)
stipple_fuzz_target(fuzz_manifest LIBS stipple::drivers)
stipple_fuzz_target(fuzz_samples_message LIBS stipple::wire)
stipple_fuzz_target(fuzz_status_message LIBS stipple::wire)
stipple_fuzz_target(fuzz_calibration_message LIBS stipple::wire)

# Writes the wire targets' seeds (kept in corpus/); not built by stipple_fuzz:
#   cmake --build build/fuzz --target fuzz_wire_seeds
#   build/fuzz/tests/fuzz/fuzz_wire_seeds tests/fuzz/corpus
add_executable(fuzz_wire_seeds EXCLUDE_FROM_ALL fuzz_wire_seeds.cpp)
target_include_directories(fuzz_wire_seeds PRIVATE ${STIPPLE_ROOT})
target_link_libraries(fuzz_wire_seeds PRIVATE stipple::wire)
stipple_set_warnings(fuzz_wire_seeds)
