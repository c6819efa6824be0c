#include "daemon/publisher.hpp"

#include <spdlog/spdlog.h>

#include "common/types/error.hpp"
#include "common/wire/samples_message.hpp"

namespace stipple::daemon {

Publisher::Publisher(zmq::context_t& context, const config::PublishOptions& options, std::string rig,
                     std::string calibration_id)
    : socket_(context, zmq::socket_type::pub), rig_(std::move(rig)), calibration_id_(std::move(calibration_id)) {
  socket_.set(zmq::sockopt::sndhwm, options.send_hwm);
  socket_.set(zmq::sockopt::linger, options.linger_ms);
  try {
    socket_.bind(options.endpoint);
  } catch (const zmq::error_t& e) {
    throw InputError("publish endpoint \"" + options.endpoint + "\"", std::string("cannot bind: ") + e.what());
  }
  endpoint_ = socket_.get(zmq::sockopt::last_endpoint);
}

void Publisher::publish(const pipeline::CaptureInfo& capture, const SampleCloud& cloud,
                        const std::map<std::string, uint64_t>& counters) {
  wire::SamplesHeader h = wire::header_for(cloud);
  h.rig = rig_;
  h.seq = seq_++;
  h.capture_id = capture.capture_id;
  h.timestamp_ns = capture.timestamp_ns;
  h.clock = capture.clock;
  h.publish_time_ns = now_ns(CLOCK_REALTIME);
  h.calibration_id = calibration_id_;
  h.counters = counters;
  const wire::SamplesMessage m = wire::encode_samples(h, cloud.samples);
  try {
    socket_.send(zmq::buffer(m.topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    socket_.send(zmq::buffer(m.header), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    socket_.send(zmq::buffer(m.payload), zmq::send_flags::dontwait);
  } catch (const zmq::error_t& e) {
    spdlog::warn("publish of capture {} failed: {}", capture.capture_id, e.what());
  }
}

}  // namespace stipple::daemon
