// Writes the seed corpora of the wire-format fuzz targets from the real encoders, so
// the seeds are exactly what stippled sends:
// fuzz_wire_seeds <corpus dir> writes <dir>/fuzz_samples_message/*,
// fuzz_status_message/*, fuzz_calibration_message/*
// (frames separated by NUL bytes, see fuzz_input.hpp). Not run by CI: the output is
// kept in tests/fuzz/corpus/.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/wire/calibration_message.hpp"
#include "common/wire/samples_message.hpp"
#include "common/wire/status_message.hpp"

namespace fs = std::filesystem;
using namespace stipple;

namespace {

void write(const fs::path& file, const std::vector<std::string>& parts) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  for (size_t i = 0; i < parts.size(); ++i) {
    if (i) out.put('\0');
    out << parts[i];
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_wire_seeds <corpus dir>\n";
    return 2;
  }
  const fs::path dir = argv[1];

  wire::SamplesHeader h;
  h.rig = "MB2014";
  h.seq = 7;
  h.capture_id = 3;
  h.timestamp_ns = 1'700'000'000'000'000'000;
  h.publish_time_ns = 1'700'000'000'050'000'000;
  h.budget = 3;
  h.poi_pixels = 1000;
  h.mode = "fast";
  h.seed = 42;
  h.calibration_id = "0123456789abcdef";
  h.stages_ms = {{"match", 12.5}, {"sample", 3.25}};
  h.counters = {{"dropped", 1}, {"unpaired_left", 0}};
  h.flags.below_budget = true;
  std::vector<Sample> samples = {{0.1f, -0.2f, 1.5f, 0, 0, -1, 0.01f, 100, 200, 0},
                                 {0.2f, -0.1f, 1.6f, 0.6f, 0, -0.8f, 0.02f, 120, 210, 1},
                                 {0.3f, 0.0f, 1.7f, 0, 0.6f, -0.8f, 0.03f, 140, 220, 2}};
  auto m = wire::encode_samples(h, samples);
  write(dir / "fuzz_samples_message" / "three_samples", {m.topic, m.header, m.payload});
  wire::SamplesHeader empty;
  empty.rig = "r";
  empty.mode = "paper";
  empty.flags.empty_surface = true;
  m = wire::encode_samples(empty, {});
  write(dir / "fuzz_samples_message" / "empty_cloud", {m.topic, m.header, m.payload});

  wire::StatusReport s;
  s.rig = "MB2014";
  s.seq = 12;
  s.time_ns = 1'700'000'000'000'000'000;
  s.uptime_s = 12.5;
  s.state = "running";
  s.calibration_id = "0123456789abcdef";
  s.fps = 4.5;
  s.input_fps = 5;
  s.latency_ms = {80, 120, 40};
  s.stages_ms = {{"match", {30, 45, 40}}, {"sample", {5, 9, 40}}};
  s.queues = {{"pairs", 1, 4, 3}, {"clouds", 0, 8, 2}};
  s.counters = {{"published", 50}, {"dropped", 2}};
  s.cameras = {{"left", "replay:left:MB2014-im0", "streaming", {{"delivered", 52}}},
               {"right", "replay:right:MB2014-im1", "streaming", {{"delivered", 52}}}};
  s.since_last_pair_s = 0.2;
  s.sampler = {5000, "fast", 1, false};
  write(dir / "fuzz_status_message" / "running", {wire::status_topic(s.rig), wire::encode_status(s)});
  wire::StatusReport starting;
  starting.rig = "r";
  starting.state = "starting";
  write(dir / "fuzz_status_message" / "starting", {wire::status_topic("r"), wire::encode_status(starting)});

  // tests/data/middlebury/Teddy/calib.txt as drivers::parse_middlebury_calibration reads it.
  StereoCalibration calib;
  calib.image_size = {450, 375};
  calib.M1 = (cv::Mat_<double>(3, 3) << 1500, 0, 199, 0, 1500, 187, 0, 0, 1);
  calib.M2 = (cv::Mat_<double>(3, 3) << 1500, 0, 251, 0, 1500, 187, 0, 0, 1);
  calib.D1 = cv::Mat::zeros(1, 5, CV_64F);
  calib.D2 = cv::Mat::zeros(1, 5, CV_64F);
  calib.R = cv::Mat::eye(3, 3, CV_64F);
  calib.T = (cv::Mat_<double>(3, 1) << -0.08, 0, 0);
  calib.R1 = cv::Mat::eye(3, 3, CV_64F);
  calib.R2 = cv::Mat::eye(3, 3, CV_64F);
  calib.P1 = (cv::Mat_<double>(3, 4) << 1500, 0, 199, 0, 0, 1500, 187, 0, 0, 0, 1, 0);
  calib.P2 = (cv::Mat_<double>(3, 4) << 1500, 0, 251, -120, 0, 1500, 187, 0, 0, 0, 1, 0);
  calib.Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -199, 0, 1, 0, -187, 0, 0, 0, 1500, 0, 0, 12.5, 650);
  calib.prerectified = true;
  calib.source = "tests/data/middlebury/Teddy/calib.txt";
  calib.id = "5c0ffee15bad1dea";
  write(dir / "fuzz_calibration_message" / "middlebury",
        {wire::calibration_topic("MB2014"), wire::encode_calibration("MB2014", calib)});
  return 0;
}
