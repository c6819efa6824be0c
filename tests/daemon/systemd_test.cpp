// stippled under a service manager: sd_notify over our own NOTIFY_SOCKET (PID 1 here
// is not systemd), the unit file (systemd-analyze verify), `cmake --install`.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <filesystem>
#include <regex>

#include "tests/daemon/harness.hpp"

namespace stipple::test {
namespace {

namespace fs = std::filesystem;

// An AF_UNIX datagram socket bound in a temp dir, read like systemd reads NOTIFY_SOCKET.
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
    EXPECT_EQ(::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0) << path;
  }
  ~NotifySocket() { ::close(fd_); }
  const fs::path& path() const { return path_; }

  // The next datagram, or nullopt after `timeout`.
  std::optional<std::string> next(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return std::nullopt;
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n < 0) return std::nullopt;
    std::string m(buf, static_cast<size_t>(n));
    all_.push_back(m);
    return m;
  }
  // Reads until a datagram holding `needle`; every one read goes to `seen`.
  std::optional<std::string> until(const std::string& needle, std::chrono::milliseconds timeout,
                                   std::vector<std::string>* seen = nullptr) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      const auto m = next(100ms);
      if (!m) continue;
      if (seen) seen->push_back(*m);
      if (m->find(needle) != std::string::npos) return m;
    }
    return std::nullopt;
  }
  std::string transcript() const {
    std::string s;
    for (const auto& m : all_) s += "[" + m + "]\n";
    return s;
  }

 private:
  fs::path path_;
  int fd_ = -1;
  std::vector<std::string> all_;
};

// The bundled capture as two pairs a minute apart: after the first, replay in real
// time delivers nothing for 60 s — a camera stall.
fs::path stalling_capture(const TempDir& tmp) {
  const fs::path src = bundled_capture(), dst = tmp / "stall-capture";
  fs::create_directories(dst);
  for (const char* entry : {"left", "right", "calibration.yml"}) fs::create_symlink(src / entry, dst / entry);
  Json manifest = Json::parse(read_text(src / "manifest.json"));
  Json second = manifest["pairs"][0];
  second["index"] = 1;
  second["capture_id"] = second["capture_id"].get<uint64_t>() + 1;
  for (const char* side : {"left", "right"}) {
    second[side]["frame_id"] = second[side]["frame_id"].get<uint64_t>() + 1;
    second[side]["timestamp_ns"] = second[side]["timestamp_ns"].get<int64_t>() + 60'000'000'000;
  }
  manifest["pairs"].push_back(second);
  write_text(dst / "manifest.json", manifest.dump(1));
  return dst;
}

bool has_line(const std::string& datagram, const std::string& line) {
  return ("\n" + datagram + "\n").find("\n" + line + "\n") != std::string::npos;
}

