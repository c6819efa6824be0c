#include "daemon/endpoints.hpp"

#include <unistd.h>

#include <cstdlib>
#include <system_error>

namespace stipple::daemon {
namespace fs = std::filesystem;
namespace {

bool usable_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  return fs::is_directory(dir, ec) && ::access(dir.c_str(), W_OK | X_OK) == 0;
}

}  // namespace

fs::path runtime_dir() {
  if (const char* env = std::getenv("RUNTIME_DIRECTORY"); env && *env) {
    const std::string first = std::string(env).substr(0, std::string(env).find(':'));
    if (usable_dir(first)) return first;
  }
  if (usable_dir("/run/stipple")) return "/run/stipple";
  if (const char* xdg = std::getenv("XDG_RUNTIME_DIR"); xdg && *xdg && usable_dir(fs::path(xdg) / "stipple"))
    return fs::path(xdg) / "stipple";
  const fs::path tmp = fs::path("/tmp") / ("stipple-" + std::to_string(::getuid()));
  usable_dir(tmp);
  std::error_code ec;
  fs::permissions(tmp, fs::perms::owner_all, ec);  // others may not reach our sockets
  return tmp;
}

std::string default_control_endpoint(const std::string& rig) {
  return "ipc://" + (runtime_dir() / (rig + ".control")).string();
}

bool is_local_endpoint(const std::string& endpoint) {
  if (endpoint.starts_with("ipc://") || endpoint.starts_with("inproc://")) return true;
  if (!endpoint.starts_with("tcp://")) return false;
  std::string host = endpoint.substr(6);
  // A ZeroMQ tcp endpoint may name the source first ("tcp://src;dst"); binds do not.
  if (const auto colon = host.rfind(':'); colon != std::string::npos) host = host.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  return host == "localhost" || host == "lo" || host == "::1" || host.starts_with("127.");
}

}  // namespace stipple::daemon
