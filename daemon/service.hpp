#pragma once
// stippled's service: the rig, the runner around the pipeline, and the publisher,
// wired together from one config.
#include <memory>
#include <zmq.hpp>

#include "config/config.hpp"
#include "daemon/publisher.hpp"
#include "drivers/rig.hpp"
#include "pipeline/runner.hpp"

namespace stipple::daemon {

class Service {
 public:
  // Opens the rig, builds the pipeline and binds the publisher; throws InputError.
  explicit Service(const config::Config& config);
  ~Service();

  void start();
  void stop();
  // True when the rig's streams ended (replay without loop) and all work is done.
  bool finished() const;
  const std::string& endpoint() const { return publisher_->endpoint(); }
  const std::string& rig_name() const { return rig_name_; }
  // A one-line summary of the counters, for the log.
  std::string summary() const;

 private:
  std::map<std::string, uint64_t> counters() const;

  config::Config config_;
  zmq::context_t context_;
  std::unique_ptr<drivers::Rig> rig_;
  std::string rig_name_;
  std::unique_ptr<Publisher> publisher_;
  std::shared_ptr<const pipeline::Pipeline> pipeline_;
  std::unique_ptr<pipeline::Runner> runner_;
};

}  // namespace stipple::daemon
