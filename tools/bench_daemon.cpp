#include "tools/bench_daemon.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <thread>
#include <zmq.hpp>

#include "common/types/error.hpp"
#include "common/wire/samples_message.hpp"
#include "common/wire/status_message.hpp"
#include "drivers/capture.hpp"
#include "pipeline/match.hpp"
#include "pipeline/rectify.hpp"
#include "tools/median.hpp"

namespace stipple::tools {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string find_stippled(const std::string& configured) {
  if (!configured.empty()) return configured;
  const fs::path self = fs::read_symlink("/proc/self/exe").parent_path();
  for (const fs::path& p : {self / ".." / "daemon" / "stippled", self / "stippled"})
    if (fs::exists(p)) return fs::weakly_canonical(p).string();
  return "stippled";  // PATH
}

// stippled as a child process, its output in a log file.
class Daemon {
 public:
  Daemon(const std::string& program, const std::vector<std::string>& args, const fs::path& log) : log_(log) {
    std::vector<char*> argv{const_cast<char*>(program.c_str())};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw InputError(log.string(), std::strerror(errno));
    pid_ = fork();
    if (pid_ == 0) {
      // The daemon must not outlive the bench (Ctrl-C, timeout): SIGTERM when we die.
      prctl(PR_SET_PDEATHSIG, SIGTERM);
      dup2(fd, 1);
      dup2(fd, 2);
      execvp(program.c_str(), argv.data());
      _exit(127);
    }
    close(fd);
    if (pid_ < 0) throw InputError(program, fmt::format("cannot start: {}", std::strerror(errno)));
  }
  ~Daemon() { stop(); }
  // Resident set size in MiB, from /proc/<pid>/status.
  double rss_mib() const {
    std::ifstream in(fmt::format("/proc/{}/status", pid_));
    for (std::string line; std::getline(in, line);)
      if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    return 0;
  }
  bool alive() const { return pid_ > 0 && waitpid(pid_, nullptr, WNOHANG) == 0; }
  // The whole process held (SIGSTOP) while the bench measures something else alone.
  void pause() const {
    if (pid_ > 0) kill(pid_, SIGSTOP);
  }
  void resume() const {
    if (pid_ > 0) kill(pid_, SIGCONT);
  }
  // SIGTERM, then SIGKILL after 5 s; the exit code (128 + signal when killed).
  int stop() {
    if (pid_ <= 0) return status_;
    kill(pid_, SIGTERM);
    resume();  // a paused process acts on SIGTERM only once it runs
    int st = 0;
    for (int i = 0; i < 500; ++i) {
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        return status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, &st, 0);
    pid_ = -1;
    return status_ = 128 + SIGKILL;
  }
  std::string log_tail() const {
    std::ifstream in(log_);
    std::string s((std::istreambuf_iterator<char>(in)), {});
    return s.size() > 2000 ? s.substr(s.size() - 2000) : s;
  }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  fs::path log_;
};

// A subscriber to samples and status: counts clouds (checking each holds N records)
// and keeps the newest status.
class Subscriber {
 public:
  Subscriber(zmq::context_t& ctx, const std::string& endpoint) : sub_(ctx, zmq::socket_type::sub) {
    sub_.set(zmq::sockopt::subscribe, std::string(wire::kSamplesTopicPrefix));
    sub_.set(zmq::sockopt::subscribe, std::string(wire::kStatusTopicPrefix));
    sub_.set(zmq::sockopt::rcvtimeo, 200);
    sub_.connect(endpoint);
  }
  // Receives until `until`.
  void pump(Clock::time_point until) {
    while (Clock::now() < until) {
      std::vector<zmq::message_t> parts;
      zmq::message_t m;
      if (!sub_.recv(m)) continue;
      parts.push_back(std::move(m));
      while (sub_.get(zmq::sockopt::rcvmore)) {
        zmq::message_t more;
        (void)sub_.recv(more);
        parts.push_back(std::move(more));
      }
      const std::string_view topic = parts[0].to_string_view();
      if (topic.rfind(wire::kStatusTopicPrefix, 0) == 0 && parts.size() == 2) {
        status = wire::decode_status(topic, parts[1].to_string_view());
        have_status = true;
      } else if (topic.rfind(wire::kSamplesTopicPrefix, 0) == 0 && parts.size() == 3) {
        const auto d = wire::decode_samples(topic, parts[1].to_string_view(), parts[2].to_string_view());
        ++clouds;
        if (d.samples.size() != d.header.budget) ++short_clouds;
      }
    }
  }
  uint64_t clouds = 0, short_clouds = 0;
  wire::StatusReport status;
  bool have_status = false;

