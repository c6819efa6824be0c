#pragma once
// Where stippled's sockets go: the runtime directory for ipc:// sockets, the default
// control endpoint, and what counts as a local (loopback or ipc) endpoint.
#include <filesystem>
#include <string>

namespace stipple::daemon {

// $RUNTIME_DIRECTORY (systemd's RuntimeDirectory=; its first entry), else /run/stipple,
// else $XDG_RUNTIME_DIR/stipple, else /tmp/stipple-<uid>: the first that exists or can
// be created and is writable.
std::filesystem::path runtime_dir();

// ipc://<runtime dir>/<rig>.control
std::string default_control_endpoint(const std::string& rig);

// True for ipc://, inproc:// and tcp:// on a loopback address (127.0.0.0/8, ::1,
// localhost) or the loopback interface "lo". tcp://*:PORT and other hosts are remote.
bool is_local_endpoint(const std::string& endpoint);

}  // namespace stipple::daemon