TEST(ServiceNotify, ReadyStatusWatchdogThroughAStallReloadingStopping) {
  TempDir tmp;
  NotifySocket notify(tmp / "notify");
  Json config = base_config(tmp);
  config["replay"] = {{"path", stalling_capture(tmp).string()}, {"pace", "real_time"}, {"loop", false}};
  config["status"] = {{"interval_ms", 1000}, {"stall_timeout_ms", 1000}};
  Daemon d(tmp, config, {"NOTIFY_SOCKET=" + notify.path().string(), "WATCHDOG_USEC=1000000"});

  std::vector<std::string> before;
  const auto ready = notify.until("READY=1", 60s, &before);
  ASSERT_TRUE(ready) << notify.transcript() << d.log();
  EXPECT_EQ(before.size(), 1u) << "READY=1 is not the first notification:\n" << notify.transcript();
  EXPECT_NE(ready->find("STATUS="), std::string::npos) << *ready;

  // The first pair goes through, then nothing for a minute: STATUS= says so...
  const auto stalled = notify.until("stalled", 60s);
  ASSERT_TRUE(stalled) << notify.transcript() << d.log();
  EXPECT_TRUE(stalled->starts_with("STATUS=")) << *stalled;
  EXPECT_NE(stalled->find("no frame pair"), std::string::npos) << *stalled;
  // ...and the watchdog keeps being fed (pings at half of WATCHDOG_USEC).
  int pings = 0, stall_statuses = 0;
  const auto end = std::chrono::steady_clock::now() + 4s;
  while (std::chrono::steady_clock::now() < end) {
    const auto m = notify.next(200ms);
    if (!m) continue;
    pings += has_line(*m, "WATCHDOG=1");
    stall_statuses += m->starts_with("STATUS=") && m->find("stalled") != std::string::npos;
  }
  EXPECT_GE(pings, 2) << "WATCHDOG=1 withheld during a frame stall:\n" << notify.transcript();
  EXPECT_GE(stall_statuses, 1) << notify.transcript();
  // The status topic says it too.
  const Json status = d.request({{"cmd", "status"}});
  EXPECT_TRUE(status["status"]["stalled"].get<bool>()) << status.dump();
  EXPECT_EQ(status["status"]["state"], "stalled") << status.dump();

  // SIGHUP: RELOADING=1 with MONOTONIC_USEC, then READY=1.
  d.process().signal(SIGHUP);
  const auto reloading = notify.until("RELOADING=1", 30s);
  ASSERT_TRUE(reloading) << notify.transcript() << d.log();
  EXPECT_TRUE(std::regex_search(*reloading, std::regex("(^|\n)MONOTONIC_USEC=[0-9]+(\n|$)"))) << *reloading;
  std::vector<std::string> between;
  const auto ready_again = notify.until("READY=1", 30s, &between);
  ASSERT_TRUE(ready_again) << notify.transcript();
  EXPECT_NE(ready_again->find("reloaded"), std::string::npos) << *ready_again;

  // A bad config: READY=1 again, saying it was refused.
  Json bad = config;
  bad["sampler"]["budget"] = -5;
  d.write_config(bad);
  d.process().signal(SIGHUP);
  ASSERT_TRUE(notify.until("RELOADING=1", 30s)) << notify.transcript();
  const auto refused = notify.until("READY=1", 30s);
  ASSERT_TRUE(refused) << notify.transcript();
  EXPECT_NE(refused->find("refused"), std::string::npos) << *refused;
  EXPECT_NE(refused->find("/sampler/budget"), std::string::npos) << *refused;

  // SIGTERM: STOPPING=1, exit 0.
  d.process().signal(SIGTERM);
  EXPECT_TRUE(notify.until("STOPPING=1", 10s)) << notify.transcript();
  EXPECT_EQ(d.process().wait(10s), 0) << d.log();
}

TEST(ServiceNotify, NoWatchdogPingsWithoutWatchdogUsec) {
  TempDir tmp;
  NotifySocket notify(tmp / "notify");
  Daemon d(tmp, base_config(tmp), {"NOTIFY_SOCKET=" + notify.path().string()});
  ASSERT_TRUE(notify.until("READY=1", 60s)) << notify.transcript() << d.log();
  ASSERT_TRUE(notify.until("STATUS=", 10s)) << notify.transcript();
  const auto end = std::chrono::steady_clock::now() + 2s;
  while (std::chrono::steady_clock::now() < end) notify.next(100ms);
  EXPECT_EQ(notify.transcript().find("WATCHDOG=1"), std::string::npos) << "pings without WATCHDOG_USEC";
  d.process().signal(SIGTERM);
  EXPECT_TRUE(notify.until("STOPPING=1", 10s)) << notify.transcript();
  EXPECT_EQ(d.process().wait(10s), 0) << d.log();
}

// ---------------------------------------------------------------- the unit

const fs::path kUnit = fs::path(STIPPLE_SOURCE_DIR) / "systemd" / "stippled.service";

bool have_systemd_analyze() {
  return run("/bin/sh", {"-c", "command -v systemd-analyze"}) == 0;
}

TEST(SystemdUnit, HasTheHardeningAndServiceSettings) {
  const std::string unit = read_text(kUnit);
  for (const char* line :
       {"Type=notify", "WatchdogSec=", "Restart=on-failure", "ExecReload=/bin/kill -HUP $MAINPID", "DynamicUser=yes",
        "SupplementaryGroups=video", "ProtectSystem=strict", "ProtectHome=yes", "NoNewPrivileges=yes",
        "RestrictAddressFamilies=AF_UNIX AF_INET AF_INET6 AF_NETLINK AF_PACKET", "DevicePolicy=closed",
        "DeviceAllow=char-video4linux rw", "DeviceAllow=char-media rw", "DeviceAllow=char-usb_device rw",
        "RuntimeDirectory=stipple", "StateDirectory=stipple", "ConfigurationDirectory=stipple",
        "ExecStart=/usr/bin/stippled --config /etc/stipple/stippled.json"})
    EXPECT_NE(unit.find(std::string("\n") + line), std::string::npos) << line;
  EXPECT_EQ(unit.find("\nPrivateDevices=yes"), std::string::npos) << "hides /dev/video*";
}

