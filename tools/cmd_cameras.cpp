// stipple cameras: what every camera driver of this build sees.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <iostream>

#include "drivers/rig.hpp"
#include "tools/commands.hpp"

namespace stipple::tools {
namespace {

int run_cameras() {
  int found = 0;
#ifdef STIPPLE_HAVE_ARAVIS
  const auto devices = drivers::list_aravis_devices();
  std::cout << fmt::format("aravis: {} camera{}\n", devices.size(), devices.size() == 1 ? "" : "s");
  if (!devices.empty()) {
    std::cout << fmt::format("  {:<28} {:<12} {:<16} {:<14} {:<11} {}\n", "id", "vendor", "model", "serial", "protocol",
                             "address");
    for (const auto& d : devices)
      std::cout << fmt::format("  {:<28} {:<12} {:<16} {:<14} {:<11} {}\n", d.id, d.vendor, d.model, d.serial,
                               d.protocol, d.address);
  }
  found += static_cast<int>(devices.size());
#else
  std::cout << "aravis: not in this build (built without Aravis: -DSTIPPLE_WITH_ARAVIS=OFF or libaravis-dev missing)\n";
#endif
  // V4L2: every node, with what VIDIOC_QUERYCAP says; only capture nodes count as cameras.
  const auto nodes = drivers::list_v4l2_devices();
  std::cout << fmt::format("v4l2: {} device{} (/dev/video*)\n", nodes.size(), nodes.size() == 1 ? "" : "s");
  if (!nodes.empty()) {
    std::cout << fmt::format("  {:<14} {:<12} {:<24} {:<28} {:<26} {}\n", "device", "driver", "card", "bus_info",
                             "capabilities", "formats");
    for (const auto& d : nodes) {
      if (!d.error.empty()) {
        std::cout << fmt::format("  {:<14} {}\n", d.path, d.error);
        continue;
      }
      std::cout << fmt::format("  {:<14} {:<12} {:<24} {:<28} {:<26} {}\n", d.path, d.driver, d.card, d.bus_info,
                               fmt::join(d.capabilities_names, ","), fmt::join(d.pixel_formats, " "));
      if (d.capture) ++found;
    }
  }
#ifdef STIPPLE_HAVE_LIBCAMERA
  try {
    const auto manager = drivers::lc::system_manager();
    const auto cams = manager->cameras();
    std::cout << fmt::format("libcamera: {} camera{} (libcamera {})\n", cams.size(), cams.size() == 1 ? "" : "s",
                             manager->version());
    if (!cams.empty()) {
      std::cout << fmt::format("  {:<48} {}\n", "id", "model");
      for (const auto& c : cams) std::cout << fmt::format("  {:<48} {}\n", c.id, c.model);
    }
    found += static_cast<int>(cams.size());
  } catch (const std::exception& e) {
    std::cout << fmt::format("libcamera: cannot list cameras: {}\n", e.what());
  }
#else
  std::cout << "libcamera: not in this build (built without libcamera: -DSTIPPLE_WITH_LIBCAMERA=OFF or libcamera-dev "
               "missing)\n";
#endif
  std::cout << "replay: plays capture directories, no devices\n";
  if (found == 0) std::cout << "no cameras\n";
  return 0;
}

}  // namespace

void add_cameras_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand(
      "cameras",
      "List the cameras every driver of this build sees (Aravis: GigE Vision and USB3 Vision devices; V4L2: "
      "/dev/video* nodes; libcamera: its cameras)");
  cmd->callback([&exit_code] { exit_code = run_cameras(); });
}

}  // namespace stipple::tools
