#pragma once
// OpenCV's parallel loops (SGBM's stripes), chosen per thread. OpenCV has one thread
// pool for the whole process. While the streaming runner's workers already keep every
// core busy, the pool's thread only competes with them for the cores (four busy
// threads on two); while one capture is in flight alone, the pool halves its match.
// With this backend installed, a thread inside a SerialOpenCv scope runs OpenCV's
// loops by itself; every other thread uses the pool as before (TBB, as OpenCV's own
// backend in Debian's build). The output is the same either way.
namespace stipple::pipeline {

// Installs the backend for the process (OpenCV's backend is process-wide); once.
void install_per_thread_opencv_backend();

// OpenCV's loops on the calling thread alone while it lives (when `serial`).
class SerialOpenCv {
 public:
  explicit SerialOpenCv(bool serial = true);
  ~SerialOpenCv();
  SerialOpenCv(const SerialOpenCv&) = delete;
  SerialOpenCv& operator=(const SerialOpenCv&) = delete;

 private:
  bool previous_;
};

}  // namespace stipple::pipeline
