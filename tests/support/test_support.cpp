#include "tests/support/test_support.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <opencv2/core.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <thread>

#include "drivers/pfm.hpp"

namespace stipple::test {

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}
namespace fs = std::filesystem;

fs::path data_dir() {
  return STIPPLE_TEST_DATA_DIR;
}
fs::path middlebury_dir(const std::string& scene) {
  return data_dir() / "middlebury" / scene;
}
fs::path bundled_capture() {
  return data_dir() / "captures" / "adirondack";
}

std::vector<std::string> middlebury_scenes() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(data_dir() / "middlebury"))
    if (e.is_directory()) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

cv::Mat read_pfm(const fs::path& file) {
  cv::Mat m = drivers::read_pfm(file);
  if (m.type() != CV_32FC1) throw std::runtime_error(file.string() + ": expected a grayscale PFM (Pf)");
  return m;
}

TempDir::TempDir() {
  std::random_device rd;
  path_ = fs::temp_directory_path() / ("stipple-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
  fs::create_directories(path_);
}
TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}
std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Process::Process(const std::string& program, const std::vector<std::string>& args, const fs::path& log_dir,
                 const std::vector<std::string>& env) {
  static int counter = 0;
  const std::string stem = fs::path(program).filename().string() + "-" + std::to_string(counter++);
  out_ = log_dir / (stem + ".out");
  err_ = log_dir / (stem + ".err");
  // Everything the child needs is built before the fork: a child of a process with
  // threads (ZeroMQ's, the sanitizers') may only make async-signal-safe calls. An
  // allocation there can wait forever on a lock another thread held at the fork: under
  // ASan a daemon hung this way, before its exec, about one start in three.
  std::vector<char*> argv{const_cast<char*>(program.c_str())};
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<char*> envp;
  for (char** e = environ; *e; ++e) {
    const std::string_view var(*e);
    const bool replaced = std::any_of(env.begin(), env.end(), [&](const std::string& kv) {
      const size_t eq = kv.find('=');
      return var.substr(0, var.find('=')) == std::string_view(kv).substr(0, eq);
    });
    if (!replaced) envp.push_back(*e);
  }
  for (const auto& kv : env) envp.push_back(const_cast<char*>(kv.c_str()));
  envp.push_back(nullptr);
  sigset_t none;
  sigemptyset(&none);
  pid_ = ::fork();
  if (pid_ < 0) throw std::runtime_error("fork failed");
  if (pid_ == 0) {
    const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(o, 1);
    ::dup2(e, 2);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execvpe(program.c_str(), argv.data(), envp.data());
    ::_exit(127);
  }
}

Process::~Process() {
  if (!reaped_ && pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
  }
}

void Process::signal(int sig) const {
  ::kill(pid_, sig);
}

bool Process::running() {
  if (reaped_) return false;
  const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
  if (r == pid_) reaped_ = true;
  return !reaped_;
}

int Process::wait(std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (running()) {
    if (std::chrono::steady_clock::now() > end) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (WIFEXITED(status_)) return WEXITSTATUS(status_);
  if (WIFSIGNALED(status_)) return 128 + WTERMSIG(status_);
  return -1;
}

std::string Process::out() const {
  return read_text(out_);
}
std::string Process::err() const {
  return read_text(err_);
}

int run(const std::string& program, const std::vector<std::string>& args, std::string* out, std::string* err,
        std::chrono::milliseconds timeout) {
  TempDir logs;
  Process p(program, args, logs.path());
  const int code = p.wait(timeout);
  if (out) *out = p.out();
  if (err) *err = p.err();
  return code;
}

}  // namespace stipple::test
