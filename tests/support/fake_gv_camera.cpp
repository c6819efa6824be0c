// fake_gv_camera: a GigE Vision camera simulator serving real GVCP/GVSP on one
// address, for the Aravis driver's tests.
//
//   fake_gv_camera --interface 127.0.0.1 --serial LEFT01 [--image PNG]
//                  [--lost-packet-ratio R] [--width W --height H]
//
// Aravis' in-process ArvGvFakeCamera does the protocol; this program sets its
// default region to the image's size (Width/Height registers: the fake's genicam
// takes them straight from there, without rounding) and fills every frame with the
// image's gray pixels (Mono8; Mono16 as gray << 8; the Bayer8 formats carry the gray
// values as the mosaic). A region smaller than the image shows its top-left part at
// the region's offset; outside the image is 0. Prints "ready" once it serves and runs
// until SIGTERM or SIGINT. --lost-packet-ratio drops that fraction of GVSP packets
// (ArvGvFakeCamera's "gvsp-lost-ratio"); this fake does not answer resend requests.
#include <arv.h>
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace {

struct Image {
  cv::Mat gray;  // CV_8UC1; empty: Aravis' own test pattern is kept
};

// Runs on the fake camera's thread, under its fill-pattern lock. Inside it
// arv_buffer_get_data reports size 0: the buffer holds the camera's payload, which we
// compute from the region and the pixel format.
void fill(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat format) {
  const Image& image = *static_cast<const Image*>(data);
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  const int x0 = arv_buffer_get_image_x(buffer), y0 = arv_buffer_get_image_y(buffer);
  auto* out = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  const bool wide = format == ARV_PIXEL_FORMAT_MONO_16;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int sx = x + x0, sy = y + y0;
      const unsigned char v = sx < image.gray.cols && sy < image.gray.rows ? image.gray.at<unsigned char>(sy, sx) : 0;
      if (wide) {
        const uint16_t v16 = static_cast<uint16_t>(v << 8);
        std::memcpy(out + 2 * (static_cast<size_t>(y) * w + x), &v16, 2);  // little endian, as GVSP Mono16
      } else {
        out[static_cast<size_t>(y) * w + x] = v;
      }
    }
}

[[noreturn]] void usage(const char* why) {
  std::cerr << "fake_gv_camera: " << why
            << "\nusage: fake_gv_camera --interface ADDR --serial SERIAL [--image PNG] [--lost-packet-ratio R] "
               "[--width W --height H]\n";
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  std::string interface = "127.0.0.1", serial = "GV01", image_file;
  double lost_ratio = 0;
  int width = 0, height = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value of " + a).c_str());
      return argv[++i];
    };
    if (a == "--interface")
      interface = value();
    else if (a == "--serial")
      serial = value();
    else if (a == "--image")
      image_file = value();
    else if (a == "--lost-packet-ratio")
      lost_ratio = std::atof(value().c_str());
    else if (a == "--width")
      width = std::atoi(value().c_str());
    else if (a == "--height")
      height = std::atoi(value().c_str());
    else
      usage(("unknown option " + a).c_str());
  }
  if (lost_ratio < 0 || lost_ratio > 1) usage("--lost-packet-ratio must be in [0, 1]");

  Image image;
  if (!image_file.empty()) {
    // Converted as the replay driver converts a colour PNG (drivers/capture.cpp), so
    // that a live rig on these simulators and a replay of the scene see the same pixels.
    const cv::Mat colour = cv::imread(image_file, cv::IMREAD_COLOR);
    if (colour.empty()) usage(("cannot read image " + image_file).c_str());
    cv::cvtColor(colour, image.gray, cv::COLOR_BGR2GRAY);
    if (!width) width = image.gray.cols;
    if (!height) height = image.gray.rows;
  }

  // Block the signals before Aravis starts its thread, then wait for them here.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);

  ArvGvFakeCamera* gv = arv_gv_fake_camera_new(interface.c_str(), serial.c_str());
  if (!gv || !arv_gv_fake_camera_is_running(gv)) {
    std::cerr << "fake_gv_camera: cannot serve on " << interface << " (address missing, or port 3956 taken?)\n";
    return 1;
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv);
  if (width > 0) arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, static_cast<guint32>(width));
  if (height > 0) arv_fake_camera_write_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, static_cast<guint32>(height));
  if (!image.gray.empty()) arv_fake_camera_set_fill_pattern(fake, fill, &image);
  if (lost_ratio > 0) g_object_set(gv, "gvsp-lost-ratio", lost_ratio, nullptr);

  guint32 w = 0, h = 0;
  arv_fake_camera_read_register(fake, ARV_FAKE_CAMERA_REGISTER_WIDTH, &w);
  arv_fake_camera_read_register(fake, ARV_FAKE_CAMERA_REGISTER_HEIGHT, &h);
  std::cout << "ready " << serial << " on " << interface << " " << w << "x" << h << std::endl;

  int sig = 0;
  sigwait(&set, &sig);
  g_object_unref(gv);
  return 0;
}
