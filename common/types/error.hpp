#pragma once
// The one error type at stipple's boundaries: bad input from a file, a config, a
// command line or a message. Executables map it to exit code 2 at start-up.
#include <stdexcept>
#include <string>

namespace stipple {

class InputError : public std::runtime_error {
 public:
  // where: the file, and inside it the JSON path or field ("rig.json: /sampler/budget").
  // problem: what is wrong, quoting the bad value.
  InputError(std::string where, const std::string& problem)
      : std::runtime_error(where.empty() ? problem : where + ": " + problem), where_(std::move(where)) {}

  const std::string& where() const noexcept { return where_; }

 private:
  std::string where_;
};

}  // namespace stipple
