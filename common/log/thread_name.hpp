#pragma once
// Threads named after their job, as top -H, ps -L and gdb show them: an operator sees
// which part of the daemon uses the CPU.
#include <pthread.h>

#include <string>

namespace stipple {

// Names the calling thread (Linux keeps at most 15 characters).
inline void name_this_thread(const std::string& name) {
  pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
}

}  // namespace stipple
