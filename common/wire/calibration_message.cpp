#include "common/wire/calibration_message.hpp"

#include <nlohmann/json.hpp>

#include "common/json/json_reader.hpp"
#include "common/types/error.hpp"

namespace stipple::wire {
namespace {

using Json = nlohmann::json;
using stipple::json::ObjectReader;

struct MatrixField {
  cv::Mat StereoCalibration::*member;
  const char* name;
  int rows, cols;  // 0: any (distortion vectors vary in length)
};
constexpr MatrixField kMatrices[] = {
    {&StereoCalibration::M1, "M1", 3, 3}, {&StereoCalibration::D1, "D1", 0, 0}, {&StereoCalibration::M2, "M2", 3, 3},
    {&StereoCalibration::D2, "D2", 0, 0}, {&StereoCalibration::R, "R", 3, 3},   {&StereoCalibration::T, "T", 3, 1},
    {&StereoCalibration::R1, "R1", 3, 3}, {&StereoCalibration::R2, "R2", 3, 3}, {&StereoCalibration::P1, "P1", 3, 4},
    {&StereoCalibration::P2, "P2", 3, 4}, {&StereoCalibration::Q, "Q", 4, 4},
};

Json rows_of(const cv::Mat& m) {
  Json rows = Json::array();
  cv::Mat d;
  if (!m.empty()) m.convertTo(d, CV_64F);
  for (int r = 0; r < d.rows; ++r) {
    Json row = Json::array();
    for (int c = 0; c < d.cols; ++c) row.push_back(d.at<double>(r, c));
    rows.push_back(row);
  }
  return rows;
}

cv::Mat matrix_of(ObjectReader& r, const MatrixField& f) {
  const Json v = r.required<Json>(f.name);
  const auto bad = [&](const std::string& why) { r.fail(f.name, why + ", got " + v.dump()); };
  if (!v.is_array()) bad("expected an array of rows");
  if (v.empty()) return {};
  const int rows = static_cast<int>(v.size());
  const int cols = v[0].is_array() ? static_cast<int>(v[0].size()) : 0;
  if (cols == 0) bad("expected an array of non-empty rows");
  if (f.rows && (rows != f.rows || cols != f.cols))
    bad("expected " + std::to_string(f.rows) + "x" + std::to_string(f.cols));
  cv::Mat m(rows, cols, CV_64F);
  for (int i = 0; i < rows; ++i) {
    if (!v[static_cast<size_t>(i)].is_array() || static_cast<int>(v[static_cast<size_t>(i)].size()) != cols)
      bad("rows of unequal length");
    for (int j = 0; j < cols; ++j) {
      const Json& x = v[static_cast<size_t>(i)][static_cast<size_t>(j)];
      if (!x.is_number()) bad("expected numbers");
      m.at<double>(i, j) = x.get<double>();
    }
  }
  return m;
}

}  // namespace

std::string calibration_topic(std::string_view rig) {
  return std::string(kCalibrationTopicPrefix) + std::string(rig);
}

std::string encode_calibration(std::string_view rig, const StereoCalibration& c) {
  Json j = {
      {"schema", kCalibrationSchema},
      {"schema_version", kCalibrationSchemaVersion},
      {"rig", rig},
      {"calibration_id", c.id},
      {"source", c.source},
      {"image_size", {c.image_size.width, c.image_size.height}},
      {"prerectified", c.prerectified},
  };
  for (const auto& f : kMatrices) j[f.name] = rows_of(c.*f.member);
  return j.dump();
}

DecodedCalibration decode_calibration(std::string_view topic, std::string_view body) {
  if (!topic.starts_with(kCalibrationTopicPrefix))
    throw InputError("calibration message: topic",
                     "expected prefix " + std::string(kCalibrationTopicPrefix) + ", got '" + std::string(topic) + "'");
  const Json doc = stipple::json::parse(body, "calibration message");
  ObjectReader r(doc, "calibration message");  // not finish()ed: later keys are ignored
  if (r.required<std::string>("schema") != kCalibrationSchema)
    r.fail("schema", "expected " + std::string(kCalibrationSchema) + ", got " + doc["schema"].dump());
  if (const int v = r.required<int>("schema_version"); v != kCalibrationSchemaVersion)
    r.fail("schema_version", "unsupported version " + std::to_string(v));
  DecodedCalibration d;
  d.rig = r.required<std::string>("rig");
  if (std::string(topic) != calibration_topic(d.rig))
    r.fail("rig", "'" + d.rig + "' does not match topic '" + std::string(topic) + "'");
  StereoCalibration& c = d.calibration;
  c.id = r.required<std::string>("calibration_id");
  c.source = r.required<std::string>("source");
  c.prerectified = r.required<bool>("prerectified");
  const Json size = r.required<Json>("image_size");
  if (!size.is_array() || size.size() != 2 || !size[0].is_number_integer() || !size[1].is_number_integer())
    r.fail("image_size", "expected [width, height], got " + size.dump());
  c.image_size = cv::Size(size[0].get<int>(), size[1].get<int>());
  for (const auto& f : kMatrices) c.*f.member = matrix_of(r, f);
  return d;
}

}  // namespace stipple::wire
