#pragma once
// stipple bench --daemon and --soak: the whole stippled process on a replay, measured
// from outside through its sockets, as a subscriber sees it.
#include <cstdint>
#include <string>

namespace stipple::tools {

struct DaemonBenchOptions {
  std::string capture;   // capture directory or Middlebury scene replayed in a loop
  std::string stippled;  // the daemon binary; empty: beside this `stipple`, then PATH
  std::string work;      // logs and sockets
  uint64_t budget = 5000;
  double seconds = 30;   // --daemon: the daemon's measured time after the warm-up, over all rounds
  int rounds = 5;        // --daemon: turns of the matcher alone and the daemon (the same time each)
  double warmup_s = 10;  // time before measuring (caches, queues and allocator settle)
  double soak_s = 0;     // --soak: total time after the warm-up
  double window_s = 64;  // --soak: one reporting window (256 captures at the default period)
  int period_ms = 250;   // --soak: one pair every period_ms (real-time pace); 0: as fast as it goes
  std::string json;      // rows as JSON
};

// Replay throughput of the daemon against the matcher alone (rectify + SGBM, in one
// stream and in as many as the streaming runner has surface workers), measured in
// turns, and latency p50/p99.
int run_daemon_bench(const DaemonBenchOptions& o);
// RSS, p99 latency and drops per window over a long looped replay.
int run_soak(const DaemonBenchOptions& o);

}  // namespace stipple::tools
