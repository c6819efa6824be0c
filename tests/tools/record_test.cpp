// stipple record with the replay driver as its rig (the bundled Adirondack capture in
// a loop, so no camera or simulator is needed): the capture it writes holds the
// source's pixels, ids and calibration, with a progress line on the way; a recorder
// killed with SIGKILL at any moment, or stopped by a full disk (a small tmpfs), leaves
// a valid capture that replays every pair it lists (issue 7).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"
#include "drivers/rig.hpp"
#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using test::same;
const std::string kStipple = STIPPLE_STIPPLE;

// A stippled config whose rig replays the bundled capture in a loop.
fs::path write_config(const test::TempDir& tmp, const std::string& pace, int period_ms = 100) {
  const fs::path file = tmp / "record.json";
  test::write_text(file, R"({
  "rig": "rec",
  "driver": "replay",
  "replay": {"path": ")" + test::bundled_capture().string() +
                             R"(", "pace": ")" + pace + R"(", "loop": true, "period_ms": )" +
                             std::to_string(period_ms) + R"(},
  "sampler": {"budget": 100}
})");
  return file;
}

// The source's one pair, as the replay driver delivers it (gray).
const FramePair& source_pair() {
  static const FramePair p = drivers::read_pair(drivers::open_capture(test::bundled_capture()), 0);
  return p;
}

// Plays `dir` through the replay driver and the rig synchronizer, as fast as possible,
// and returns every pair delivered.
std::vector<FramePair> replay_all(const fs::path& dir) {
  drivers::RigOptions o;
  o.driver = "replay";
  o.replay.path = dir;
  o.replay.pace = drivers::ReplayPace::AsFastAsPossible;
  drivers::Rig rig(o);
  std::mutex m;
  std::vector<FramePair> pairs;
  rig.start([&](FramePair&& p) {
    std::lock_guard lock(m);
    pairs.push_back(std::move(p));
  });
  for (const auto end = std::chrono::steady_clock::now() + 60s; !rig.finished();) {
    if (std::chrono::steady_clock::now() > end) {
      ADD_FAILURE() << "replay of " << dir << " did not finish within 60 s";
      break;
    }
    std::this_thread::sleep_for(10ms);
  }
  rig.stop();
  std::lock_guard lock(m);
  return pairs;
}

// A capture left by the recorder, however it stopped: it opens, every pair it lists
// holds the source's images, the replay delivers each of them in order with its
// recorded capture id, and no image on disk is listed nowhere. Returns the pair count.
size_t check_capture(const fs::path& dir, bool allow_temporaries) {
  const drivers::Capture cap = drivers::open_capture(dir);  // throws on any fault
  const auto& m = cap.manifest;
  EXPECT_EQ(m.rig, "rec");
  EXPECT_EQ(m.cameras[0].serial, "MB2014-im0");
  EXPECT_EQ(m.cameras[1].serial, "MB2014-im1");
  EXPECT_EQ(m.cameras[0].bit_depth, 8);
  EXPECT_EQ(m.num_disparities, 80);
  EXPECT_EQ(cap.calibration.id, drivers::open_capture(test::bundled_capture()).calibration.id);
  std::set<std::string> listed;
  for (size_t i = 0; i < m.pairs.size(); ++i) {
    const FramePair p = drivers::read_pair(cap, i);
    EXPECT_TRUE(same(p.left.image, source_pair().left.image)) << dir << " pair " << i;
    EXPECT_TRUE(same(p.right.image, source_pair().right.image)) << dir << " pair " << i;
    // The rig's capture ids, kept: the looped source numbers 0, 1, 2, ... The recorder
    // drops the newest pairs while writing lags (the replay of a decoded loop outruns
    // the PNG encoder), so ids may skip, never repeat or go back.
    if (i == 0) {
      EXPECT_EQ(m.pairs[i].capture_id, 0u);
    } else {
      EXPECT_GT(m.pairs[i].capture_id, m.pairs[i - 1].capture_id);
      EXPECT_GT(m.pairs[i].left.frame_id, m.pairs[i - 1].left.frame_id);
      EXPECT_GT(m.pairs[i].left.timestamp_ns, m.pairs[i - 1].left.timestamp_ns);
    }
    listed.insert(m.pairs[i].left.image);
    listed.insert(m.pairs[i].right.image);
  }
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).string();
    if (e.path().extension() == ".tmp") {
      EXPECT_TRUE(allow_temporaries) << "temporary file left behind: " << rel;
      continue;
    }
    if (e.path().extension() == ".png") {
      EXPECT_TRUE(listed.count(rel) || allow_temporaries) << rel << " is on disk but not in the manifest";
    }
  }
  const std::vector<FramePair> replayed = replay_all(dir);
  EXPECT_EQ(replayed.size(), m.pairs.size()) << dir;
  for (size_t i = 0; i < replayed.size() && i < m.pairs.size(); ++i) {
    EXPECT_EQ(replayed[i].capture_id, m.pairs[i].capture_id);
    EXPECT_TRUE(same(replayed[i].left.image, source_pair().left.image));
  }
  return m.pairs.size();
}

