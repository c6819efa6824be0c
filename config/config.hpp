#pragma once
// The stipple config: one JSON file read by stippled and every stipple tool that opens
// a rig. Every key, its default and its meaning: config/README.md. Errors are
// stipple::InputError naming the file, the JSON path and the bad value; unknown keys
// are errors.
#include <filesystem>
#include <string>
#include <string_view>

#include "drivers/rig.hpp"
#include "pipeline/pipeline.hpp"

namespace stipple::config {

struct PublishOptions {
  std::string endpoint = "tcp://127.0.0.1:5556";  // ZeroMQ PUB bind endpoint
  int send_hwm = 8;                               // messages queued per subscriber before PUB drops
  int linger_ms = 500;                            // bound on how long exit waits for unsent messages
};

struct Config {
  std::filesystem::path file;  // where it was read from (empty: built from the command line)
  std::string rig;             // rig name on the wire; empty: the rig's own (capture manifest)
  drivers::RigOptions rig_options;
  pipeline::PipelineOptions pipeline;
  PublishOptions publish;
  std::string log_level = "info";
};

// Reads and validates a config file. Relative paths inside it are relative to the
// file's directory.
Config load_config(const std::filesystem::path& file);
// The same from text; `source` names it in errors, `base_dir` anchors relative paths.
Config parse_config(std::string_view text, const std::string& source, const std::filesystem::path& base_dir);

// The defaults, replaying `path` (stippled --replay).
Config replay_config(const std::filesystem::path& path);

}  // namespace stipple::config
