#pragma once
// stippled's service: the rig, the streaming runner around the pipeline, the publisher,
// the control socket and the ZAP handler, wired together from one config.
//
// Threads:
// - main thread (daemon/main.cpp): constructs, start(), reload(), serve_reload_request(),
//   unresponsive(), stop(). Only it replaces the rig ("chain") on a reload.
// - io thread (started by start()): owns the control and ZAP sockets, polls the
//   publisher for subscriptions, publishes status every status.interval_ms, answers
//   control commands (a `reload` is handed to the main thread and answered when done).
// - the rig's capture threads submit pairs; the runner's sink thread publishes.
// The chain (rig + pipeline + runner) is read under a shared lock by the io thread and
// replaced under the exclusive lock by the main thread; the sink never takes that lock
// (stopping a runner joins its sink thread).
#include <atomic>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <shared_mutex>
#include <thread>
#include <zmq.hpp>

#include "common/wire/status_message.hpp"
#include "config/config.hpp"
#include "daemon/control.hpp"
#include "daemon/publisher.hpp"
#include "daemon/security.hpp"
#include "drivers/rig.hpp"
#include "pipeline/runner.hpp"

namespace stipple::daemon {

// What a reload did: applied live, applied by reopening the rig, or ignored because
// only a restart of stippled can apply it.
struct ReloadResult {
  bool ok = false;
  std::string error;                 // why it was refused (the old config keeps running)
  std::vector<std::string> applied;  // config keys (JSON pointers) applied live
  bool rig_restarted = false;        // the rig was reopened (rig, pipeline or runner keys changed)
  std::vector<std::string> ignored;  // keys that need `systemctl restart`: reported, not applied
  nlohmann::json to_json() const;
  std::string summary() const;
};

class Service {
 public:
  // Re-applied to every config a reload reads (stippled's command-line overrides).
  using Overrides = std::function<void(config::Config&)>;

  // Binds the sockets and opens the rig; throws InputError (bad config, files, keys).
  explicit Service(const config::Config& config, Overrides overrides = {});
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  void start();
  void stop();
  // True when the rig's streams ended (replay without loop) and every capture is out.
  bool finished() const;

  // Re-reads the config file; an invalid one changes nothing.
  ReloadResult reload();
  // Runs `run` for a reload asked for on the control socket, if one waits; the reply
  // carries its result. Returns whether there was one.
  bool serve_reload_request(const std::function<ReloadResult()>& run);

  // The name of a service thread whose heartbeat is older than `limit`, if any.
  std::optional<std::string> unresponsive(std::chrono::milliseconds limit) const;

  std::string status_line() const;                                // for STATUS=: fps, latency, drops, stalls
  std::string summary() const;                                    // one line of totals, for the log at exit
  uint64_t published() const { return publisher_->published(); }  // lock-free: for a stop past its deadline
  const std::string& endpoint() const { return publisher_->endpoint(); }
  const std::string& control_endpoint() const { return control_endpoint_; }
  const std::string& rig_name() const { return rig_name_; }

 private:
  struct Chain;
  std::unique_ptr<Chain> make_chain(const config::Config& config);
  void start_chain(Chain& chain);
  std::map<std::string, uint64_t> counters(const Chain& chain) const;
  void on_cloud(Chain& chain, const pipeline::CaptureInfo& info, SampleCloud&& cloud);

  void io_loop();
  nlohmann::json handle(const nlohmann::json& request);
  nlohmann::json handle_set(const nlohmann::json& request);
  wire::StatusReport make_status(bool advance);
  nlohmann::json make_stats();
  std::vector<std::string> allowed_keys(const config::CurveOptions& curve) const;

  config::Config config_;
  nlohmann::json config_doc_;  // the file as running (keys a reload ignored keep their old values)
  Overrides overrides_;
  std::string rig_name_;
  int64_t start_ns_ = 0;

  zmq::context_t context_;
  std::unique_ptr<ZapHandler> zap_;
  std::unique_ptr<Publisher> publisher_;
  std::unique_ptr<ControlSocket> control_;
  std::string control_endpoint_;

  mutable std::shared_mutex chain_mutex_;
  std::unique_ptr<Chain> chain_;
  std::map<std::string, uint64_t> retired_;  // totals of chains a reload replaced
  std::mutex reload_mutex_;

  std::atomic<int64_t> last_pair_ns_{0};
  // Set by stop(): pairs the rig still delivers while it stops are not submitted (a
  // fast replay would otherwise spin, counting thousands of "dropped" captures).
  std::atomic<bool> stopping_{false};
  std::map<std::string, uint64_t> rig_at_stop_;  // the rig's counters when stop() began (for summary())
  std::atomic<uint64_t> rig_restarts_{0}, reloads_ok_{0}, reloads_refused_{0};
  std::atomic<int> status_interval_ms_{1000}, stall_timeout_ms_{3000};
  std::atomic<bool> reloading_{false};

  std::thread io_thread_;
  std::atomic<bool> io_stop_{false};
  std::atomic<int64_t> io_beat_ns_{0};
  bool stalled_ = false;      // io thread
  uint64_t status_seq_ = 0;   // io thread
  int64_t last_tick_ns_ = 0;  // io thread: fps over the last interval
  uint64_t last_published_ = 0, last_pairs_ = 0;
  double fps_ = 0, input_fps_ = 0;
  mutable std::mutex line_mutex_;
  std::string status_line_;

  std::mutex reload_request_mutex_;
  std::optional<std::promise<ReloadResult>> reload_request_;
};

}  // namespace stipple::daemon
