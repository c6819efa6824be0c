// libFuzzer target: the Middlebury 2014 calib.txt loader
// (drivers::parse_middlebury_calibration). Seeds: tests/data/middlebury/*/calib.txt.
#include "common/types/error.hpp"
#include "drivers/calibration.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)stipple::drivers::parse_middlebury_calibration(stipple::fuzz::text(data, size), "calib.txt");
  } catch (const stipple::InputError&) {
  }
  return 0;
}
