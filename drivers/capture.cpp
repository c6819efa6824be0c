#include "drivers/capture.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "common/json/json_reader.hpp"
#include "common/types/error.hpp"
#include "drivers/calibration.hpp"

namespace stipple::drivers {
namespace fs = std::filesystem;
namespace {

void check_relative(const json::ObjectReader& r, std::string_view key, const std::string& p) {
  const fs::path path(p);
  if (p.empty()) r.fail(key, "must not be empty");
  if (path.is_absolute()) r.fail(key, "must be relative to the capture directory, got \"" + p + "\"");
  for (const auto& part : path)
    if (part == "..") r.fail(key, "must stay inside the capture directory, got \"" + p + "\"");
}

CaptureFrame read_frame(json::ObjectReader r) {
  CaptureFrame f;
  f.frame_id = r.required<uint64_t>("frame_id");
  f.timestamp_ns = r.required<int64_t>("timestamp_ns");
  f.image = r.required<std::string>("image");
  check_relative(r, "image", f.image);
  r.finish();
  return f;
}

// Makes the directory entries in `dir` (a rename, a new file) durable: without it a
// power cut after the rename may still lose the entry.
void sync_directory(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw InputError(dir.string(), std::string("cannot open directory: ") + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw InputError(dir.string(), std::string("cannot flush directory: ") + std::strerror(err));
}

}  // namespace

void write_file_atomic(const fs::path& file, std::string_view text) {
  write_file_atomic(file, text.data(), text.size());
}

void write_file_atomic(const fs::path& file, const void* data, size_t size) {
  const fs::path tmp = file.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  // Errors name the file being written (its temporary twin is an implementation
  // detail, and is removed).
  if (fd < 0) throw InputError(file.string(), std::string("cannot create: ") + std::strerror(errno));
  const auto* p = static_cast<const char*>(data);
  size_t left = size;
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw InputError(file.string(), std::string("write failed: ") + std::strerror(err));
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  int flush_error = errno;
  const bool closed = ::close(fd) == 0;  // always closed, even when fsync failed
  if (synced && !closed) flush_error = errno;
  if (!synced || !closed) {
    ::unlink(tmp.c_str());
    throw InputError(file.string(), std::string("cannot flush: ") + std::strerror(flush_error));
  }
  if (::rename(tmp.c_str(), file.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw InputError(file.string(), std::string("cannot rename into place: ") + std::strerror(err));
  }
  sync_directory(file.has_parent_path() ? file.parent_path() : fs::path("."));
}

CaptureManifest parse_manifest(std::string_view text, const std::string& source) {
  const nlohmann::json doc = json::parse(text, source);
  json::ObjectReader r(doc, source);
  CaptureManifest m;
  const auto format = r.required<std::string>("format");
  if (format != kCaptureFormat)
    r.fail("format", "expected \"" + std::string(kCaptureFormat) + "\", got \"" + format + "\"");
  m.format_version = r.required<int>("format_version");
  if (m.format_version != kCaptureFormatVersion)
    r.fail("format_version", "unsupported version " + std::to_string(m.format_version) + " (this build reads " +
                                 std::to_string(kCaptureFormatVersion) + ")");
  m.rig = r.required<std::string>("rig");
  const auto clock = clock_from_string(r.required<std::string>("clock"));
  if (!clock) r.fail("clock", "must be camera, ptp, host_monotonic or host_realtime");
  m.clock = *clock;
  m.calibration = r.required<std::string>("calibration");
  check_relative(r, "calibration", m.calibration);
  m.num_disparities = r.optional_in<int>("num_disparities", 0, 0, 4096);
  auto cams = r.objects("cameras");
  if (cams.size() != 2) r.fail("cameras", "expected 2 cameras (left, right), got " + std::to_string(cams.size()));
  for (int i = 0; i < 2; ++i) {
    auto& c = cams[static_cast<size_t>(i)];
    const std::string side = c.required<std::string>("side");
    if (side != (i == 0 ? "left" : "right"))
      c.fail("side", std::string("expected \"") + (i == 0 ? "left" : "right") + "\", got \"" + side + "\"");
    m.cameras[i].serial = c.required<std::string>("serial");
    m.cameras[i].pixel_format = c.required<std::string>("pixel_format");
    m.cameras[i].bit_depth = c.required<int>("bit_depth");
    if (m.cameras[i].bit_depth < 8 || m.cameras[i].bit_depth > 16)
      c.fail("bit_depth", "must be in [8, 16], got " + std::to_string(m.cameras[i].bit_depth));
    c.finish();
  }
  auto pairs = r.objects("pairs");
  m.pairs.reserve(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    auto& p = pairs[i];
    CapturePair cp;
    cp.index = p.required<uint64_t>("index");
    if (cp.index != i)
      p.fail("index", "expected " + std::to_string(i) + " (pairs in order from 0), got " + std::to_string(cp.index));
    cp.capture_id = p.optional<uint64_t>("capture_id", cp.index);
    cp.left = read_frame(p.object("left"));
    cp.right = read_frame(p.object("right"));
    p.finish();
    m.pairs.push_back(std::move(cp));
  }
  r.finish();
  return m;
}

std::string manifest_json(const CaptureManifest& m) {
  nlohmann::json pairs = nlohmann::json::array();
  auto frame = [](const CaptureFrame& f) {
    return nlohmann::json{{"frame_id", f.frame_id}, {"timestamp_ns", f.timestamp_ns}, {"image", f.image}};
  };
  for (const auto& p : m.pairs)
    pairs.push_back(
        {{"index", p.index}, {"capture_id", p.capture_id}, {"left", frame(p.left)}, {"right", frame(p.right)}});
  nlohmann::json cams = nlohmann::json::array();
  for (int i = 0; i < 2; ++i)
    cams.push_back({{"side", i == 0 ? "left" : "right"},
                    {"serial", m.cameras[i].serial},
                    {"pixel_format", m.cameras[i].pixel_format},
                    {"bit_depth", m.cameras[i].bit_depth}});
  nlohmann::json j = {{"format", kCaptureFormat},    {"format_version", m.format_version}, {"rig", m.rig},
                      {"clock", to_string(m.clock)}, {"calibration", m.calibration},       {"cameras", cams}};
  if (m.num_disparities > 0) j["num_disparities"] = m.num_disparities;
  j["pairs"] = pairs;
  return j.dump(1) + "\n";
}

cv::Mat read_capture_image(const fs::path& file, cv::Size expected) {
  // Checked first: cv::imread of a missing file also logs its own warning, and the
  // error is meant to be one line.
  if (std::error_code ec; !fs::exists(file, ec) && !ec) throw InputError(file.string(), "image file missing");
  cv::Mat img;
  try {
    img = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(file.string(), "cannot decode image (" + e.err + ")");
  }
  if (img.empty()) throw InputError(file.string(), fs::exists(file) ? "cannot decode image" : "image file missing");
  if (img.depth() != CV_8U && img.depth() != CV_16U)
    throw InputError(file.string(), "unsupported pixel depth (8 or 16 bit expected)");
  if (img.channels() == 3)
    cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  else if (img.channels() == 4)
    cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  else if (img.channels() != 1)
    throw InputError(file.string(), "unsupported channel count " + std::to_string(img.channels()));
  if (expected.area() > 0 && img.size() != expected)
    throw InputError(file.string(), "image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                                        " but the calibration says " + std::to_string(expected.width) + "x" +
                                        std::to_string(expected.height));
  return img;
}

FramePair read_pair(const Capture& cap, size_t index) {
  if (index >= cap.manifest.pairs.size())
    throw InputError(cap.dir.string(),
                     "has " + std::to_string(cap.manifest.pairs.size()) + " pairs, no pair " + std::to_string(index));
  const CapturePair& p = cap.manifest.pairs[index];
  FramePair pair;
  pair.capture_id = p.capture_id;
  for (const Side side : {Side::Left, Side::Right}) {
    const CaptureFrame& cf = side == Side::Left ? p.left : p.right;
    Frame& f = side == Side::Left ? pair.left : pair.right;
    f.image = read_capture_image(cap.image_path(cf.image), cap.calibration.image_size);
    f.bit_depth = cap.manifest.cameras[static_cast<int>(side)].bit_depth;
    f.frame_id = cf.frame_id;
    f.timestamp_ns = cf.timestamp_ns;
    f.clock = cap.manifest.clock;
    f.side = side;
  }
  pair.timestamp_ns = p.left.timestamp_ns;
  pair.clock = cap.manifest.clock;
  return pair;
}

Capture open_capture(const fs::path& dir) {
  Capture c;
  c.dir = dir;
  if (!fs::is_directory(dir))
    throw InputError(dir.string(), fs::exists(dir) ? "not a directory" : "capture directory does not exist");
  const fs::path manifest = dir / kManifestName;
  if (fs::exists(manifest)) {
    std::ifstream in(manifest, std::ios::binary);
    if (!in) throw InputError(manifest.string(), "cannot open");
    std::ostringstream ss;
    ss << in.rdbuf();
    c.manifest = parse_manifest(ss.str(), manifest.string());
    const fs::path calib = dir / c.manifest.calibration;
    if (!fs::exists(calib))
      throw InputError(manifest.string() + ": /calibration", "file " + calib.string() + " does not exist");
    c.calibration = load_calibration(calib);
    if (c.manifest.num_disparities > 0) c.calibration.disparity_hint = c.manifest.num_disparities;
  } else if (fs::exists(dir / "im0.png") && fs::exists(dir / "calib.txt")) {
    c.middlebury = true;
    c.calibration = load_middlebury_calibration(dir / "calib.txt");
    c.manifest.rig = dir.filename().string().empty() ? "middlebury" : dir.filename().string();
    c.manifest.calibration = "calib.txt";
    c.manifest.cameras[0] = {"im0", "RGB8", 8};
    c.manifest.cameras[1] = {"im1", "RGB8", 8};
    c.manifest.pairs.push_back({0, 0, {0, 0, "im0.png"}, {0, 0, "im1.png"}});
  } else {
    throw InputError(dir.string(),
                     "not a capture: no manifest.json (nor a Middlebury scene: im0.png, im1.png, calib.txt)");
  }
  for (size_t i = 0; i < c.manifest.pairs.size(); ++i)
    for (const auto* f : {&c.manifest.pairs[i].left, &c.manifest.pairs[i].right})
      if (!fs::exists(dir / f->image))
        throw InputError(dir.string() + "/" + std::string(kManifestName) + ": /pairs/" + std::to_string(i) + "/" +
                             (f == &c.manifest.pairs[i].left ? "left" : "right") + "/image",
                         "file " + (dir / f->image).string() + " does not exist");
  if (!c.manifest.pairs.empty()) {
    read_capture_image(dir / c.manifest.pairs[0].left.image, c.calibration.image_size);
    read_capture_image(dir / c.manifest.pairs[0].right.image, c.calibration.image_size);
  }
  return c;
}

CaptureWriter::CaptureWriter(fs::path dir, CaptureManifest header, const StereoCalibration& calib)
    : dir_(std::move(dir)), manifest_(std::move(header)) {
  std::error_code ec;
  if (fs::exists(dir_) && !fs::is_empty(dir_))
    throw InputError(dir_.string(), "output directory exists and is not empty");
  fs::create_directories(dir_ / "left", ec);
  if (!ec) fs::create_directories(dir_ / "right", ec);
  if (ec) throw InputError(dir_.string(), "cannot create capture directory: " + ec.message());
  // The new directories must survive a crash before any file in them is listed.
  sync_directory(dir_);
  if (dir_.has_parent_path()) sync_directory(dir_.parent_path());
  manifest_.pairs.clear();
  manifest_.calibration = "calibration.yml";
  std::string yaml;
  try {
    yaml = opencv_calibration_yaml(calib);
  } catch (const cv::Exception& e) {
    throw InputError((dir_ / manifest_.calibration).string(), "cannot write calibration: " + e.err);
  }
  write_file_atomic(dir_ / manifest_.calibration, yaml.data(), yaml.size());
  write_manifest();
}

void CaptureWriter::set_frame_format(Clock clock, int left_bit_depth, int right_bit_depth) {
  if (!manifest_.pairs.empty()) throw std::logic_error("CaptureWriter::set_frame_format after the first pair");
  manifest_.clock = clock;
  manifest_.cameras[0].bit_depth = left_bit_depth;
  manifest_.cameras[1].bit_depth = right_bit_depth;
  write_manifest();
}

void CaptureWriter::write_manifest() {
  const std::string text = manifest_json(manifest_);
  write_file_atomic(dir_ / kManifestName, text.data(), text.size());
}

void CaptureWriter::append(const FramePair& pair) {
  CapturePair p;
  p.index = manifest_.pairs.size();
  p.capture_id = pair.capture_id;
  char name[32];
  std::snprintf(name, sizeof name, "%06llu.png", static_cast<unsigned long long>(p.index));
  uint64_t bytes = 0;
  for (const Frame* f : {&pair.left, &pair.right}) {
    CaptureFrame& cf = f == &pair.left ? p.left : p.right;
    cf.frame_id = f->frame_id;
    cf.timestamp_ns = f->timestamp_ns;
    cf.image = std::string(f == &pair.left ? "left/" : "right/") + name;
    std::vector<uint8_t> png;
    try {
      // Fast compression: recording runs at camera rate; the files stay lossless.
      if (!cv::imencode(".png", f->image, png, {cv::IMWRITE_PNG_COMPRESSION, 1}))
        throw InputError(cf.image, "cannot encode PNG");
    } catch (const cv::Exception& e) {
      throw InputError(cf.image, "cannot encode PNG: " + e.err);
    }
    try {
      write_file_atomic(dir_ / cf.image, png.data(), png.size());
    } catch (...) {
      // The left image of a pair whose right image failed is listed nowhere: remove it.
      if (f == &pair.right) ::unlink((dir_ / p.left.image).c_str());
      throw;
    }
    bytes += png.size();
  }
  manifest_.pairs.push_back(p);
  try {
    write_manifest();
  } catch (...) {
    // The manifest on disk still lists only the pairs before this one; its images,
    // listed nowhere, go (the capture stays as it was before the call).
    manifest_.pairs.pop_back();
    ::unlink((dir_ / p.left.image).c_str());
    ::unlink((dir_ / p.right.image).c_str());
    throw;
  }
  image_bytes_ += bytes;
}

}  // namespace stipple::drivers
