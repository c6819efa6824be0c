// libFuzzer target: the capture manifest parser (drivers::parse_manifest), and
// manifest_json on what it accepts (a parsed manifest must write and parse back).
// Seeds: tests/data/captures/*/manifest.json.
#include <cstdlib>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  stipple::drivers::CaptureManifest m;
  try {
    m = stipple::drivers::parse_manifest(stipple::fuzz::text(data, size), "manifest.json");
  } catch (const stipple::InputError&) {
    return 0;
  }
  // Round trip: what was accepted is written as a manifest that is accepted again.
  const auto again = stipple::drivers::parse_manifest(stipple::drivers::manifest_json(m), "written manifest.json");
  if (again.pairs.size() != m.pairs.size()) std::abort();
  return 0;
}
