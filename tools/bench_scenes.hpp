#pragma once
// The scenes `stipple bench` runs on, prepared as captures in a work directory:
//   Middlebury scenes by name (Adirondack, Piano, ...: tests/data/middlebury),
//   aloe — opencv-doc's 1282x1110 Aloe pair (JPEG) wrapped with a stated calibration,
//   box, pipe, wall — `stipple synth` scenes at their default size.
#include <filesystem>
#include <string>

namespace stipple::tools {

// The calibration given to Aloe (it ships without one): the Middlebury 2006 full-size
// values — f = 3740 px, baseline 160 mm, principal point at the image centre, the two
// principal points 270 px apart (Aloe's dmin) — and 224 disparities (its ground truth
// reaches 211 px).
inline constexpr double kAloeFocal = 3740, kAloeBaseline = 0.160, kAloeDoffs = 270;
inline constexpr int kAloeDisparities = 224;
inline constexpr const char* kAloeDir = "/usr/share/doc/opencv-doc/examples/data";

// Returns the capture directory of scene `name`, writing it under `work` if needed.
// Throws InputError for an unknown name or missing files.
std::filesystem::path prepare_scene(const std::string& name, const std::filesystem::path& work,
                                    const std::filesystem::path& middlebury_dir);

}  // namespace stipple::tools
