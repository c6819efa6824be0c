#pragma once
// Test helpers: data locations, Middlebury ground truth, temporary directories,
// child processes.
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace stipple::test {

// Whether this build runs under AddressSanitizer (clang's and GCC's spellings): memory
// figures such as RSS mean little there.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

// Same size, type and every pixel.
bool same(const cv::Mat& a, const cv::Mat& b);

std::filesystem::path data_dir();  // tests/data
std::filesystem::path middlebury_dir(const std::string& scene);
std::vector<std::string> middlebury_scenes();  // every scene under tests/data/middlebury
std::filesystem::path bundled_capture();       // tests/data/captures/adirondack

// PFM (Middlebury ground truth) through drivers::read_pfm: CV_32FC1, top row first;
// inf stays inf. Throws unless the file is grayscale ("Pf").
cv::Mat read_pfm(const std::filesystem::path& file);

// A fresh directory, removed with the object.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

void write_text(const std::filesystem::path& file, const std::string& text);
std::string read_text(const std::filesystem::path& file);

// A child process with stdout and stderr sent to files.
class Process {
 public:
  Process(const std::string& program, const std::vector<std::string>& args, const std::filesystem::path& log_dir,
          const std::vector<std::string>& env = {});
  ~Process();  // SIGKILL if still running
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  void signal(int sig) const;
  // Exit code (128 + signal if killed), or -1 on timeout.
  int wait(std::chrono::milliseconds timeout);
  bool running();
  std::string out() const;
  std::string err() const;

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  bool reaped_ = false;
  std::filesystem::path out_, err_;
};

// Runs to completion; returns the exit code, fills out/err.
int run(const std::string& program, const std::vector<std::string>& args, std::string* out = nullptr,
        std::string* err = nullptr, std::chrono::milliseconds timeout = std::chrono::seconds(120));

}  // namespace stipple::test
