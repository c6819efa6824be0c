// libFuzzer target: the config parser (config::parse_config, what load_config runs on
// a file's text). Seeds: tests/fuzz/corpus/fuzz_config (config/default.json, examples).
#include "common/types/error.hpp"
#include "config/config.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)stipple::config::parse_config(stipple::fuzz::text(data, size), "fuzz.json", "/nonexistent/base");
  } catch (const stipple::InputError&) {
  }
  return 0;
}
