// stipple keygen NAME [-o DIR] [--force]: a CURVE key pair for stippled or a client.
#include <fmt/format.h>
#include <zmq.h>

#include <filesystem>
#include <iostream>
#include <memory>

#include "common/types/error.hpp"
#include "common/wire/curve_keys.hpp"
#include "tools/commands.hpp"

namespace stipple::tools {
namespace {

struct KeygenOptions {
  std::string name;
  std::filesystem::path dir = ".";
  bool force = false;
};

int run_keygen(const KeygenOptions& o) {
  if (o.name.empty() || o.name.find('/') != std::string::npos)
    throw InputError("keygen NAME", "must be a plain file name (no '/'), got \"" + o.name + "\"");
  std::error_code ec;
  std::filesystem::create_directories(o.dir, ec);
  if (!std::filesystem::is_directory(o.dir)) throw InputError(o.dir.string(), "not a directory");
  char pub[41] = {}, sec[41] = {};
  if (zmq_curve_keypair(pub, sec) != 0)
    throw std::runtime_error(std::string("zmq_curve_keypair failed (libzmq without CURVE?): ") +
                             zmq_strerror(zmq_errno()));
  wire::write_curve_keypair(o.dir, o.name, {pub, sec}, o.force);
  std::cout << fmt::format("{}\n{}\npublic key {}\n", (o.dir / (o.name + ".key")).string(),
                           (o.dir / (o.name + ".key_secret")).string(), pub);
  return 0;
}

}  // namespace

void add_keygen_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<KeygenOptions>();
  CLI::App* cmd = app.add_subcommand(
      "keygen",
      "make a CURVE key pair: DIR/NAME.key (public, 0644) and DIR/NAME.key_secret (secret, 0600), ZeroMQ "
      "certificates (pyzmq's zmq.auth.load_certificate reads them)");
  cmd->footer(
      "stippled: set publish.curve.secret_key (and control.curve.secret_key) to the server's NAME.key_secret, and\n"
      "authorized_keys to a file or directory of the clients' NAME.key files (the allow-list).\n"
      "Clients: use their own NAME.key_secret and the server's public key (NAME.key).\n"
      "Example: stipple keygen server -o /etc/stipple/curve; stipple keygen scanner-ui -o keys");
  cmd->add_option("name", o->name, "base name of the two files")->required();
  cmd->add_option("-o,--dir", o->dir, "directory to write them to (created)")->capture_default_str();
  cmd->add_flag("--force", o->force, "replace existing files");
  cmd->callback([o, &exit_code] { exit_code = run_keygen(*o); });
}

}  // namespace stipple::tools
