#include "daemon/security.hpp"

#include <spdlog/spdlog.h>

#include "common/types/error.hpp"
#include "common/wire/curve_keys.hpp"
#include "daemon/endpoints.hpp"

namespace stipple::daemon {

ZapHandler::ZapHandler(zmq::context_t& context) : socket_(context, zmq::socket_type::rep) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind("inproc://zeromq.zap.01");
}

void ZapHandler::allow(const std::string& domain, const std::vector<std::string>& keys) {
  std::lock_guard lock(mutex_);
  allowed_[domain] = std::set<std::string>(keys.begin(), keys.end());
}

void ZapHandler::handle() {
  std::vector<zmq::message_t> frames;
  zmq::message_t m;
  do {
    if (!socket_.recv(m, zmq::recv_flags::dontwait)) return;
    frames.push_back(std::move(m));
  } while (socket_.get(zmq::sockopt::rcvmore));
  // version, request id, domain, address, identity, mechanism, credentials...
  std::string code = "400", text = "malformed request", user;
  if (frames.size() >= 6 && frames[0].to_string_view() == "1.0") {
    const std::string domain(frames[2].to_string_view());
    const std::string_view mechanism = frames[5].to_string_view();
    std::lock_guard lock(mutex_);
    const auto list = allowed_.find(domain);
    if (mechanism != "CURVE") {
      // Only our CURVE sockets have allow-lists; anything else is not ours to refuse.
      code = list == allowed_.end() ? "200" : "400";
      text = list == allowed_.end() ? "OK" : "CURVE required";
    } else if (frames.size() >= 7 && frames[6].size() == 32 && list != allowed_.end()) {
      char z85[41] = {};
      zmq_z85_encode(z85, static_cast<const uint8_t*>(frames[6].data()), 32);
      user = z85;
      const bool ok = list->second.contains(user);
      code = ok ? "200" : "400";
      text = ok ? "OK" : "public key not in the allow-list";
    } else {
      text = "no allow-list for ZAP domain \"" + domain + "\"";
    }
  }
  if (code == "200") {
    ++accepted_;
  } else {
    ++refused_;
    spdlog::warn("refused a connection: {}{}", text, user.empty() ? "" : " (client key " + user + ")");
  }
  const std::string id = frames.size() > 1 ? std::string(frames[1].to_string_view()) : "";
  socket_.send(zmq::buffer(std::string_view("1.0")), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(id), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(code), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(text), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(user), zmq::send_flags::sndmore);
  socket_.send(zmq::buffer(std::string_view()), zmq::send_flags::none);
}

void make_curve_server(zmq::socket_t& socket, const config::CurveOptions& options, const std::string& domain,
                       ZapHandler& zap) {
  const wire::CurveKeyPair server = wire::read_curve_secret(options.secret_key);
  zap.allow(domain, wire::read_authorized_keys(options.authorized_keys));
  socket.set(zmq::sockopt::zap_domain, domain);
  socket.set(zmq::sockopt::curve_server, true);
  socket.set(zmq::sockopt::curve_secretkey, server.secret_key);
}

void check_exposure(const std::string& where, const std::string& endpoint, bool curve, bool allow_remote) {
  if (curve || is_local_endpoint(endpoint)) return;
  if (!allow_remote)
    throw InputError(where, "\"" + endpoint +
                                "\" is reachable from other hosts without encryption: bind a loopback or ipc:// "
                                "endpoint, set \"curve\" (keys from `stipple keygen`), or set \"allow_remote\": true");
  spdlog::warn("{}: {} is reachable from other hosts without encryption or an allow-list (allow_remote)", where,
               endpoint);
}

}  // namespace stipple::daemon
