// libFuzzer target: the OpenCV FileStorage calibration loader
// (drivers::parse_opencv_calibration, what load_opencv_calibration runs on a file's
// text; YAML, XML or JSON chosen by the first bytes). Seeds: calibration.yml files.
#include "common/types/error.hpp"
#include "drivers/calibration.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)stipple::drivers::parse_opencv_calibration(stipple::fuzz::text(data, size), "fuzz.yml");
  } catch (const stipple::InputError&) {
  }
  return 0;
}
