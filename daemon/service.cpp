#include "daemon/service.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace stipple::daemon {

Service::Service(const config::Config& config) : config_(config), context_(1) {
  rig_ = std::make_unique<drivers::Rig>(config_.rig_options);
  rig_name_ = config_.rig.empty() ? rig_->name() : config_.rig;
  const StereoCalibration& calib = rig_->calibration();
  spdlog::info("rig {}: calibration {} ({}x{}, f={:.1f} px, baseline={:.4f} m, id {})", rig_name_, calib.source,
               calib.image_size.width, calib.image_size.height, calib.focal_px(), calib.baseline_m(), calib.id);
  pipeline_ = std::make_shared<const pipeline::Pipeline>(calib, config_.pipeline);
  publisher_ = std::make_unique<Publisher>(context_, config_.publish, rig_name_, calib.id);
  runner_ = std::make_unique<pipeline::SerialRunner>(
      pipeline_, [this](const pipeline::CaptureInfo& info, SampleCloud&& cloud) {
        if (cloud.flags.budget_clamped)
          spdlog::warn("capture {}: budget {} above the {} eligible POI pixels: clamped", info.capture_id, cloud.budget,
                       cloud.eligible_pixels);
        if (cloud.flags.empty_surface)
          spdlog::warn("capture {}: empty POI, publishing an empty cloud", info.capture_id);
        publisher_->publish(info, cloud, counters());
        spdlog::debug("capture {}: {} samples published", info.capture_id, cloud.samples.size());
      });
  spdlog::info("publishing stipple/samples/{} on {}", rig_name_, publisher_->endpoint());
}

Service::~Service() {
  stop();
}

void Service::start() {
  rig_->start([this](FramePair&& pair) { runner_->submit(std::move(pair)); });
}

void Service::stop() {
  if (runner_) runner_->stop();
  if (rig_) rig_->stop();
}

bool Service::finished() const {
  return rig_->finished();
}

std::map<std::string, uint64_t> Service::counters() const {
  const drivers::RigStatus rs = rig_->status();
  const pipeline::RunnerCounters rc = runner_->counters();
  return {{"pairs", rs.sync.pairs},
          {"unpaired_left", rs.sync.unpaired_left},
          {"unpaired_right", rs.sync.unpaired_right},
          {"dropped", rc.dropped},
          {"failed", rc.failed},
          {"frame_failures", rs.cameras[0].counters.failures + rs.cameras[1].counters.failures}};
}

std::string Service::summary() const {
  const auto c = counters();
  return fmt::format("published {} clouds; pairs {}, unpaired {}+{}, dropped {}, failed {}, frame failures {}",
                     publisher_->published(), c.at("pairs"), c.at("unpaired_left"), c.at("unpaired_right"),
                     c.at("dropped"), c.at("failed"), c.at("frame_failures"));
}

}  // namespace stipple::daemon