 private:
  zmq::socket_t sub_;
};

struct Run {
  std::unique_ptr<Daemon> daemon;
  zmq::context_t ctx{1};
  std::unique_ptr<Subscriber> sub;
};

std::string bench_endpoint(const DaemonBenchOptions& o) {
  return "ipc://" + (fs::path(o.work) / "bench-samples").string();
}

// stippled replaying o.capture in a loop: as fast as it goes (period_ms 0), or one
// pair every period_ms (real-time pace).
void start(Run& run, const DaemonBenchOptions& o, int period_ms = 0) {
  fs::create_directories(o.work);
  const std::string endpoint = bench_endpoint(o);
  std::vector<std::string> args;
  if (period_ms == 0) {
    args = {"--replay",  o.capture, "--loop",    "--pace", "fast",        "--budget", std::to_string(o.budget),
            "--publish", endpoint,  "--control", "off",    "--log-level", "warn"};
  } else {
    const fs::path config = fs::path(o.work) / "bench-paced.json";
    std::ofstream(config) << nlohmann::json{
        {"rig", "bench"},
        {"driver", "replay"},
        {"replay",
         {{"path", fs::absolute(o.capture).string()}, {"pace", "real_time"}, {"loop", true}, {"period_ms", period_ms}}},
        {"sampler", {{"budget", o.budget}}},
        {"publish", {{"endpoint", endpoint}}},
        {"control", {{"endpoint", "off"}}},
        {"log",
         {{"level", "warn"}}}}.dump(2);
    args = {"--config", config.string()};
  }
  run.daemon = std::make_unique<Daemon>(find_stippled(o.stippled), args, fs::path(o.work) / "stippled.log");
  run.sub = std::make_unique<Subscriber>(run.ctx, endpoint);
}

uint64_t counter(const wire::StatusReport& s, const std::string& key) {
  const auto it = s.counters.find(key);
  return it == s.counters.end() ? 0 : it->second;
}

// Each rate counts at least this many captures (or clouds), measuring on past its
// time if need be.
constexpr uint64_t kMinCounted = 2;

// The matcher alone on the capture's pairs: rectify + SGBM, `threads` at once.
double matcher_fps(const drivers::Capture& cap, int threads, double seconds) {
  std::vector<FramePair> pairs;
  for (size_t i = 0; i < cap.manifest.pairs.size() || (cap.middlebury && i == 0); ++i) {
    pairs.push_back(drivers::read_pair(cap, i));
    if (cap.middlebury) break;
  }
  const pipeline::MatchOptions mo;
  const int num_disp = pipeline::num_disparities(mo, cap.calibration.disparity_hint);
  const pipeline::RectifyMaps maps = pipeline::rectify_maps(cap.calibration);
  std::atomic<uint64_t> done{0};
  std::atomic<bool> measuring{false}, over{false};
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t)
    workers.emplace_back([&, t] {
      for (size_t k = static_cast<size_t>(t); !over; ++k) {
        const FramePair& p = pairs[k % pairs.size()];
        const auto rect = pipeline::rectify(maps, pipeline::to_gray8(p.left.image, p.left.bit_depth),
                                            pipeline::to_gray8(p.right.image, p.right.bit_depth));
        (void)pipeline::poi_mask(rect.left, rect.right, mo, num_disp);
        if (measuring && !over) ++done;
      }
    });
  std::this_thread::sleep_for(std::chrono::duration<double>(std::min(2.0, seconds / 4)));  // warm-up
  const auto t0 = Clock::now();
  measuring = true;
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  // A loaded machine (a sanitizer build, a short phase) may not finish one capture in
  // time: go on until two, so that the rate is a measurement and not 0.
  while (done < kMinCounted && seconds_since(t0) < 10 * seconds)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  over = true;
  const double elapsed = seconds_since(t0);
  for (auto& w : workers) w.join();
  return static_cast<double>(done) / elapsed;
}

}  // namespace

