// libFuzzer target: the samples message decoder (wire::decode_samples). The input is
// the three frames topic, header and payload separated by NUL bytes (fuzz_input.hpp).
// What decodes is encoded again and must decode to the same samples.
// Seeds: written by fuzz_wire_seeds from encode_samples.
#include <cstdlib>
#include <cstring>

#include "common/types/error.hpp"
#include "common/wire/samples_message.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto f = stipple::fuzz::frames(stipple::fuzz::text(data, size), 3);
  stipple::wire::DecodedSamples d;
  try {
    d = stipple::wire::decode_samples(f[0], f[1], f[2]);
  } catch (const stipple::InputError&) {
    return 0;
  }
  const auto m = stipple::wire::encode_samples(d.header, d.samples);
  const auto again = stipple::wire::decode_samples(m.topic, m.header, m.payload);
  if (again.samples.size() != d.samples.size() || m.payload != f[2]) std::abort();
  return 0;
}
