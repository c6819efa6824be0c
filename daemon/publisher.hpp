#pragma once
// The publisher: one ZeroMQ XPUB socket for every message stippled sends
// (common/wire/WIRE_FORMAT.md): samples per capture, status every second, the
// calibration at start and when it changes. XPUB behaves as PUB for subscribers and
// also reports each subscription ("\x01topic", verbose: repeats too), so a late
// subscriber is sent the current calibration and status at once.
//
// PUB semantics: never blocks; a subscriber at its send high-water mark loses new
// messages (it sees `seq` gaps) and cannot slow the others. ZMQ_LINGER bounds how long
// closing waits, so a stalled subscriber cannot hold up exit.
//
// Thread-safe: one mutex around the socket. publish() runs on the runner's sink thread,
// the rest on the daemon's io thread (which polls fd() for subscriptions).
#include <atomic>
#include <map>
#include <mutex>
#include <string>
#include <zmq.hpp>

#include "common/types/calibration.hpp"
#include "common/types/sample_cloud.hpp"
#include "config/config.hpp"
#include "pipeline/runner.hpp"

namespace stipple::daemon {

class ZapHandler;

class Publisher {
 public:
  // Binds; throws InputError (endpoint, keys, exposure). `zap` is needed with CURVE.
  Publisher(zmq::context_t& context, const config::PublishOptions& options, std::string rig, ZapHandler* zap);

  void publish(const pipeline::CaptureInfo& capture, const SampleCloud& cloud,
               const std::map<std::string, uint64_t>& counters);
  // Sends the calibration now and to every later subscriber; its id goes into the
  // samples headers from now on.
  void set_calibration(const StereoCalibration& calibration);
  // Sends a status body (wire::encode_status) now and to every later subscriber.
  void publish_status(const std::string& body);
  // Reads subscription messages; answers new ones with the calibration and status.
  void serve_subscriptions();
  // Applies to subscribers that connect from now on (ZeroMQ fixes a pipe's HWM when it is made).
  void set_send_hwm(int hwm);
  void set_linger(int ms);

  // The socket's ZMQ_FD: readable when serve_subscriptions() may have work.
  int fd() const { return fd_; }
  // The endpoint actually bound ("tcp://127.0.0.1:*" becomes the chosen port).
  const std::string& endpoint() const { return endpoint_; }
  uint64_t published() const { return seq_; }  // samples messages sent; the next one's seq
  uint64_t subscriptions() const { return subscriptions_; }
  uint64_t send_failures() const { return send_failures_; }

 private:
  bool send(const std::string& topic, const std::string& a, const std::string* b = nullptr);
  void drain_locked();

  mutable std::mutex mutex_;
  zmq::socket_t socket_;
  std::string endpoint_;
  std::string rig_;
  int fd_ = -1;
  std::string calibration_id_, calibration_body_, status_body_;
  std::atomic<uint64_t> seq_{0}, subscriptions_{0}, send_failures_{0};
};

}  // namespace stipple::daemon
