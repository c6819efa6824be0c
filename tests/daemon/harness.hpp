#pragma once
// stippled as a child process with its own config file, ipc:// sockets in a temp dir,
// and the clients the service tests talk to it with (SUB, REQ on the control socket).
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "tests/support/test_support.hpp"

namespace stipple::test {

inline const std::string kStippled = STIPPLE_STIPPLED;
inline const std::string kStipple = STIPPLE_STIPPLE;

using Json = nlohmann::json;
using namespace std::chrono_literals;

// Every frame of the next multipart message, or nullopt after `timeout`.
inline std::optional<std::vector<std::string>> recv_parts(zmq::socket_t& s, std::chrono::milliseconds timeout) {
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  zmq::poll(&item, 1, timeout);
  if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
  std::vector<std::string> parts;
  zmq::message_t m;
  do {
    if (!s.recv(m, zmq::recv_flags::none)) return std::nullopt;
    parts.emplace_back(m.to_string());
  } while (s.get(zmq::sockopt::rcvmore));
  return parts;
}

// A replay rig of the bundled capture, as fast as the pipeline goes, looping; the
// tests change what they need.
inline Json base_config(const TempDir& tmp) {
  return {{"rig", "svc"},
          {"driver", "replay"},
          {"replay", {{"path", bundled_capture().string()}, {"pace", "fast"}, {"loop", true}}},
          {"sampler", {{"budget", 1500}}},
          {"publish", {{"endpoint", "ipc://" + (tmp / "pub").string()}}},
          {"control", {{"endpoint", "ipc://" + (tmp / "ctl").string()}}}};
}

class Daemon {
 public:
  Daemon(const TempDir& tmp, const Json& config, const std::vector<std::string>& env = {},
         const std::vector<std::string>& extra_args = {})
      : config_file_(tmp / "stippled.json") {
    write_config(config);
    publish_ = config["publish"]["endpoint"].get<std::string>();
    control_ = config["control"]["endpoint"].get<std::string>();
    std::vector<std::string> args = {"--config", config_file_.string()};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    process_ = std::make_unique<Process>(kStippled, args, tmp.path(), env);
  }
  ~Daemon() {
    if (process_->running()) {
      process_->signal(SIGTERM);
      process_->wait(10s);
    }
  }

  void write_config(const Json& config) const { write_text(config_file_, config.dump(2)); }
  const std::string& publish() const { return publish_; }
  const std::string& control_endpoint() const { return control_; }
  Process& process() { return *process_; }
  std::string log() const { return process_->err(); }

  // One request on a fresh REQ socket; nullopt when no reply came within `timeout`.
  std::optional<Json> request_raw(const std::string& text, std::chrono::milliseconds timeout = 20s,
                                  const std::function<void(zmq::socket_t&)>& setup = {}) {
    zmq::socket_t req(ctx_, zmq::socket_type::req);
    req.set(zmq::sockopt::linger, 0);
    if (setup) setup(req);
    req.connect(control_);
    req.send(zmq::buffer(text), zmq::send_flags::none);
    const auto parts = recv_parts(req, timeout);
    if (!parts) return std::nullopt;
    return Json::parse(parts->front());
  }
  Json request(const Json& r, std::chrono::milliseconds timeout = 20s) {
    const auto reply = request_raw(r.dump(), timeout);
    EXPECT_TRUE(reply) << "no reply to " << r.dump() << "\n" << log();
    return reply.value_or(Json{{"ok", false}, {"error", "no reply"}});
  }
  Json stats() { return request({{"cmd", "stats"}})["stats"]; }

  // Waits until the control socket answers (sockets bound, service running).
  void wait_up() {
    const auto reply = request({{"cmd", "status"}}, 60s);
    ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump() << "\n" << log();
  }

  // Waits until the log holds `needle` (from byte `from` on).
  bool wait_log(const std::string& needle, std::chrono::milliseconds timeout = 30s, size_t from = 0) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    do {
      const std::string l = log();
      if (l.size() > from && l.find(needle, from) != std::string::npos) return true;
      std::this_thread::sleep_for(50ms);
    } while (std::chrono::steady_clock::now() < end);
    return false;
  }

  // SIGTERM (or `sig`); the exit code, -1 when still running after `timeout`.
  int stop(int sig = SIGTERM, std::chrono::milliseconds timeout = 10s) {
    process_->signal(sig);
    return process_->wait(timeout);
  }

  zmq::context_t& context() { return ctx_; }

 private:
  std::filesystem::path config_file_;
  std::string publish_, control_;
  zmq::context_t ctx_{1};
  std::unique_ptr<Process> process_;
};

// A SUB socket on `endpoint` for `topics` ("" for all).
inline zmq::socket_t subscriber(zmq::context_t& ctx, const std::string& endpoint,
                                const std::vector<std::string>& topics,
                                const std::function<void(zmq::socket_t&)>& setup = {}) {
  zmq::socket_t s(ctx, zmq::socket_type::sub);
  s.set(zmq::sockopt::linger, 0);
  if (setup) setup(s);
  for (const auto& t : topics) s.set(zmq::sockopt::subscribe, t);
  s.connect(endpoint);
  return s;
}

}  // namespace stipple::test
