#pragma once
// The stipple config: one JSON file read by stippled and every stipple tool that opens
// a rig. Every key, its default and its meaning: config/README.md. Errors are
// stipple::InputError naming the file, the JSON path and the bad value; unknown keys
// are errors.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "drivers/rig.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/streaming_runner.hpp"

namespace stipple::config {

// CURVE on a bound socket: the server's secret certificate and the clients let in.
struct CurveOptions {
  std::filesystem::path secret_key;       // `stipple keygen` NAME.key_secret; empty: no CURVE
  std::filesystem::path authorized_keys;  // allow-list: a file of public keys or a directory of NAME.key
  bool enabled() const { return !secret_key.empty(); }
};

struct PublishOptions {
  std::string endpoint = "tcp://127.0.0.1:5556";  // ZeroMQ PUB bind endpoint
  int send_hwm = 8;                               // messages queued per subscriber before PUB drops
  int linger_ms = 500;                            // bound on how long exit waits for unsent messages
  bool allow_remote = false;                      // bind beyond loopback without CURVE (warned)
  CurveOptions curve;
};

// stippled's control socket (REQ/REP, JSON).
struct ControlOptions {
  std::string endpoint;  // empty: ipc://<runtime dir>/<rig>.control; "off": none
  bool allow_remote = false;
  CurveOptions curve;
};

struct StatusOptions {
  int interval_ms = 1000;       // status message and STATUS= period
  int stall_timeout_ms = 3000;  // no frame pair for this long: reported as a frame stall
};

struct Config {
  std::filesystem::path file;  // where it was read from (empty: built from the command line)
  std::string rig;             // rig name on the wire; empty: the rig's own (capture manifest)
  drivers::RigOptions rig_options;
  pipeline::PipelineOptions pipeline;
  PublishOptions publish;
  ControlOptions control;
  StatusOptions status;
  pipeline::StreamingRunnerOptions runner;
  std::optional<pipeline::Backpressure> backpressure;  // unset: Block for a "fast" replay, else DropOldest
  std::string log_level = "info";
};

// Reads and validates a config file. Relative paths inside it are relative to the
// file's directory.
Config load_config(const std::filesystem::path& file);
// The same from text; `source` names it in errors, `base_dir` anchors relative paths.
Config parse_config(std::string_view text, const std::string& source, const std::filesystem::path& base_dir);

// The defaults, replaying `path` (stippled --replay).
Config replay_config(const std::filesystem::path& path);

// The keys of a "sampler" object applied over `current`, checked as in a file
// (stippled's live `set`). Throws InputError naming `source` and the key.
pipeline::SamplerOptions read_sampler_keys(const nlohmann::json& object, const std::string& source,
                                           pipeline::SamplerOptions current);

}  // namespace stipple::config
