#include "daemon/publisher.hpp"

#include <spdlog/spdlog.h>

#include "common/types/error.hpp"
#include "common/wire/calibration_message.hpp"
#include "common/wire/samples_message.hpp"
#include "common/wire/status_message.hpp"
#include "daemon/security.hpp"

namespace stipple::daemon {

Publisher::Publisher(zmq::context_t& context, const config::PublishOptions& options, std::string rig, ZapHandler* zap)
    : socket_(context, zmq::socket_type::xpub), rig_(std::move(rig)) {
  socket_.set(zmq::sockopt::sndhwm, options.send_hwm);
  socket_.set(zmq::sockopt::linger, options.linger_ms);
  socket_.set(zmq::sockopt::xpub_verbose, 1);  // every subscription, not only a topic's first
  if (options.curve.enabled()) {
    if (!zap) throw InputError("publish.curve", "CURVE needs the ZAP handler");
    make_curve_server(socket_, options.curve, "stipple-publish", *zap);
  }
  try {
    socket_.bind(options.endpoint);
  } catch (const zmq::error_t& e) {
    throw InputError("publish endpoint \"" + options.endpoint + "\"", std::string("cannot bind: ") + e.what());
  }
  endpoint_ = socket_.get(zmq::sockopt::last_endpoint);
  fd_ = socket_.get(zmq::sockopt::fd);
}

bool Publisher::send(const std::string& topic, const std::string& a, const std::string* b) {
  try {
    socket_.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    socket_.send(zmq::buffer(a), (b ? zmq::send_flags::sndmore : zmq::send_flags::none) | zmq::send_flags::dontwait);
    if (b) socket_.send(zmq::buffer(*b), zmq::send_flags::dontwait);
    return true;
  } catch (const zmq::error_t& e) {
    ++send_failures_;
    spdlog::warn("publish on {} failed: {}", topic, e.what());
    return false;
  }
}

void Publisher::publish(const pipeline::CaptureInfo& capture, const SampleCloud& cloud,
                        const std::map<std::string, uint64_t>& counters) {
  wire::SamplesHeader h = wire::header_for(cloud);
  h.rig = rig_;
  h.capture_id = capture.capture_id;
  h.timestamp_ns = capture.timestamp_ns;
  h.clock = capture.clock;
  h.counters = counters;
  std::lock_guard lock(mutex_);
  h.seq = seq_;
  h.calibration_id = calibration_id_;
  h.publish_time_ns = now_ns(CLOCK_REALTIME);
  const wire::SamplesMessage m = wire::encode_samples(h, cloud.samples);
  if (send(m.topic, m.header, &m.payload)) ++seq_;
  drain_locked();  // our send may have taken the fd's wake-up for a subscription
}

void Publisher::set_calibration(const StereoCalibration& calibration) {
  std::string body = wire::encode_calibration(rig_, calibration);
  std::lock_guard lock(mutex_);
  calibration_id_ = calibration.id;
  calibration_body_ = std::move(body);
  send(wire::calibration_topic(rig_), calibration_body_);
}

void Publisher::publish_status(const std::string& body) {
  std::lock_guard lock(mutex_);
  status_body_ = body;
  send(wire::status_topic(rig_), status_body_);
  drain_locked();
}

void Publisher::serve_subscriptions() {
  std::lock_guard lock(mutex_);
  drain_locked();
}

void Publisher::drain_locked() {
  const std::string calib_topic = wire::calibration_topic(rig_), status_topic = wire::status_topic(rig_);
  zmq::message_t m;
  while (socket_.get(zmq::sockopt::events) & ZMQ_POLLIN) {
    if (!socket_.recv(m, zmq::recv_flags::dontwait)) break;
    const std::string_view s = m.to_string_view();
    if (s.empty() || s[0] != 1) continue;  // an unsubscription
    ++subscriptions_;
    const std::string_view prefix = s.substr(1);
    // A subscription matches a topic it is a prefix of ("" and "stipple/" match all).
    if (!calibration_body_.empty() && std::string_view(calib_topic).starts_with(prefix))
      send(calib_topic, calibration_body_);
    if (!status_body_.empty() && std::string_view(status_topic).starts_with(prefix)) send(status_topic, status_body_);
  }
}

void Publisher::set_send_hwm(int hwm) {
  std::lock_guard lock(mutex_);
  socket_.set(zmq::sockopt::sndhwm, hwm);
}

void Publisher::set_linger(int ms) {
  std::lock_guard lock(mutex_);
  socket_.set(zmq::sockopt::linger, ms);
}

}  // namespace stipple::daemon
