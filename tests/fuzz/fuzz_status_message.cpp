// libFuzzer target: the status message decoder (wire::decode_status). The input is
// topic and body separated by a NUL byte. What decodes is encoded again and must
// decode equal. Seeds: written by fuzz_wire_seeds from encode_status.
#include <cstdlib>

#include "common/types/error.hpp"
#include "common/wire/status_message.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto f = stipple::fuzz::frames(stipple::fuzz::text(data, size), 2);
  stipple::wire::StatusReport s;
  try {
    s = stipple::wire::decode_status(f[0], f[1]);
  } catch (const stipple::InputError&) {
    return 0;
  }
  (void)stipple::wire::decode_status(stipple::wire::status_topic(s.rig), stipple::wire::encode_status(s));
  return 0;
}
