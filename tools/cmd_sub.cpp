// stipple sub ENDPOINT... -o DIR [--count K]: subscribe and write one PLY per cloud.
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <zmq.hpp>

#include "common/types/error.hpp"
#include "common/wire/curve_keys.hpp"
#include "common/wire/samples_message.hpp"
#include "tools/commands.hpp"
#include "tools/ply.hpp"

namespace stipple::tools {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) {
  g_stop = true;
}

struct SubOptions {
  std::vector<std::string> endpoints;
  std::string out_dir;
  uint64_t count = 0;
  double timeout_s = 0;
  bool quiet = false;
  std::string curve_key;     // the client's secret certificate (stipple keygen NAME: NAME.key_secret)
  std::string curve_server;  // the server's public certificate or key file
};

int run_sub(const SubOptions& o) {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  if (!o.out_dir.empty()) std::filesystem::create_directories(o.out_dir);
  zmq::context_t ctx(1);
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::subscribe, std::string(wire::kSamplesTopicPrefix));
  if (!o.curve_key.empty()) {
    // A CURVE client: stippled lets it in only if its public key is on the allow-list;
    // otherwise the handshake fails and nothing ever arrives (see --timeout).
    const wire::CurveKeyPair client = wire::read_curve_secret(o.curve_key);
    sub.set(zmq::sockopt::curve_serverkey, wire::read_curve_public(o.curve_server));
    sub.set(zmq::sockopt::curve_publickey, client.public_key);
    sub.set(zmq::sockopt::curve_secretkey, client.secret_key);
  }
  for (const auto& ep : o.endpoints) {
    try {
      sub.connect(ep);
    } catch (const zmq::error_t& e) {
      throw InputError("endpoint \"" + ep + "\"", std::string("cannot connect: ") + e.what());
    }
  }
  uint64_t received = 0, bad = 0;
  std::map<std::string, uint64_t> next_seq, lost;      // per rig: seq gaps are drops on the way
  auto last_cloud = std::chrono::steady_clock::now();  // --timeout counts from here
  while (!g_stop && (o.count == 0 || received < o.count)) {
    zmq::pollitem_t item{sub.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(200));
    if (!(item.revents & ZMQ_POLLIN)) {
      if (o.timeout_s > 0 &&
          std::chrono::steady_clock::now() - last_cloud > std::chrono::duration<double>(o.timeout_s)) {
        std::cerr << fmt::format("stipple sub: no cloud for {} s; {} received, exiting\n", o.timeout_s, received);
        return 1;
      }
      continue;
    }
    std::vector<zmq::message_t> parts;
    zmq::message_t part;
    do {
      if (!sub.recv(part, zmq::recv_flags::none)) break;
      parts.push_back(std::move(part));
    } while (sub.get(zmq::sockopt::rcvmore));
    if (parts.size() != 3) {
      ++bad;
      std::cerr << fmt::format("stipple sub: skipping a message of {} frames (expected 3)\n", parts.size());
      continue;
    }
    wire::DecodedSamples d;
    try {
      d = wire::decode_samples(parts[0].to_string_view(), parts[1].to_string_view(), parts[2].to_string_view());
    } catch (const InputError& e) {
      ++bad;
      std::cerr << "stipple sub: skipping a bad message: " << e.what() << "\n";
      continue;
    }
    const auto& h = d.header;
    if (auto it = next_seq.find(h.rig); it != next_seq.end() && h.seq > it->second) lost[h.rig] += h.seq - it->second;
    next_seq[h.rig] = h.seq + 1;
    ++received;
    last_cloud = std::chrono::steady_clock::now();
    std::string file;
    if (!o.out_dir.empty()) {
      const auto dir = std::filesystem::path(o.out_dir) / h.rig;
      std::filesystem::create_directories(dir);
      file = (dir / fmt::format("{:06d}.ply", h.capture_id)).string();
      std::vector<std::string> comments = {
          fmt::format("stipple rig {} capture {} seq {} mode {} budget {}", h.rig, h.capture_id, h.seq, h.mode,
                      h.budget),
          fmt::format("calibration {} clock {} timestamp_ns {}", h.calibration_id, to_string(h.clock), h.timestamp_ns)};
      bool normals = false;
      for (const auto& s : d.samples) normals |= s.nx != 0 || s.ny != 0 || s.nz != 0;
      if (!normals && !d.samples.empty())
        comments.emplace_back("normals are zero: not computed by this stippled version");
      write_ply(file, d.samples, comments);
    }
    if (!o.quiet) {
      float zmin = 0, zmax = 0;
      for (size_t i = 0; i < d.samples.size(); ++i) {
        const float z = d.samples[i].z;  // a copy: Sample is packed, no references to members
        zmin = i ? std::min(zmin, z) : z;
        zmax = i ? std::max(zmax, z) : z;
      }
      std::string flags;
      if (h.flags.budget_clamped) flags += " budget_clamped";
      if (h.flags.below_budget) flags += " below_budget";
      if (h.flags.empty_surface) flags += " empty_surface";
      if (h.flags.no_dart_fits) flags += " no_dart_fits";
      const double latency_ms = static_cast<double>(now_ns(CLOCK_REALTIME) - h.publish_time_ns) / 1e6;
      std::cout << fmt::format("{} seq {} capture {}: {}/{} samples ({}), z {:.3f}..{:.3f} m, transit {:.1f} ms{}{}{}",
                               h.rig, h.seq, h.capture_id, h.count, h.budget, h.mode, zmin, zmax, latency_ms,
                               flags.empty() ? "" : ", flags:" + flags,
                               lost[h.rig] ? fmt::format(", {} lost", lost[h.rig]) : "",
                               file.empty() ? "" : " -> " + file)
                << std::endl;
    }
  }
  if (bad) std::cerr << fmt::format("stipple sub: {} bad messages skipped\n", bad);
  return 0;
}

}  // namespace

void add_sub_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<SubOptions>();
  CLI::App* cmd = app.add_subcommand("sub", "subscribe to stippled and write one binary PLY per cloud");
  cmd->add_option("endpoints", o->endpoints, "ZeroMQ endpoints to connect to (several: one per rig)")->required();
  cmd->add_option("-o,--out", o->out_dir, "output directory (a subdirectory per rig); none: print only");
  cmd->add_option("--count", o->count, "exit after this many clouds (0: until SIGINT)");
  cmd->add_option("--timeout", o->timeout_s,
                  "exit 1 if no cloud arrives for this many seconds (at the start or between clouds; 0: wait forever)");
  cmd->add_flag("-q,--quiet", o->quiet, "no line per cloud");
  auto* key = cmd->add_option("--curve-key", o->curve_key,
                              "CURVE: this client's secret certificate (stipple keygen NAME writes NAME.key_secret); "
                              "its public key must be on stippled's allow-list");
  auto* server = cmd->add_option("--server-key", o->curve_server,
                                 "CURVE: stippled's public certificate (the server's NAME.key) or key file");
  key->needs(server);
  server->needs(key);
  key->check(CLI::ExistingFile);
  server->check(CLI::ExistingFile);
  cmd->callback([o, &exit_code] { exit_code = run_sub(*o); });
}

}  // namespace stipple::tools
