// stipple cameras: what every camera driver of this build sees.
#include <fmt/format.h>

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
  std::cout << "replay: plays capture directories, no devices\n";
  if (found == 0) std::cout << "no cameras\n";
  return 0;
}

}  // namespace

void add_cameras_command(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand(
      "cameras", "List the cameras every driver of this build sees (Aravis: GigE Vision and USB3 Vision devices)");
  cmd->callback([&exit_code] { exit_code = run_cameras(); });
}

}  // namespace stipple::tools
