// stipple record --config FILE -o DIR [--count N]: records the synchronized pairs of a
// stippled config's rig as a capture directory (drivers/replay/CAPTURE_FORMAT.md).
//
// The rig's pair sink only queues (it runs on a camera thread); this thread encodes
// and writes. When writing falls behind by more than the queue, the newest pairs are
// dropped and counted rather than delaying the cameras. Every pair keeps the rig's
// capture id, and the capture keeps the rig's calibration, so a replay of the
// recording seeds the sampler as the live rig did and reproduces each cloud.
#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <iostream>
#include <mutex>
#include <optional>

#include "common/types/error.hpp"
#include "config/config.hpp"
#include "drivers/capture.hpp"
#include "drivers/rig.hpp"
#include "tools/commands.hpp"

namespace stipple::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct RecordOptions {
  std::string config;
  std::string out;
  uint64_t count = 0;     // 0: until a signal (or the end of a replay)
  double duration_s = 0;  // 0: no limit
  size_t queue = 32;      // pairs waiting to be written
};

// Pairs from the camera threads to the writer; full: the newest pair is dropped.
class PairQueue {
 public:
  explicit PairQueue(size_t capacity) : capacity_(capacity) {}
  void push(FramePair&& p) {
    std::lock_guard lock(mutex_);
    if (pairs_.size() >= capacity_) {
      ++dropped_;
      return;
    }
    pairs_.push_back(std::move(p));
    cv_.notify_one();
  }
  std::optional<FramePair> pop(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, timeout, [&] { return !pairs_.empty(); })) return std::nullopt;
    FramePair p = std::move(pairs_.front());
    pairs_.pop_front();
    return p;
  }
  uint64_t dropped() const {
    std::lock_guard lock(mutex_);
    return dropped_;
  }

 private:
  size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<FramePair> pairs_;
  uint64_t dropped_ = 0;
};

// What the manifest says about the cameras, from the config (frames tell the clock
// and bit depth later, see CaptureWriter::set_frame_format).
drivers::CaptureManifest manifest_header(const config::Config& cfg, const drivers::Rig& rig) {
  drivers::CaptureManifest m;
  m.rig = cfg.rig.empty() ? rig.name() : cfg.rig;
  m.num_disparities = rig.calibration().disparity_hint;
  const drivers::RigStatus status = rig.status();
  const auto& o = cfg.rig_options;
  for (int i = 0; i < 2; ++i) {
    auto& cam = m.cameras[i];
    if (o.driver == "aravis") {
      const auto& a = o.aravis.cameras[static_cast<size_t>(i)];
      cam.serial = a.serial.empty() ? a.id : a.serial;
      cam.pixel_format = a.pixel_format;
    } else if (o.driver == "replay") {
      cam = drivers::open_capture(o.replay.path).manifest.cameras[i];
    } else {
      cam.serial = status.cameras[i].name;  // the driver's own description
    }
  }
  return m;
}

std::string megabytes(uint64_t bytes) {
  return fmt::format("{:.1f} MB", static_cast<double>(bytes) / 1e6);
}

int run_record(const RecordOptions& o) {
  if (o.out.empty()) throw InputError("-o", "missing: the capture directory to write");
  // SIGINT and SIGTERM are taken by this thread (sigtimedwait below): block them
  // before the rig starts any thread, so that every thread inherits the mask.
  sigset_t stop_signals, old_mask;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, &old_mask);
  struct RestoreMask {
    sigset_t mask;
    ~RestoreMask() { pthread_sigmask(SIG_SETMASK, &mask, nullptr); }
  } restore{old_mask};

  const config::Config cfg = config::load_config(o.config);
  // The queue outlives the rig: on any way out, ~Rig stops the camera threads that
  // push into it before it goes.
  PairQueue queue(o.queue);
  drivers::Rig rig(cfg.rig_options);
  drivers::CaptureWriter writer(o.out, manifest_header(cfg, rig), rig.calibration());
  rig.start([&](FramePair&& p) { queue.push(std::move(p)); });

  const bool tty = ::isatty(STDERR_FILENO) != 0;
  const auto start = Clock::now();
  auto last_report = start;
  auto progress = [&](bool final) {
    const double s = std::chrono::duration<double>(Clock::now() - start).count();
    const drivers::SyncCounters sync = rig.status().sync;
    const std::string line =
        fmt::format("{} {} pairs ({:.1f}/s), unpaired {}+{}, dropped {}, {}", final ? "recorded" : "recording",
                    writer.size(), s > 0 ? static_cast<double>(writer.size()) / s : 0.0, sync.unpaired_left,
                    sync.unpaired_right, queue.dropped(), megabytes(writer.image_bytes()));
    if (final)
      std::cerr << (tty ? "\r" : "") << line << fmt::format(" in {:.1f} s to {}", s, o.out) << "\n";
    else
      std::cerr << (tty ? "\r" : "") << line << (tty ? "" : "\n") << std::flush;
  };

  std::string stop_reason;
  bool written_first = false;
  auto write = [&](const FramePair& p) {
    if (!written_first) {
      auto bits = [](const Frame& f) { return f.image.depth() == CV_16U ? f.bit_depth : 8; };
      writer.set_frame_format(p.clock, bits(p.left), bits(p.right));
      written_first = true;
    }
    writer.append(p);
  };
  try {
    while (stop_reason.empty()) {
      if (auto p = queue.pop(std::chrono::milliseconds(100))) write(*p);
      const timespec zero{0, 0};
      if (const int sig = sigtimedwait(&stop_signals, nullptr, &zero); sig > 0)
        stop_reason = sig == SIGINT ? "SIGINT" : "SIGTERM";
      else if (o.count && writer.size() >= o.count)
        stop_reason = "count reached";
      else if (o.duration_s > 0 && Clock::now() - start >= std::chrono::duration<double>(o.duration_s))
        stop_reason = "duration reached";
      else if (rig.finished())
        stop_reason = "the replay ended";
      if (Clock::now() - last_report >= std::chrono::seconds(1)) {
        last_report = Clock::now();
        progress(false);
      }
    }
    rig.stop();
    // Pairs already queued are complete captures: keep them, up to the count.
    while (!o.count || writer.size() < o.count) {
      auto p = queue.pop(std::chrono::milliseconds(0));
      if (!p) break;
      write(*p);
    }
  } catch (const InputError& e) {
    // Disk full or another write error: the capture on disk still lists only
    // complete pairs.
    rig.stop();
    std::cerr << (tty ? "\n" : "")
              << fmt::format("stipple record: {}; stopped, {} keeps the {} complete pairs written before\n", e.what(),
                             o.out, writer.size());
    return 1;
  }
  progress(true);
  return 0;
}

}  // namespace

void add_record_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<RecordOptions>();
  CLI::App* cmd = app.add_subcommand(
      "record",
      "record the synchronized pairs of a stippled config's rig as a capture directory (replay it with stippled "
      "--replay DIR)");
  cmd->add_option("-c,--config", o->config, "stippled config file (its rig, sync and calibration)")->required();
  cmd->add_option("-o,--out", o->out, "capture directory to create (must not exist or be empty)")->required();
  cmd->add_option("-n,--count", o->count, "stop after this many pairs (0: until SIGINT/SIGTERM)")
      ->capture_default_str();
  cmd->add_option("--duration", o->duration_s, "stop after this many seconds (0: no limit)")->capture_default_str();
  cmd->add_option("--queue", o->queue, "pairs waiting to be written before new ones are dropped")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  cmd->callback([o, &exit_code] { exit_code = run_record(*o); });
}

}  // namespace stipple::tools
