#pragma once
// V4L2 pixel formats the driver converts to gray: their fourcc codes, the names the
// config uses (the fourcc without trailing spaces: "GREY", "Y16", "YUYV") and their
// memory layout (drivers/pixel_layout.hpp).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "drivers/pixel_layout.hpp"

namespace stipple::drivers::v4l2 {

// The fourcc of a supported name ("GREY"), or nullopt.
std::optional<uint32_t> pixel_format_code(std::string_view name);
// The layout of a supported fourcc, or nullopt.
std::optional<PixelLayoutInfo> pixel_layout(uint32_t fourcc);
// Any fourcc as text, trailing spaces trimmed ("Y16"); unprintable codes as 0x%08x.
std::string fourcc_name(uint32_t fourcc);
// Every supported name, in the order the config lists them.
const std::vector<std::string>& supported_pixel_formats();

}  // namespace stipple::drivers::v4l2
