#include "drivers/calibration.hpp"

#include <cstring>
#include <fstream>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <optional>
#include <sstream>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"

namespace stipple::drivers {
namespace {

// FNV-1a over the matrices' values: the calibration id on the wire.
void hash_mat(uint64_t& h, const cv::Mat& m) {
  cv::Mat c;
  if (m.empty()) return;
  m.convertTo(c, CV_64F);
  c = c.reshape(1, 1).clone();
  const auto* p = c.ptr<uint8_t>();
  for (size_t i = 0; i < c.total() * c.elemSize(); ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
}

void set_id(StereoCalibration& c) {
  uint64_t h = 1469598103934665603ull;
  for (const cv::Mat* m : {&c.M1, &c.D1, &c.M2, &c.D2, &c.R, &c.T, &c.R1, &c.R2, &c.P1, &c.P2, &c.Q}) hash_mat(h, *m);
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  c.id = buf;
}

cv::Mat read_mat(const cv::FileStorage& fs, const std::string& source, const char* name, int rows, int cols,
                 bool required) {
  const cv::FileNode n = fs[name];
  if (n.empty() || n.isNone()) {
    if (required) throw InputError(source + ": " + name, "missing");
    return {};
  }
  // Every matrix here is small (at most 4x4, or 14 coefficients), but OpenCV allocates
  // rows x cols before it finds the data too short: a few bytes of YAML could ask for
  // gigabytes (found by fuzz_opencv_calibration). The declared size is checked first.
  if (n.isMap()) {
    if (!n["sizes"].empty()) throw InputError(source + ": " + name, "must be a 2-D matrix (rows, cols)");
    for (const char* dim : {"rows", "cols"})
      if (const cv::FileNode d = n[dim]; !d.empty()) {
        // Not an integer ("cols: \xff 5") would be read as a huge one.
        if (!d.isInt()) throw InputError(source + ": " + name, std::string(dim) + " must be an integer");
        if (static_cast<int>(d) < 0 || static_cast<int>(d) > 64)
          throw InputError(source + ": " + name,
                           std::string(dim) + " must be in [0, 64], got " + std::to_string(static_cast<int>(d)));
      }
  }
  cv::Mat m;
  try {
    n >> m;
  } catch (const cv::Exception& e) {
    throw InputError(source + ": " + name, "not a matrix (" + e.err + ")");
  }
  if (m.empty()) throw InputError(source + ": " + name, "empty or not a matrix");
  if (m.channels() != 1)
    throw InputError(source + ": " + name, "must have one channel, has " + std::to_string(m.channels()));
  m.convertTo(m, CV_64F);
  const bool ok = (rows < 0 || m.rows == rows) && (cols < 0 || m.cols == cols);
  if (!ok)
    throw InputError(source + ": " + name, "expected " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " +
                                               std::to_string(m.rows) + "x" + std::to_string(m.cols));
  if (!cv::checkRange(m)) throw InputError(source + ": " + name, "contains NaN or infinity");
  return m;
}

cv::Mat read_distortion(const cv::FileStorage& fs, const std::string& source, const char* name) {
  cv::Mat d = read_mat(fs, source, name, -1, -1, true);
  if (d.rows != 1 && d.cols != 1) throw InputError(source + ": " + name, "must be a vector");
  d = d.reshape(1, 1);
  const int n = d.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    throw InputError(source + ": " + name, "must have 4, 5, 8, 12 or 14 coefficients, has " + std::to_string(n));
  return d;
}

void check_intrinsics(const cv::Mat& M, const std::string& where) {
  const double fx = M.at<double>(0, 0), fy = M.at<double>(1, 1);
  if (!(fx > 0) || !(fy > 0))
    throw InputError(where,
                     "focal lengths must be positive, got fx=" + std::to_string(fx) + " fy=" + std::to_string(fy));
  if (M.at<double>(2, 2) != 1.0) throw InputError(where, "M(2,2) must be 1, got " + std::to_string(M.at<double>(2, 2)));
}

cv::Size read_size(const cv::FileStorage& fs, const std::string& source) {
  int w = 0, h = 0;
  if (!fs["image_width"].empty() && !fs["image_height"].empty()) {
    if (!fs["image_width"].isInt() || !fs["image_height"].isInt())
      throw InputError(source + ": image_width/image_height", "must be integers");
    w = static_cast<int>(fs["image_width"]);
    h = static_cast<int>(fs["image_height"]);
  } else if (!fs["image_size"].empty()) {
    const cv::FileNode n = fs["image_size"];
    if (!n.isSeq() || n.size() != 2 || !n[0].isInt() || !n[1].isInt())
      throw InputError(source + ": image_size", "must be [width, height]");
    w = static_cast<int>(n[0]);
    h = static_cast<int>(n[1]);
  } else {
    throw InputError(source + ": image_width/image_height", "missing (or image_size: [width, height])");
  }
  if (w <= 0 || h <= 0 || w > 65536 || h > 65536)
    throw InputError(source + ": image size", "must be positive, got " + std::to_string(w) + "x" + std::to_string(h));
  return {w, h};
}

StereoCalibration from_filestorage(cv::FileStorage& fs, const std::string& source) {
  StereoCalibration c;
  c.source = source;
  c.image_size = read_size(fs, source);
  c.M1 = read_mat(fs, source, "M1", 3, 3, true);
  c.D1 = read_distortion(fs, source, "D1");
  c.M2 = read_mat(fs, source, "M2", 3, 3, true);
  c.D2 = read_distortion(fs, source, "D2");
  c.R = read_mat(fs, source, "R", 3, 3, true);
  c.T = read_mat(fs, source, "T", -1, -1, true).reshape(1, 3);
  if (c.T.total() != 3) throw InputError(source + ": T", "must have 3 elements");
  check_intrinsics(c.M1, source + ": M1");
  check_intrinsics(c.M2, source + ": M2");
  if (std::abs(cv::determinant(c.R) - 1.0) > 1e-3)
    throw InputError(source + ": R", "not a rotation (determinant " + std::to_string(cv::determinant(c.R)) + ")");
  if (cv::norm(c.T) <= 0) throw InputError(source + ": T", "baseline is zero");
  if (cv::norm(c.T) > 100)
    throw InputError(source + ": T",
                     "baseline " + std::to_string(cv::norm(c.T)) + " m is implausible: T must be in metres");

  // Ours: images already rectified (a recorded Middlebury rig), no remap.
  if (const cv::FileNode n = fs["prerectified"]; !n.empty()) {
    if (!n.isInt() || (static_cast<int>(n) != 0 && static_cast<int>(n) != 1))
      throw InputError(source + ": prerectified", "must be 0 or 1");
    c.prerectified = static_cast<int>(n) == 1;
  }
  c.R1 = read_mat(fs, source, "R1", 3, 3, false);
  c.R2 = read_mat(fs, source, "R2", 3, 3, false);
  c.P1 = read_mat(fs, source, "P1", 3, 4, false);
  c.P2 = read_mat(fs, source, "P2", 3, 4, false);
  c.Q = read_mat(fs, source, "Q", 4, 4, false);
  const int given = !c.R1.empty() + !c.R2.empty() + !c.P1.empty() + !c.P2.empty() + !c.Q.empty();
  if (given != 0 && given != 5)
    throw InputError(source + ": R1 R2 P1 P2 Q", "give all five rectification matrices or none");
  if (given == 0) {
    compute_rectification(c);
  } else {
    if (!(c.P1.at<double>(0, 0) > 0)) throw InputError(source + ": P1", "focal length must be positive");
    if (c.Q.at<double>(3, 2) == 0) throw InputError(source + ": Q", "Q(3,2) = -1/Tx must not be 0");
    set_id(c);
  }
  return c;
}

}  // namespace

void compute_rectification(StereoCalibration& c) {
  try {
    cv::stereoRectify(c.M1, c.D1, c.M2, c.D2, c.image_size, c.R, c.T, c.R1, c.R2, c.P1, c.P2, c.Q,
                      cv::CALIB_ZERO_DISPARITY, 0, c.image_size);
  } catch (const cv::Exception& e) {
    throw InputError(c.source, "stereoRectify failed: " + e.err);
  }
  if (!cv::checkRange(c.Q) || c.Q.at<double>(3, 2) == 0)
    throw InputError(c.source, "degenerate rectification (check R and T)");
  set_id(c);
}

namespace {

// The 1-based line of a top-level YAML key whose value is an inline scalar and whose
// next content line is indented, or of indented content before the first key, if any. Values that open a block on the
// next lines (none, a !!tag, |, >) and flow collections ([ {) may be followed by indented lines.
std::optional<size_t> scalar_followed_by_indent(std::string_view text) {
  if (text.find_first_not_of(" \t\r\n") != std::string_view::npos &&
      text.substr(text.find_first_not_of(" \t\r\n")).starts_with("<"))
    return std::nullopt;          // XML
  std::optional<size_t> pending;  // line of a top-level key with an inline scalar
  bool seen_key = false;
  size_t number = 0;
  for (size_t pos = 0; pos <= text.size();) {
    const size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++number;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string_view::npos || line[first] == '#' || line[first] == '%' || line.starts_with("---") ||
        line.starts_with("..."))
      continue;
    if (first > 0) {
      if (pending) return pending;
      if (!seen_key) return number;  // indented content before any key
      continue;
    }
    seen_key = true;
    pending.reset();
    const size_t colon = line.find(": ");
    if (colon == std::string_view::npos) continue;
    const size_t v = line.find_first_not_of(" \t\r", colon + 1);
    if (v == std::string_view::npos) continue;
    const char c = line[v];
    if (c == '!' || c == '|' || c == '>' || c == '[' || c == '{' || c == '#') continue;
    pending = number;
  }
  return std::nullopt;
}

}  // namespace

StereoCalibration parse_opencv_calibration(std::string_view text, const std::string& source) {
  // OpenCV 4.6's parsers read the text as a C string in places: a NUL byte makes its
  // XML parser read through a null pointer (found by fuzz_opencv_calibration). A
  // calibration is text, so NUL is refused here.
  if (text.find('\0') != std::string_view::npos)
    throw InputError(source, "not an OpenCV FileStorage document (contains a NUL byte)");
  // Its XML parser also reads through a null pointer on a truncated header ("<?xml ve="):
  // XML must have a complete header and an <opencv_storage> element.
  if (const size_t start = text.find_first_not_of(" \t\r\n");
      start != std::string_view::npos && text.substr(start).starts_with("<?xml")) {
    const size_t head_end = text.find("?>", start);
    if (head_end == std::string_view::npos || text.find("<opencv_storage>", head_end) == std::string_view::npos ||
        text.find("</opencv_storage>", head_end) == std::string_view::npos)
      throw InputError(source, "not an OpenCV FileStorage document (XML without a header and <opencv_storage>)");
  }
  // Its YAML parser can loop without end on a top-level key with a scalar value
  // followed by indented lines ("D2: -3" then "   dt: d"; found by fuzz_opencv_calibration
  // as a 726-byte input that hangs cv::FileStorage::open). That is not valid YAML, so
  // it is refused before OpenCV sees it.
  if (const auto line = scalar_followed_by_indent(text))
    throw InputError(source, "line " + std::to_string(*line) +
                                 ": indented lines after a key with a value on its line, or before any key (not "
                                 "valid YAML)");
  cv::FileStorage fs;
  try {
    fs.open(std::string(text), cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    throw InputError(source, "not an OpenCV FileStorage document (" + e.err + ")");
  } catch (const std::exception& e) {
    // OpenCV's parsers also let std::length_error and the like through on malformed
    // text (found by fuzz_opencv_calibration).
    throw InputError(source, std::string("not an OpenCV FileStorage document (") + e.what() + ")");
  }
  if (!fs.isOpened()) throw InputError(source, "not an OpenCV FileStorage document");
  try {
    return from_filestorage(fs, source);
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw InputError(source, "malformed calibration (" + e.err + ")");
  } catch (const std::exception& e) {
    throw InputError(source, std::string("malformed calibration (") + e.what() + ")");
  }
}

StereoCalibration load_opencv_calibration(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open calibration file");
  std::ostringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.empty()) throw InputError(file.string(), "calibration file is empty");
  // FileStorage chooses the parser from the text's first bytes in MEMORY mode.
  return parse_opencv_calibration(text, file.string());
}

StereoCalibration parse_middlebury_calibration(std::string_view text, const std::string& source) {
  std::map<std::string, std::string> kv;
  std::istringstream in{std::string(text)};
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos)
      throw InputError(source + ":" + std::to_string(lineno), "expected key=value, got '" + line + "'");
    kv[line.substr(0, eq)] = line.substr(eq + 1);
  }
  auto number = [&](const char* key) {
    auto it = kv.find(key);
    if (it == kv.end()) throw InputError(source + ": " + key, "missing");
    try {
      size_t used = 0;
      const double v = std::stod(it->second, &used);
      if (it->second.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument("trailing");
      if (!std::isfinite(v)) throw std::invalid_argument("not finite");
      return v;
    } catch (const std::exception&) {
      throw InputError(source + ": " + key, "expected a number, got '" + it->second + "'");
    }
  };
  auto matrix = [&](const char* key) {
    auto it = kv.find(key);
    if (it == kv.end()) throw InputError(source + ": " + key, "missing");
    std::string s = it->second;
    const auto open = s.find('['), close = s.rfind(']');
    if (open == std::string::npos || close == std::string::npos || close < open)
      throw InputError(source + ": " + key, "expected [a b c; d e f; g h i], got '" + s + "'");
    s = s.substr(open + 1, close - open - 1);
    for (char& ch : s)
      if (ch == ';') ch = ' ';
    std::istringstream ms(s);
    cv::Mat m(3, 3, CV_64F);
    for (int i = 0; i < 9; ++i)
      if (!(ms >> m.at<double>(i / 3, i % 3)))
        throw InputError(source + ": " + key, "expected 9 numbers, got '" + it->second + "'");
    std::string rest;
    if (ms >> rest) throw InputError(source + ": " + key, "expected 9 numbers, got '" + it->second + "'");
    check_intrinsics(m, source + ": " + key);
    return m;
  };

  StereoCalibration c;
  c.source = source;
  c.prerectified = true;
  c.M1 = matrix("cam0");
  c.M2 = matrix("cam1");
  const double doffs = number("doffs");
  const double baseline_mm = number("baseline");
  const double w = number("width"), h = number("height");
  if (!(baseline_mm > 0)) throw InputError(source + ": baseline", "must be positive, got " + kv["baseline"]);
  if (!(w > 0 && h > 0 && w <= 65536 && h <= 65536 && w == std::floor(w) && h == std::floor(h)))
    throw InputError(source + ": width/height", "must be positive integers, got " + kv["width"] + "x" + kv["height"]);
  if (kv.contains("ndisp")) {
    const double nd = number("ndisp");
    if (!(nd > 0 && nd <= 4096)) throw InputError(source + ": ndisp", "must be in (0, 4096], got " + kv["ndisp"]);
    c.disparity_hint = static_cast<int>(std::ceil(nd));
  }
  c.image_size = cv::Size(static_cast<int>(w), static_cast<int>(h));
  const double f = c.M1.at<double>(0, 0), cx0 = c.M1.at<double>(0, 2), cy = c.M1.at<double>(1, 2);
  const double cx1 = c.M2.at<double>(0, 2);
  if (std::abs((cx1 - cx0) - doffs) > 0.01)
    throw InputError(source + ": doffs",
                     "must equal cam1 cx - cam0 cx (" + std::to_string(cx1 - cx0) + "), got " + kv["doffs"]);
  const double B = baseline_mm / 1000.0;  // metres
  c.D1 = cv::Mat::zeros(1, 5, CV_64F);
  c.D2 = cv::Mat::zeros(1, 5, CV_64F);
  c.R = cv::Mat::eye(3, 3, CV_64F);
  c.T = (cv::Mat_<double>(3, 1) << -B, 0, 0);
  c.R1 = cv::Mat::eye(3, 3, CV_64F);
  c.R2 = cv::Mat::eye(3, 3, CV_64F);
  c.P1 = cv::Mat::zeros(3, 4, CV_64F);
  c.M1.copyTo(c.P1(cv::Rect(0, 0, 3, 3)));
  c.P2 = cv::Mat::zeros(3, 4, CV_64F);
  c.M2.copyTo(c.P2(cv::Rect(0, 0, 3, 3)));
  c.P2.at<double>(0, 3) = -f * B;
  // Z = f B / (d + doffs): W = (d + doffs) / B.
  c.Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -cx0, 0, 1, 0, -cy, 0, 0, 0, f, 0, 0, 1.0 / B, doffs / B);
  set_id(c);
  return c;
}

StereoCalibration load_middlebury_calibration(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open calibration file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_middlebury_calibration(ss.str(), file.string());
}

StereoCalibration load_calibration(const std::filesystem::path& file) {
  if (file.filename() == "calib.txt") return load_middlebury_calibration(file);
  return load_opencv_calibration(file);
}

std::string opencv_calibration_yaml(const StereoCalibration& c, double rms) {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height;
  fs << "M1" << c.M1 << "D1" << c.D1 << "M2" << c.M2 << "D2" << c.D2 << "R" << c.R << "T" << c.T;
  fs << "R1" << c.R1 << "R2" << c.R2 << "P1" << c.P1 << "P2" << c.P2 << "Q" << c.Q;
  if (c.prerectified) fs << "prerectified" << 1;
  if (rms >= 0) fs << "rms" << rms;
  return fs.releaseAndGetString();
}

void write_opencv_calibration(const std::filesystem::path& file, const StereoCalibration& c, double rms) {
  std::string text;
  try {
    text = opencv_calibration_yaml(c, rms);
  } catch (const cv::Exception& e) {
    throw InputError(file.string(), "cannot write calibration: " + e.err);
  }
  write_file_atomic(file, text);
}

}  // namespace stipple::drivers