int run_daemon_bench(const DaemonBenchOptions& o) {
  const drivers::Capture cap = drivers::open_capture(o.capture);
  // The baseline: the matcher alone, one capture after another (OpenCV's own threads
  // as in the daemon). The streaming runner overlaps every other stage with it, so the
  // daemon should come close. Also shown: the matcher on as many streams as the
  // runner has surface workers (what matching alone could do with every core).
  // A machine's speed can drift by tens of percent within a minute (a VM, thermal
  // limits), so the two are measured in turns: rounds of the matcher alone with the
  // daemon paused (SIGSTOP), then the daemon; each round's ratio is taken against the
  // matcher just before and just after it, and the median round is reported.
  const int workers = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 2u));
  const int rounds = std::max(1, o.rounds);
  const double phase = o.seconds / rounds;
  const auto dur = [](double sec) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(sec));
  };
  Run run;
  start(run, o);
  std::cout << fmt::format(
                   "stippled --replay {} --loop --pace fast, N = {}: warm-up {:.0f} s, then {} rounds of the matcher "
                   "alone (rectify + SGBM, one stream, then {} streams; stippled paused) and stippled, {:.0f} s "
                   "each ...\n",
                   o.capture, o.budget, o.warmup_s, rounds, workers, phase)
            << std::flush;
  run.sub->pump(Clock::now() + dur(o.warmup_s));
  std::vector<double> one, all, daemon;  // captures/s and clouds/s by round
  uint64_t counted = 0;
  const auto matchers = [&] {
    run.daemon->pause();
    one.push_back(matcher_fps(cap, 1, phase));
    all.push_back(workers > 1 ? matcher_fps(cap, workers, phase) : one.back());
    run.daemon->resume();
    run.sub->pump(Clock::now() + dur(1.0));  // the daemon's threads back at work
  };
  std::vector<double> ratio, ratio_all, drift;
  nlohmann::json rounds_json = nlohmann::json::array();
  std::cout << fmt::format("{:>5} {:>22} {:>22} {:>9} {:>7} {:>10} {:>7}\n", "round", "matcher 1 stream, /s",
                           fmt::format("matcher {} streams, /s", workers), "daemon/s", "ratio",
                           fmt::format("vs {} str.", workers), "drift")
            << std::flush;
  // Round k's row, once the matcher after it is measured: a line of progress a round.
  const auto report = [&](size_t k) {
    const double m = (one[k] + one[k + 1]) / 2, m_all = (all[k] + all[k + 1]) / 2;
    ratio.push_back(daemon[k] / m);
    ratio_all.push_back(daemon[k] / m_all);
    drift.push_back(std::abs(one[k + 1] - one[k]) / m);
    std::cout << fmt::format(
                     "{:>5} {:>10.2f} -> {:>8.2f} {:>10.2f} -> {:>8.2f} {:>9.2f} {:>6.2f}x {:>9.2f}x {:>6.0f}%\n",
                     k + 1, one[k], one[k + 1], all[k], all[k + 1], daemon[k], ratio.back(), ratio_all.back(),
                     100 * drift.back())
              << std::flush;
    rounds_json.push_back({{"matcher_fps_before", one[k]},
                           {"matcher_fps_after", one[k + 1]},
                           {"matcher_all_streams_fps_before", all[k]},
                           {"matcher_all_streams_fps_after", all[k + 1]},
                           {"daemon_fps", daemon[k]},
                           {"ratio", ratio.back()},
                           {"ratio_all_streams", ratio_all.back()},
                           {"matcher_drift", drift.back()}});
  };
  for (int r = 0; r < rounds; ++r) {
    matchers();
    if (r > 0) report(static_cast<size_t>(r - 1));
    const uint64_t c0 = run.sub->clouds;
    const auto t0 = Clock::now();
    run.sub->pump(t0 + dur(phase));
    while (run.sub->clouds - c0 < kMinCounted && seconds_since(t0) < 10 * phase)  // as in matcher_fps
      run.sub->pump(Clock::now() + dur(0.2));
    counted += run.sub->clouds - c0;
    daemon.push_back(static_cast<double>(run.sub->clouds - c0) / seconds_since(t0));
  }
  matchers();
  report(static_cast<size_t>(rounds - 1));
  // The latency window (the daemon's last 256 captures) must not hold a capture that
  // was in flight while the daemon was paused: run on until it has turned over.
  const uint64_t c_last = run.sub->clouds;
  const auto t_last = Clock::now();
  const double tail_s = std::min(60.0, 2 * o.seconds);
  while (run.sub->clouds - c_last < 300 && seconds_since(t_last) < tail_s) run.sub->pump(Clock::now() + dur(1.0));
  const bool window_clean = run.sub->clouds - c_last >= 300;
  const int exit_code = run.daemon->stop();
  if (counted == 0 || !run.sub->have_status)
    throw std::runtime_error("stipple bench --daemon: no clouds or no status from stippled; its log:\n" +
                             run.daemon->log_tail());

  const auto [lo, hi] = std::minmax_element(ratio.begin(), ratio.end());
  const auto mean = [](const std::vector<double>& v) {
    return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  };
  const auto& st = run.sub->status;
  std::cout << fmt::format(
                   "daemon {:.2f} clouds/s = {:.2f}x the matcher alone (median of {} rounds, {:.2f}-{:.2f}x; target "
                   ">= 0.8x), {:.2f}x the matcher in {} streams; {} clouds, {} short of N; dropped {}; latency while "
                   "saturated p50 {:.0f} ms, p99 {:.0f} ms (queueing included)\n",
                   mean(daemon), median(ratio), rounds, *lo, *hi, median(ratio_all), workers, counted,
                   run.sub->short_clouds, counter(st, "dropped"), st.latency_ms.p50, st.latency_ms.p99)
            << std::flush;
  if (!window_clean)
    std::cout << "note: the saturated latency's window still holds captures that were in flight during a pause "
                 "(too few clouds since the last one); it overstates the latency\n";
  // A round whose two matcher measurements differ a lot ran while the machine's speed
  // changed: say so.
  const auto drifted = std::count_if(drift.begin(), drift.end(), [](double d) { return d > 0.1; });
  if (drifted)
    std::cout << fmt::format(
                     "note: in {} of {} rounds the matcher's rate moved over 10 % from before to after (the machine's "
                     "speed changed): run again for a firm figure\n",
                     drifted, rounds)
              << std::flush;
  // The rounds to trust most: the matcher held within 5 % from before to after.
  std::vector<double> steady;
  for (size_t k = 0; k < drift.size(); ++k)
    if (drift[k] <= 0.05) steady.push_back(ratio[k]);
  if (!steady.empty())
    std::cout << fmt::format("steady rounds (the matcher within 5 % before and after): {} of {}, median {:.2f}x\n",
                             steady.size(), rounds, median(steady));
  // Where the time goes: the daemon's per-stage medians (wall time while the stages
  // share the cores, so they add up to more than one capture's period).
  std::string stages;
  nlohmann::json stages_json = nlohmann::json::object();
  for (const auto& [name, p] : st.stages_ms) {
    stages += fmt::format(" {} {:.1f}", name, p.p50);
    stages_json[name] = p.p50;
  }
  std::cout << "daemon stage medians, ms:" << stages << "\n";

  // Latency as an operator sees it: the rig at half the daemon's throughput.
  const int period_ms = static_cast<int>(std::lround(1000.0 / (0.5 * mean(daemon))));
  Run paced;
  start(paced, o, period_ms);
  std::cout << fmt::format("stippled at real-time pace, one pair every {} ms, for {:.0f} s ...\n", period_ms,
                           o.warmup_s + o.seconds)
            << std::flush;
  paced.sub->pump(Clock::now() + dur(o.warmup_s + o.seconds));
  // A loaded machine (or a short --seconds) may not have published a status that
  // holds a latency yet: wait for a few measured captures, up to a minute.
  const auto& ps = paced.sub->status;
  const auto t_paced = Clock::now();
  while (ps.latency_ms.count < 5 && seconds_since(t_paced) < 60) paced.sub->pump(Clock::now() + dur(1.0));
  const int paced_exit = paced.daemon->stop();
  if (ps.latency_ms.count == 0)
    throw std::runtime_error(
        "stipple bench --daemon: stippled at real-time pace reported no latency within a minute; its log:\n" +
        paced.daemon->log_tail());
  std::cout << fmt::format(
      "latency (host arrival -> published) p50 {:.0f} ms, p99 {:.0f} ms over the last {} captures; "
      "{} clouds, {} short of N; dropped {}; stippled exit {}/{}\n",
      ps.latency_ms.p50, ps.latency_ms.p99, ps.latency_ms.count, paced.sub->clouds, paced.sub->short_clouds,
      counter(ps, "dropped"), exit_code, paced_exit);
  if (!o.json.empty())
    std::ofstream(o.json) << nlohmann::json{{"matcher_fps", mean(one)},
                                            {"matcher_all_streams_fps", mean(all)},
                                            {"daemon_fps", mean(daemon)},
                                            {"ratio", median(ratio)},
                                            {"ratio_min", *lo},
                                            {"ratio_max", *hi},
                                            {"ratio_all_streams", median(ratio_all)},
                                            {"steady_rounds", steady.size()},
                                            {"ratio_steady",
                                             steady.empty() ? nlohmann::json() : nlohmann::json(median(steady))},
                                            {"rounds", rounds_json},
                                            {"saturated_latency_p50_ms", st.latency_ms.p50},
                                            {"saturated_latency_p99_ms", st.latency_ms.p99},
                                            {"paced_period_ms", period_ms},
                                            {"latency_p50_ms", ps.latency_ms.p50},
                                            {"latency_p99_ms", ps.latency_ms.p99},
                                            {"clouds", counted},
                                            {"short_clouds", run.sub->short_clouds + paced.sub->short_clouds},
                                            {"stages_p50_ms", stages_json},
                                            {"budget", o.budget}}
                                 .dump(2)
                          << "\n";
  if (paced.sub->short_clouds || paced_exit) return 1;
  return run.sub->short_clouds == 0 && exit_code == 0 ? 0 : 1;
}