TEST(SystemdUnit, SystemdAnalyzeVerifyPasses) {
  if (!have_systemd_analyze()) GTEST_SKIP() << "systemd-analyze is not installed (Debian package systemd)";
  // verify checks that ExecStart's program exists: point it at the stippled just built.
  TempDir tmp;
  std::string unit = read_text(kUnit);
  const std::string installed = "/usr/bin/stippled";
  ASSERT_NE(unit.find(installed), std::string::npos);
  unit.replace(unit.find(installed), installed.size(), kStippled);
  write_text(tmp / "stippled.service", unit);
  std::string out, err;
  const int code = run("systemd-analyze", {"verify", (tmp / "stippled.service").string()}, &out, &err);
  EXPECT_EQ(code, 0) << out << err;
  EXPECT_EQ(err.find("stippled.service"), std::string::npos) << err;  // no complaint about our unit
}

// `cmake --install` into a prefix and into a DESTDIR: binaries, the unit with the
// installed paths, the config under etc/stipple; the installed daemon runs on it.
TEST(SystemdUnit, CmakeInstallPutsEverythingInPlace) {
  TempDir tmp;
  const fs::path prefix = tmp / "prefix";
  std::string out, err;
  ASSERT_EQ(run(STIPPLE_CMAKE_COMMAND, {"--install", STIPPLE_BINARY_DIR, "--prefix", prefix.string()}, &out, &err), 0)
      << out << err;
  for (const char* f : {"bin/stippled", "bin/stipple", "lib/systemd/system/stippled.service",
                        "etc/stipple/stippled.json", "share/stipple/captures/adirondack/manifest.json"})
    EXPECT_TRUE(fs::exists(prefix / f)) << f << "\n" << out;
  const std::string unit = read_text(prefix / "lib/systemd/system/stippled.service");
  const std::string exec = "ExecStart=" + (prefix / "bin/stippled").string() + " --config " +
                           (prefix / "etc/stipple/stippled.json").string();
  EXPECT_NE(unit.find(exec), std::string::npos) << unit;
  if (have_systemd_analyze()) {
    EXPECT_EQ(run("systemd-analyze", {"verify", (prefix / "lib/systemd/system/stippled.service").string()}, &out, &err),
              0)
        << out << err;
  }
  // The installed daemon on the installed config (its own sockets, not the config's port).
  {
    Process p((prefix / "bin/stippled").string(),
              {"--config", (prefix / "etc/stipple/stippled.json").string(), "--publish",
               "ipc://" + (tmp / "pub").string(), "--control", "ipc://" + (tmp / "ctl").string()},
              tmp.path());
    zmq::context_t ctx(1);
    auto sub = subscriber(ctx, "ipc://" + (tmp / "pub").string(), {"stipple/samples/demo"});
    const auto cloud = recv_parts(sub, 60s);
    EXPECT_TRUE(cloud) << p.err();
    p.signal(SIGTERM);
    EXPECT_EQ(p.wait(10s), 0) << p.err();
  }

  // DESTDIR with prefix /usr: the config goes to /etc, the unit names the final paths.
  const fs::path dest = tmp / "dest";
  Process p(STIPPLE_CMAKE_COMMAND, {"--install", STIPPLE_BINARY_DIR, "--prefix", "/usr"}, tmp.path(),
            {"DESTDIR=" + dest.string()});
  ASSERT_EQ(p.wait(120s), 0) << p.out() << p.err();
  for (const char* f :
       {"usr/bin/stippled", "usr/bin/stipple", "usr/lib/systemd/system/stippled.service", "etc/stipple/stippled.json"})
    EXPECT_TRUE(fs::exists(dest / f)) << f << "\n" << p.out();
  const std::string dest_unit = read_text(dest / "usr/lib/systemd/system/stippled.service");
  EXPECT_NE(dest_unit.find("ExecStart=/usr/bin/stippled --config /etc/stipple/stippled.json"), std::string::npos)
      << dest_unit;
  const std::string config = read_text(dest / "etc/stipple/stippled.json");
  EXPECT_NE(config.find("/usr/share/stipple/captures/adirondack"), std::string::npos) << config;

  // A reinstall keeps an edited config.
  write_text(dest / "etc/stipple/stippled.json", "{\"edited\": true}");
  Process again(STIPPLE_CMAKE_COMMAND, {"--install", STIPPLE_BINARY_DIR, "--prefix", "/usr"}, tmp.path(),
                {"DESTDIR=" + dest.string()});
  ASSERT_EQ(again.wait(120s), 0) << again.err();
  EXPECT_EQ(read_text(dest / "etc/stipple/stippled.json"), "{\"edited\": true}");
}

}  // namespace
}  // namespace stipple::test
