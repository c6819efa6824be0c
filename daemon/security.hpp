#pragma once
// CURVE on stippled's bound sockets and the ZAP handler that enforces each socket's
// allow-list of client public keys (ZeroMQ RFC 27). Without a ZAP handler any client
// that knows the server's public key would get in, so the handler is bound before any
// CURVE socket.
//
// Threads: the handler's socket is read and answered on the daemon's io thread;
// allow() may be called from any thread (a reload replaces a list).
#include <atomic>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "config/config.hpp"

namespace stipple::daemon {

class ZapHandler {
 public:
  explicit ZapHandler(zmq::context_t& context);  // binds inproc://zeromq.zap.01

  // Replaces the public keys (Z85) let in on sockets of ZAP domain `domain`.
  void allow(const std::string& domain, const std::vector<std::string>& keys);
  zmq::socket_t& socket() { return socket_; }
  // Answers one waiting request (call when socket() is readable).
  void handle();
  uint64_t accepted() const { return accepted_; }
  uint64_t refused() const { return refused_; }

 private:
  zmq::socket_t socket_;
  std::mutex mutex_;
  std::map<std::string, std::set<std::string>> allowed_;  // domain -> keys
  std::atomic<uint64_t> accepted_{0}, refused_{0};
};

// Makes `socket` (before bind) a CURVE server with the secret certificate of
// `options`, in ZAP domain `domain`, and loads the domain's allow-list into `zap`.
// Throws InputError for unreadable or malformed key files.
void make_curve_server(zmq::socket_t& socket, const config::CurveOptions& options, const std::string& domain,
                       ZapHandler& zap);

// Throws InputError naming `where` when `endpoint` binds beyond loopback without CURVE
// and `allow_remote` is false; warns when it is true.
void check_exposure(const std::string& where, const std::string& endpoint, bool curve, bool allow_remote);

}  // namespace stipple::daemon
