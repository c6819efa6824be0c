#include "daemon/signals.hpp"

#include <pthread.h>
#include <signal.h>

#include <cerrno>

namespace stipple::daemon {
namespace {
sigset_t watched() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  return set;
}
}  // namespace

SignalWatcher::SignalWatcher() {
  const sigset_t set = watched();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // Subscribers that vanish must not kill us with SIGPIPE (ZeroMQ uses MSG_NOSIGNAL, ipc too).
  signal(SIGPIPE, SIG_IGN);
}

std::optional<int> SignalWatcher::wait(std::chrono::milliseconds timeout) {
  const sigset_t set = watched();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout.count() / 1000);
  ts.tv_nsec = static_cast<long>((timeout.count() % 1000) * 1'000'000);
  const int sig = sigtimedwait(&set, nullptr, &ts);
  if (sig < 0) return std::nullopt;
  return sig;
}

}  // namespace stipple::daemon