// The manifest's pair count as a reader sees it at this moment (0 before it exists).
// Every read must parse: the manifest is only ever replaced whole.
size_t listed_pairs(const fs::path& dir) {
  const fs::path file = dir / drivers::kManifestName;
  std::ifstream in(file, std::ios::binary);
  if (!in) return 0;
  std::ostringstream ss;
  ss << in.rdbuf();
  try {
    return drivers::parse_manifest(ss.str(), file.string()).pairs.size();
  } catch (const InputError& e) {
    ADD_FAILURE() << "a reader saw a broken manifest: " << e.what();
    return 0;
  }
}

TEST(Record, CountPairsFromAReplayRigWithProgress) {
  test::TempDir tmp;
  // Four pairs 400 ms apart take more than a second: at least one progress line.
  const fs::path config = write_config(tmp, "real_time", 400);
  std::string out, err;
  ASSERT_EQ(test::run(kStipple, {"record", "--config", config.string(), "-o", (tmp / "cap").string(), "--count", "4"},
                      &out, &err, 120s),
            0)
      << err;
  EXPECT_EQ(check_capture(tmp / "cap", false), 4u);
  // stderr is not a terminal here: one progress line per second, then the summary.
  EXPECT_NE(err.find("recording "), std::string::npos) << err;
  EXPECT_NE(err.find(" pairs ("), std::string::npos) << err;
  EXPECT_NE(err.find("recorded 4 pairs"), std::string::npos) << err;
  EXPECT_NE(err.find("to " + (tmp / "cap").string()), std::string::npos) << err;
  // `stipple sample` reads the recording like any capture.
  ASSERT_EQ(test::run(kStipple, {"sample", (tmp / "cap").string(), "--pair", "3", "--budget", "200"}, &out, &err, 120s),
            0)
      << err;
  EXPECT_NE(out.find("200 samples of budget 200"), std::string::npos) << out;

  // Bad use: an output directory that is not empty, a config that does not exist.
  EXPECT_EQ(test::run(kStipple, {"record", "--config", config.string(), "-o", (tmp / "cap").string()}, &out, &err), 2);
  EXPECT_EQ(err, "stipple: " + (tmp / "cap").string() + ": output directory exists and is not empty\n");
  EXPECT_EQ(test::run(kStipple, {"record", "--config", (tmp / "none.json").string(), "-o", (tmp / "c2").string()}, &out,
                      &err),
            2);
  EXPECT_EQ(err, "stipple: " + (tmp / "none.json").string() + ": cannot open config file\n");
}

TEST(Record, SigtermStopsWithAValidCapture) {
  test::TempDir tmp;
  const fs::path config = write_config(tmp, "fast");
  test::Process rec(kStipple, {"record", "--config", config.string(), "-o", (tmp / "cap").string()}, tmp.path());
  for (const auto end = std::chrono::steady_clock::now() + 60s; listed_pairs(tmp / "cap") < 3;) {
    ASSERT_TRUE(rec.running()) << rec.err();
    ASSERT_LT(std::chrono::steady_clock::now(), end) << "fewer than 3 pairs recorded in 60 s: " << rec.err();
    std::this_thread::sleep_for(5ms);
  }
  rec.signal(SIGTERM);
  ASSERT_EQ(rec.wait(30s), 0) << rec.err();
  const size_t n = check_capture(tmp / "cap", false);
  EXPECT_GE(n, 3u);
  EXPECT_NE(rec.err().find("recorded " + std::to_string(n) + " pairs"), std::string::npos) << rec.err();
}

TEST(Record, SigkillLeavesACaptureThatReplaysEveryListedPair) {
  // Killed at different moments of the write cycle: after 1, 2, 4 and 7 listed pairs,
  // as soon as the manifest shows them (the recorder is then writing the next pair).
  for (const size_t after : {1u, 2u, 4u, 7u}) {
    SCOPED_TRACE("killed after " + std::to_string(after) + " pairs");
    test::TempDir tmp;
    const fs::path config = write_config(tmp, "fast");
    test::Process rec(kStipple, {"record", "--config", config.string(), "-o", (tmp / "cap").string()}, tmp.path());
    for (const auto end = std::chrono::steady_clock::now() + 60s; listed_pairs(tmp / "cap") < after;) {
      ASSERT_TRUE(rec.running()) << rec.err();
      ASSERT_LT(std::chrono::steady_clock::now(), end) << rec.err();
      std::this_thread::sleep_for(1ms);
    }
    rec.signal(SIGKILL);
    EXPECT_EQ(rec.wait(30s), 128 + SIGKILL);
    // A temporary file of the pair in flight may remain; it is listed nowhere.
    const size_t n = check_capture(tmp / "cap", true);
    EXPECT_GE(n, after);
  }
}

