#pragma once
// A stereo rig: two camera drivers, chosen by the config's driver name, feeding one
// rig synchronizer. The one place that knows every driver (an explicit list: static
// libraries would drop self-registering objects).
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/types/calibration.hpp"
#include "drivers/aravis/aravis_driver.hpp"
#include "drivers/camera_driver.hpp"
#include "drivers/capture.hpp"
#include "drivers/libcamera/libcamera_driver.hpp"
#include "drivers/replay/replay_driver.hpp"
#include "drivers/rig_sync.hpp"
#include "drivers/v4l2/v4l2_driver.hpp"

namespace stipple::drivers {

struct RigOptions {
  std::string driver = "replay";      // one of rig_driver_names()
  ReplayOptions replay;               // driver "replay"
  AravisRigOptions aravis;            // driver "aravis" (built with STIPPLE_HAVE_ARAVIS)
  V4l2RigOptions v4l2;                // driver "v4l2"
  LibcameraRigOptions libcamera;      // driver "libcamera" (built with STIPPLE_HAVE_LIBCAMERA)
  std::optional<SyncOptions> sync;    // default: the driver's (replay: the recorded capture ids)
  std::filesystem::path calibration;  // live rigs: the calibration file; replay: optional override
};

std::vector<std::string> rig_driver_names();

struct CameraStatus {
  std::string name;
  DriverState state = DriverState::Stopped;
  DriverCounters counters;
};

struct RigStatus {
  CameraStatus cameras[2];
  SyncCounters sync;
};

class Rig {
 public:
  // Opens the rig described by `options`; throws InputError for bad options or files.
  explicit Rig(const RigOptions& options);
  ~Rig();
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  const StereoCalibration& calibration() const { return calibration_; }
  const std::string& name() const { return name_; }

  void start(RigSynchronizer::PairSink sink);
  void stop();
  // True when every camera has finished its stream (replay without loop).
  bool finished() const;
  RigStatus status() const;

 private:
  std::string name_;
  std::optional<Capture> capture_;  // replay only: kept alive for the replay streams
  StereoCalibration calibration_;
  SyncOptions sync_options_;
  std::vector<std::unique_ptr<CameraDriver>> cameras_;
  std::unique_ptr<RigSynchronizer> sync_;
};

}  // namespace stipple::drivers
