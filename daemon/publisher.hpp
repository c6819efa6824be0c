#pragma once
// The samples publisher: a ZeroMQ PUB socket sending one multipart message per capture
// (common/wire/WIRE_FORMAT.md). PUB never blocks: a subscriber at its high-water mark
// loses new messages (counted by the subscriber through `seq` gaps); ZMQ_LINGER bounds
// how long closing waits, so a stalled subscriber cannot hold up exit.
//
// Not thread-safe: call publish() from one thread at a time.
#include <map>
#include <string>
#include <zmq.hpp>

#include "common/types/sample_cloud.hpp"
#include "config/config.hpp"
#include "pipeline/runner.hpp"

namespace stipple::daemon {

class Publisher {
 public:
  Publisher(zmq::context_t& context, const config::PublishOptions& options, std::string rig,
            std::string calibration_id);

  void publish(const pipeline::CaptureInfo& capture, const SampleCloud& cloud,
               const std::map<std::string, uint64_t>& counters);

  // The endpoint actually bound ("tcp://127.0.0.1:*" becomes the chosen port).
  const std::string& endpoint() const { return endpoint_; }
  uint64_t published() const { return seq_; }

 private:
  zmq::socket_t socket_;
  std::string endpoint_;
  std::string rig_;
  std::string calibration_id_;
  uint64_t seq_ = 0;
};

}  // namespace stipple::daemon