int run_soak(const DaemonBenchOptions& o) {
  Run run;
  start(run, o, o.period_ms);
  const auto dur = [](double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  };
  std::cout << fmt::format(
                   "soak: stippled looping {} at N = {}, {}; warm-up {:.0f} s, then {:.0f} s in {:.0f} s windows "
                   "(latency percentiles: the daemon's window of its last 256 captures, read at each window's end)\n",
                   o.capture, o.budget,
                   o.period_ms ? fmt::format("one pair every {} ms", o.period_ms) : std::string("as fast as it goes"),
                   o.warmup_s, o.soak_s, o.window_s)
            << std::flush;
  run.sub->pump(Clock::now() + dur(o.warmup_s));
  struct Window {
    double rss_mib, p50, p99, fps;
    uint64_t clouds, dropped, unpaired;
  };
  std::vector<Window> windows;
  const auto t0 = Clock::now();
  uint64_t clouds_before = run.sub->clouds;
  std::cout << fmt::format("{:>7} {:>9} {:>8} {:>8} {:>7} {:>8} {:>8} {:>9}\n", "window", "RSS MiB", "p50 ms", "p99 ms",
                           "fps", "clouds", "dropped", "unpaired");
  for (int w = 0; seconds_since(t0) + 1e-3 < o.soak_s; ++w) {
    const auto end = t0 + dur(std::min(o.soak_s, (w + 1) * o.window_s));
    const auto ws = Clock::now();
    run.sub->pump(end);
    if (!run.daemon->alive())
      throw std::runtime_error("stipple bench --soak: stippled died; its log:\n" + run.daemon->log_tail());
    const auto& st = run.sub->status;
    const uint64_t n = run.sub->clouds - clouds_before;
    clouds_before = run.sub->clouds;
    windows.push_back({run.daemon->rss_mib(), st.latency_ms.p50, st.latency_ms.p99,
                       static_cast<double>(n) / seconds_since(ws), n, counter(st, "dropped"),
                       counter(st, "unpaired_left") + counter(st, "unpaired_right")});
    const Window& x = windows.back();
    std::cout << fmt::format("{:>7} {:>9.1f} {:>8.0f} {:>8.0f} {:>7.2f} {:>8} {:>8} {:>9}\n", w + 1, x.rss_mib, x.p50,
                             x.p99, x.fps, x.clouds, x.dropped, x.unpaired)
              << std::flush;
  }
  const int exit_code = run.daemon->stop();
  if (windows.empty()) return 1;
  const Window &a = windows.front(), &b = windows.back();
  const double rss_growth = b.rss_mib - a.rss_mib, p99_drift = a.p99 > 0 ? (b.p99 - a.p99) / a.p99 : 0;
  std::cout << fmt::format(
      "soak: RSS {:.1f} -> {:.1f} MiB ({:+.1f} MiB; target < 5 MB), p99 {:.0f} -> {:.0f} ms ({:+.1f} %; target < 10 "
      "%), {} clouds short of N, stippled exit {}\n",
      a.rss_mib, b.rss_mib, rss_growth, a.p99, b.p99, 100 * p99_drift, run.sub->short_clouds, exit_code);
  if (!o.json.empty()) {
    nlohmann::json j = {{"budget", o.budget},
                        {"window_s", o.window_s},
                        {"rss_growth_mib", rss_growth},
                        {"p99_drift", p99_drift},
                        {"windows", nlohmann::json::array()}};
    for (const Window& x : windows)
      j["windows"].push_back({{"rss_mib", x.rss_mib},
                              {"p50_ms", x.p50},
                              {"p99_ms", x.p99},
                              {"fps", x.fps},
                              {"clouds", x.clouds},
                              {"dropped", x.dropped},
                              {"unpaired", x.unpaired}});
    std::ofstream(o.json) << j.dump(2) << "\n";
  }
  return run.sub->short_clouds == 0 && exit_code == 0 ? 0 : 1;
}

}  // namespace stipple::tools
