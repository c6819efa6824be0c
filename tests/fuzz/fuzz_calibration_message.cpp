// libFuzzer target: the calibration message decoder (wire::decode_calibration). The
// input is topic and body separated by a NUL byte. What decodes is encoded again and
// must decode. Seeds: written by fuzz_wire_seeds from encode_calibration.
#include "common/types/error.hpp"
#include "common/wire/calibration_message.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto f = stipple::fuzz::frames(stipple::fuzz::text(data, size), 2);
  stipple::wire::DecodedCalibration d;
  try {
    d = stipple::wire::decode_calibration(f[0], f[1]);
  } catch (const stipple::InputError&) {
    return 0;
  }
  (void)stipple::wire::decode_calibration(stipple::wire::calibration_topic(d.rig),
                                          stipple::wire::encode_calibration(d.rig, d.calibration));
  return 0;
}
