#pragma once
// The calibration message: [topic, body] on `stipple/calib/<rig>`, sent at start, when
// the calibration changes (a reload) and to every new subscriber at once. Its
// `calibration_id` is the samples header's. Specification: common/wire/WIRE_FORMAT.md.
#include <string>
#include <string_view>

#include "common/types/calibration.hpp"

namespace stipple::wire {

inline constexpr std::string_view kCalibrationSchema = "stipple.calibration";
inline constexpr int kCalibrationSchemaVersion = 1;
inline constexpr std::string_view kCalibrationTopicPrefix = "stipple/calib/";

std::string calibration_topic(std::string_view rig);
// The body frame: UTF-8 JSON, every matrix as an array of rows (CV_64F values).
std::string encode_calibration(std::string_view rig, const StereoCalibration& calibration);

struct DecodedCalibration {
  std::string rig;
  StereoCalibration calibration;  // matrices CV_64F; id and source as sent
};
// Checks schema, version, keys and matrix shapes; throws stipple::InputError.
DecodedCalibration decode_calibration(std::string_view topic, std::string_view body);

}  // namespace stipple::wire
