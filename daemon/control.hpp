#pragma once
// The control socket: ZeroMQ REP, one JSON object per request ({"cmd": "status"})
// and one per reply ({"ok": true, ...} or {"ok": false, "error": "..."}). The commands
// themselves are the service's (daemon/service.hpp); this is the socket and the
// framing: anything that is not one frame holding a JSON object with a string "cmd" is
// answered with an error here.
//
// Thread-bound: created, read and answered on the daemon's io thread.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <zmq.hpp>

#include "config/config.hpp"

namespace stipple::daemon {

class ZapHandler;

class ControlSocket {
 public:
  // Binds `endpoint` (ipc:// paths get their directory created); throws InputError.
  ControlSocket(zmq::context_t& context, const std::string& endpoint, const config::CurveOptions& curve,
                ZapHandler* zap);
  ~ControlSocket();

  zmq::socket_t& socket() { return socket_; }
  const std::string& endpoint() const { return endpoint_; }
  // The next request, or nullopt when it was malformed (its error reply already sent)
  // or none was waiting. Every request returned must get exactly one reply().
  std::optional<nlohmann::json> receive();
  void reply(const nlohmann::json& reply);

 private:
  zmq::socket_t socket_;
  std::string endpoint_;
};

// {"ok": false, "error": message}
nlohmann::json error_reply(const std::string& message);

}  // namespace stipple::daemon
