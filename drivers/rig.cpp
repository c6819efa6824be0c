#include "drivers/rig.hpp"

#include <spdlog/spdlog.h>

#include "common/types/error.hpp"
#include "drivers/calibration.hpp"

namespace stipple::drivers {

std::vector<std::string> rig_driver_names() {
  std::vector<std::string> names = {"replay"};
#ifdef STIPPLE_HAVE_ARAVIS
  names.emplace_back("aravis");
#endif
  names.emplace_back("v4l2");
#ifdef STIPPLE_HAVE_LIBCAMERA
  names.emplace_back("libcamera");
#endif
  return names;
}

Rig::Rig(const RigOptions& options) {
  if (options.driver == "replay") {
    capture_ = open_capture(options.replay.path);
    calibration_ = capture_->calibration;
    if (!options.calibration.empty()) {
      calibration_ = load_calibration(options.calibration);
      if (calibration_.image_size != capture_->calibration.image_size)
        throw InputError(options.calibration.string(), "image size differs from the capture's images");
    }
    name_ = capture_->manifest.rig;
    cameras_ = make_replay_cameras(options.replay, *capture_);
    // Recorded pairs replay as recorded: by the capture id each replayed frame carries
    // (the offset of the first pair kept for a config that asks for frame ids).
    sync_options_.by = PairBy::CaptureId;
    if (!capture_->manifest.pairs.empty()) {
      const auto& p = capture_->manifest.pairs.front();
      sync_options_.right_id_offset = static_cast<int64_t>(p.right.frame_id) - static_cast<int64_t>(p.left.frame_id);
    }
#ifdef STIPPLE_HAVE_ARAVIS
  } else if (options.driver == "aravis") {
    // Live cameras: the calibration is the rig's, and fixes the image size.
    if (options.calibration.empty())
      throw InputError("calibration", "required for driver \"aravis\" (the rig's calibration file)");
    calibration_ = load_calibration(options.calibration);
    name_ = "aravis";
    cameras_ = make_aravis_cameras(options.aravis, calibration_.image_size);
    sync_options_ = default_aravis_sync(options.aravis);
#endif
  } else if (options.driver == "v4l2") {
    if (options.calibration.empty())
      throw InputError("calibration", "required for driver \"v4l2\" (the rig's calibration file)");
    calibration_ = load_calibration(options.calibration);
    name_ = "v4l2";
    cameras_ = make_v4l2_cameras(options.v4l2, calibration_.image_size);
    sync_options_ = default_v4l2_sync(options.v4l2);
#ifdef STIPPLE_HAVE_LIBCAMERA
  } else if (options.driver == "libcamera") {
    if (options.calibration.empty())
      throw InputError("calibration", "required for driver \"libcamera\" (the rig's calibration file)");
    calibration_ = load_calibration(options.calibration);
    name_ = "libcamera";
    std::shared_ptr<lc::Manager> manager;
    try {
      manager = lc::system_manager();
    } catch (const std::exception& e) {
      throw InputError("libcamera", e.what());
    }
    cameras_ = make_libcamera_cameras(options.libcamera, calibration_.image_size, manager);
    sync_options_ = default_libcamera_sync(options.libcamera);
#endif
  } else {
    std::string names;
    for (const auto& n : rig_driver_names()) names += (names.empty() ? "" : ", ") + n;
    throw InputError("driver", "unknown driver \"" + options.driver + "\" (this build has: " + names + ")");
  }
  if (options.sync) sync_options_ = *options.sync;
}

Rig::~Rig() {
  stop();
}

void Rig::start(RigSynchronizer::PairSink sink) {
  sync_ = std::make_unique<RigSynchronizer>(sync_options_, std::move(sink));
  for (auto& cam : cameras_) {
    spdlog::info("rig {}: starting {}", name_, cam->describe());
    cam->start([this](Frame&& f) { sync_->push(std::move(f)); });
  }
}

void Rig::stop() {
  for (auto& cam : cameras_) cam->stop();
  if (sync_) sync_->flush();
}

bool Rig::finished() const {
  for (const auto& cam : cameras_)
    if (cam->state() != DriverState::Finished) return false;
  return true;
}

RigStatus Rig::status() const {
  RigStatus s;
  for (size_t i = 0; i < cameras_.size() && i < 2; ++i)
    s.cameras[i] = {cameras_[i]->describe(), cameras_[i]->state(), cameras_[i]->counters()};
  if (sync_) s.sync = sync_->counters();
  return s;
}

}  // namespace stipple::drivers
