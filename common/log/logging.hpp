#pragma once
// The one logger setup of every stipple executable: spdlog's default logger on stderr.
#include <string>

namespace stipple {

// level: trace, debug, info, warn, error, critical, off. Throws InputError otherwise.
void setup_logging(const std::string& level, const std::string& name);

}  // namespace stipple