// A tmpfs of `bytes` mounted on a fresh directory for the test's lifetime.
class SmallDisk {
 public:
  SmallDisk(const fs::path& dir, size_t bytes) : dir_(dir) {
    fs::create_directories(dir_);
    const std::string opts = "size=" + std::to_string(bytes) + ",mode=0755";
    if (::mount("tmpfs", dir_.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, opts.c_str()) != 0)
      problem_ = std::string("cannot mount a tmpfs on ") + dir_.string() + ": " + std::strerror(errno) +
                 " (needs root or CAP_SYS_ADMIN)";
    else
      mounted_ = true;
  }
  ~SmallDisk() {
    if (mounted_ && ::umount2(dir_.c_str(), 0) != 0) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  const std::string& problem() const { return problem_; }

 private:
  fs::path dir_;
  bool mounted_ = false;
  std::string problem_;
};

TEST(Record, DiskFullStopsWithAClearErrorAndAValidCapture) {
  test::TempDir tmp;
  // Room for the calibration, the manifest and a few pairs (one Adirondack PNG is
  // about 0.2-0.3 MB), then "No space left on device".
  SmallDisk disk(tmp / "disk", 3u << 20);
  if (!disk.problem().empty()) GTEST_SKIP() << disk.problem();
  const fs::path config = write_config(tmp, "fast");
  const fs::path out = tmp / "disk" / "cap";
  std::string so, err;
  const int code = test::run(kStipple, {"record", "--config", config.string(), "-o", out.string()}, &so, &err, 120s);
  EXPECT_NE(code, 0) << err;
  EXPECT_NE(code, -1) << "the recorder did not stop on a full disk: " << err;
  // One clear line: the file that could not be written, the reason, what is kept.
  EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
  EXPECT_NE(err.find("stipple record: " + out.string() + "/"), std::string::npos) << err;
  EXPECT_EQ(err.find(".tmp"), std::string::npos) << "name the file, not its temporary twin: " << err;
  const size_t n = check_capture(out, false);
  EXPECT_GE(n, 1u);
  EXPECT_NE(err.find("keeps the " + std::to_string(n) + " complete pairs"), std::string::npos) << err;
}

// The disk fills up at each of the three writes of a pair: its left image, its right
// image, the manifest listing it. A tmpfs counts whole 4 KiB pages per file (and none
// for directories), and every recorded pair has the same PNG sizes (the source loops
// one pair), so a disk of the right size fails exactly there. Each time: the error
// names that file, and the capture holds exactly the pairs before, nothing else.
TEST(Record, DiskFullAtEachWriteOfAPairKeepsTheCaptureAsItWas) {
  test::TempDir tmp;
  const fs::path config = write_config(tmp, "fast");
  // The file sizes of a recording, from one pair on the ordinary disk.
  std::string out, err;
  ASSERT_EQ(test::run(kStipple, {"record", "--config", config.string(), "-o", (tmp / "probe").string(), "--count", "1"},
                      &out, &err, 120s),
            0)
      << err;
  constexpr size_t kPage = 4096;
  auto pages = [&](const fs::path& f) { return (fs::file_size(f) + kPage - 1) / kPage; };
  const size_t calib = pages(tmp / "probe" / "calibration.yml");
  const size_t left = pages(tmp / "probe" / "left" / "000000.png");
  const size_t right = pages(tmp / "probe" / "right" / "000000.png");
  constexpr size_t kBefore = 2;  // pairs that fit; the manifest stays within one page
  const size_t used = calib + 1 + kBefore * (left + right);

  struct Case {
    const char* file;  // what cannot be written, relative to the capture
    size_t free_pages;
  };
  for (const Case& c : {Case{"left/000002.png", left - 1}, Case{"right/000002.png", left + right - 1},
                        Case{"manifest.json", left + right}}) {
    SCOPED_TRACE(c.file);
    test::TempDir run;
    SmallDisk disk(run / "disk", (used + c.free_pages) * kPage);
    if (!disk.problem().empty()) GTEST_SKIP() << disk.problem();
    const fs::path cap = run / "disk" / "cap";
    const int code = test::run(kStipple, {"record", "--config", config.string(), "-o", cap.string()}, &out, &err, 120s);
    EXPECT_EQ(code, 1) << err;
    EXPECT_NE(err.find("stipple record: " + (cap / c.file).string() + ": write failed: No space left on device"),
              std::string::npos)
        << err;
    EXPECT_EQ(check_capture(cap, false), kBefore);
  }
}

}  // namespace
}  // namespace stipple
