#include "pipeline/opencv_threads.hpp"

#include <memory>
#include <mutex>
#include <opencv2/core/parallel/backend/parallel_for.tbb.hpp>

namespace stipple::pipeline {
namespace {

thread_local bool t_serial = false;

class PerThreadBackend final : public cv::parallel::tbb::ParallelForBackend {
 public:
  void parallel_for(int tasks, FN_parallel_for_body_cb_t body, void* data) override {
    if (t_serial)
      body(0, tasks, data);
    else
      cv::parallel::tbb::ParallelForBackend::parallel_for(tasks, body, data);
  }
  const char* getName() const override { return "stipple-per-thread-tbb"; }
};

}  // namespace

void install_per_thread_opencv_backend() {
  static std::once_flag once;
  std::call_once(once, [] { cv::parallel::setParallelForBackend(std::make_shared<PerThreadBackend>()); });
}

SerialOpenCv::SerialOpenCv(bool serial) : previous_(t_serial) {
  t_serial = t_serial || serial;
}

SerialOpenCv::~SerialOpenCv() {
  t_serial = previous_;
}

}  // namespace stipple::pipeline
