#include "daemon/control.hpp"

#include <spdlog/spdlog.h>

#include <filesystem>

#include "common/types/error.hpp"
#include "daemon/security.hpp"

namespace stipple::daemon {

nlohmann::json error_reply(const std::string& message) {
  return {{"ok", false}, {"error", message}};
}

ControlSocket::ControlSocket(zmq::context_t& context, const std::string& endpoint, const config::CurveOptions& curve,
                             ZapHandler* zap)
    : socket_(context, zmq::socket_type::rep) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.set(zmq::sockopt::maxmsgsize, int64_t{1} << 20);  // requests are small
  if (curve.enabled()) {
    if (!zap) throw InputError("control.curve", "CURVE needs the ZAP handler");
    make_curve_server(socket_, curve, "stipple-control", *zap);
  }
  if (endpoint.starts_with("ipc://")) {
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(endpoint.substr(6)).parent_path(), ec);
  }
  try {
    socket_.bind(endpoint);
  } catch (const zmq::error_t& e) {
    throw InputError("control endpoint \"" + endpoint + "\"", std::string("cannot bind: ") + e.what());
  }
  endpoint_ = socket_.get(zmq::sockopt::last_endpoint);
}

ControlSocket::~ControlSocket() = default;

std::optional<nlohmann::json> ControlSocket::receive() {
  std::vector<zmq::message_t> frames;
  zmq::message_t m;
  do {
    if (!socket_.recv(m, zmq::recv_flags::dontwait)) {
      if (frames.empty()) return std::nullopt;
      break;
    }
    frames.push_back(std::move(m));
  } while (socket_.get(zmq::sockopt::rcvmore));
  if (frames.size() != 1) {
    reply(error_reply("expected one frame holding a JSON object, got " + std::to_string(frames.size()) + " frames"));
    return std::nullopt;
  }
  nlohmann::json request = nlohmann::json::parse(frames[0].to_string_view(), nullptr, false);
  if (request.is_discarded() || !request.is_object()) {
    reply(error_reply("not a JSON object: " + std::string(frames[0].to_string_view().substr(0, 200))));
    return std::nullopt;
  }
  if (!request.contains("cmd") || !request["cmd"].is_string()) {
    reply(error_reply("missing \"cmd\" (a string: status, stats, set or reload)"));
    return std::nullopt;
  }
  return request;
}

void ControlSocket::reply(const nlohmann::json& reply) {
  try {
    socket_.send(zmq::buffer(reply.dump()), zmq::send_flags::dontwait);
  } catch (const zmq::error_t& e) {
    spdlog::warn("control reply failed: {}", e.what());
  }
}

}  // namespace stipple::daemon
