// stippled as a service, with real processes and sockets: signals, reloads, every
// control command (good and bad), live settings, slow and late subscribers, status,
// CURVE with a ZAP allow-list.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <set>

#include "common/wire/calibration_message.hpp"
#include "common/wire/curve_keys.hpp"
#include "common/wire/samples_message.hpp"
#include "common/wire/status_message.hpp"
#include "tests/daemon/harness.hpp"

namespace stipple::test {
namespace {

namespace fs = std::filesystem;
constexpr size_t kRecordBytes = 37;

struct Cloud {
  wire::DecodedSamples decoded;
  size_t payload_bytes = 0;
};

// The next samples message (other topics skipped), or nullopt after `timeout`.
std::optional<Cloud> next_cloud(zmq::socket_t& sub, std::chrono::milliseconds timeout = 30s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
    auto parts = recv_parts(sub, std::max(left, 1ms));
    if (!parts) return std::nullopt;
    if (!(*parts)[0].starts_with(wire::kSamplesTopicPrefix)) continue;
    EXPECT_EQ(parts->size(), 3u);
    if (parts->size() != 3) return std::nullopt;
    Cloud c{wire::decode_samples((*parts)[0], (*parts)[1], (*parts)[2]), (*parts)[2].size()};
    return c;
  }
  return std::nullopt;
}

// Polls `stats` until a pipeline thread is inside a stage: a capture is in flight.
bool wait_capture_in_flight(Daemon& d) {
  const auto end = std::chrono::steady_clock::now() + 60s;
  while (std::chrono::steady_clock::now() < end) {
    const Json s = d.stats();
    if (s.is_object() && s["runner"]["counters"]["processed"].get<uint64_t>() > 0)
      for (const auto& t : s["runner"]["threads"])
        if (t["busy"].get<bool>() && t["name"] != "sink") return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

// ---------------------------------------------------------------- signals

class Signals : public ::testing::TestWithParam<int> {};

TEST_P(Signals, ExitZeroWithinTwoSecondsMidCapture) {
  TempDir tmp;
  Json config = base_config(tmp);
  config["sampler"]["budget"] = 20000;  // a long sampling pass to interrupt
  Daemon d(tmp, config);
  d.wait_up();
  ASSERT_TRUE(wait_capture_in_flight(d)) << d.log();
  const auto t0 = std::chrono::steady_clock::now();
  const int code = d.stop(GetParam(), 5s);
  const auto took = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(code, 0) << d.log();
  EXPECT_LT(took, 2s) << "took " << std::chrono::duration_cast<std::chrono::milliseconds>(took).count() << " ms\n"
                      << d.log();
  EXPECT_NE(d.log().find(GetParam() == SIGINT ? "SIGINT: stopping" : "SIGTERM: stopping"), std::string::npos);
  // The totals, or (past the stop deadline on a loaded machine) the abandoned capture.
  EXPECT_TRUE(d.log().find("published") != std::string::npos) << d.log();
}

INSTANTIATE_TEST_SUITE_P(Service, Signals, ::testing::Values(SIGTERM, SIGINT), [](const auto& param_info) {
  return std::string(param_info.param == SIGINT ? "SIGINT" : "SIGTERM");
});

// ---------------------------------------------------------------- reload

TEST(ServiceReload, SighupAppliesAGoodConfig) {
  TempDir tmp;
  Json config = base_config(tmp);
  Daemon d(tmp, config);
  d.wait_up();
  auto sub = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  auto first = next_cloud(sub);
  ASSERT_TRUE(first) << d.log();
  EXPECT_EQ(first->decoded.header.budget, 1500u);

  config["sampler"]["budget"] = 900;
  d.write_config(config);
  const size_t mark = d.log().size();
  d.process().signal(SIGHUP);
  ASSERT_TRUE(d.wait_log("reload of", 30s, mark)) << d.log();
  EXPECT_NE(d.log().find("applied /sampler", mark), std::string::npos) << d.log();
  bool seen = false;
  for (int k = 0; k < 20 && !seen; ++k) {
    auto c = next_cloud(sub);
    ASSERT_TRUE(c) << d.log();
    seen = c->decoded.header.budget == 900;
  }
  EXPECT_TRUE(seen) << "no cloud with the reloaded budget";
  const Json st = d.stats();
  EXPECT_EQ(st["reloads"]["ok"], 1);
  EXPECT_EQ(st["sampler"]["budget"], 900);
  EXPECT_EQ(d.stop(), 0) << d.log();
}

TEST(ServiceReload, SighupRefusesBadConfigsAndKeepsTheOldOne) {
  TempDir tmp;
  const Json good = base_config(tmp);
  Daemon d(tmp, good);
  d.wait_up();
  auto sub = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  ASSERT_TRUE(next_cloud(sub)) << d.log();

  struct Bad {
    std::string text;    // the new config file
    std::string reason;  // what the log must name
  };
  Json bad_value = good, unknown_key = good, bad_path = good;
  bad_value["sampler"]["budget"] = 0;
  unknown_key["sampler"]["bogus_key"] = 1;
  bad_path["replay"]["path"] = (tmp / "no-such-capture").string();
  const std::vector<Bad> bads = {{bad_value.dump(), "/sampler/budget"},
                                 {unknown_key.dump(), "bogus_key"},
                                 {bad_path.dump(), "no-such-capture"},
                                 {"{\"rig\": \"svc\",", "stippled.json"}};
  int refused = 0;
  for (const Bad& bad : bads) {
    SCOPED_TRACE(bad.reason);
    write_text(tmp / "stippled.json", bad.text);
    const size_t mark = d.log().size();
    d.process().signal(SIGHUP);
    ASSERT_TRUE(d.wait_log("reload refused", 30s, mark)) << d.log().substr(mark);
    const std::string l = d.log().substr(mark);
    const size_t line = l.find("reload refused");
    EXPECT_NE(l.find(bad.reason, line), std::string::npos) << l;
    ++refused;
    // The old config keeps running: clouds of the old budget, control answers.
    ASSERT_TRUE(d.process().running()) << d.log();
    auto c = next_cloud(sub);
    ASSERT_TRUE(c) << d.log();
    EXPECT_EQ(c->decoded.header.budget, 1500u);
    const Json st = d.stats();
    EXPECT_EQ(st["reloads"]["refused"], refused);
    EXPECT_EQ(st["reloads"]["ok"], 0);
    EXPECT_EQ(st["sampler"]["budget"], 1500);
  }
  EXPECT_EQ(d.stop(), 0) << d.log();
}

// ---------------------------------------------------------------- control

TEST(ServiceControl, StatusAndStatsAnswer) {
  TempDir tmp;
  Daemon d(tmp, base_config(tmp));
  d.wait_up();
  const Json status = d.request({{"cmd", "status"}});
  ASSERT_TRUE(status["ok"].get<bool>()) << status.dump();
  // The body is the status message's: it decodes with the wire codec.
  const wire::StatusReport s = wire::decode_status("stipple/status/svc", status["status"].dump());
  EXPECT_EQ(s.rig, "svc");
  EXPECT_EQ(s.sampler.budget, 1500u);
  EXPECT_EQ(s.cameras.size(), 2u);

  const Json stats = d.request({{"cmd", "stats"}});
  ASSERT_TRUE(stats["ok"].get<bool>()) << stats.dump();
  const Json& st = stats["stats"];
  for (const char* key : {"rig", "uptime_s", "config", "endpoints", "rss_bytes", "publisher", "reloads", "runner",
                          "counters", "sampler", "cameras"})
    EXPECT_TRUE(st.contains(key)) << key << " missing from " << st.dump();
  EXPECT_EQ(st["endpoints"]["publish"], d.publish());
  EXPECT_EQ(st["endpoints"]["control"], d.control_endpoint());
  EXPECT_GT(st["rss_bytes"].get<uint64_t>(), 0u);
  EXPECT_EQ(st["runner"]["queues"].size(), 3u);
  EXPECT_EQ(d.stop(), 0) << d.log();
}

TEST(ServiceControl, SetChangesEachLiveSetting) {
  TempDir tmp;
  Daemon d(tmp, base_config(tmp));
  d.wait_up();
  struct Case {
    Json request;
    std::string where;  // JSON pointer into the reply where the value shows
    Json expect;
  };
  const std::vector<Case> cases = {
      {{{"cmd", "set"}, {"budget", 1234}}, "/sampler/budget", 1234},
      {{{"cmd", "set"}, {"mode", "naive2d"}}, "/sampler/mode", "naive2d"},
      {{{"cmd", "set"}, {"mode", "fast"}}, "/sampler/mode", "fast"},
      {{{"cmd", "set"}, {"seed", 99}}, "/sampler/seed", 99},
      {{{"cmd", "set"}, {"uniform", true}}, "/sampler/uniform", true},
      {{{"cmd", "set"}, {"progressive", true}}, "/sampler/progressive", true},
      {{{"cmd", "set"}, {"level", 4}}, "/sampler/level", 4},
      {{{"cmd", "set"}, {"spatial_resolution_m", 0.002}}, "/sampler/spatial_resolution_m", 0.002},
      {{{"cmd", "set"}, {"c_sharp", -7.5}}, "/sampler/c_sharp", -7.5},
      {{{"cmd", "set"}, {"c_smooth", -5.5}}, "/sampler/c_smooth", -5.5},
      {{{"cmd", "set"}, {"send_hwm", 4}}, "/send_hwm", 4},
      {{{"cmd", "set"}, {"log_level", "debug"}}, "/log_level", "debug"},
      {{{"cmd", "set"}, {"budget", 800}, {"seed", 7}}, "/sampler/seed", 7},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.request.dump());
    const Json reply = d.request(c.request);
    ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump();
    EXPECT_EQ(reply[Json::json_pointer(c.where)], c.expect) << reply.dump();
    EXPECT_TRUE(reply.contains("from_seq"));
    // Stats report the running settings.
    if (c.where.starts_with("/sampler")) {
      EXPECT_EQ(d.stats()[Json::json_pointer(c.where)], c.expect);
    }
  }
  const Json st = d.stats();
  EXPECT_EQ(st["sampler"]["budget"], 800);
  const Json status = d.request({{"cmd", "status"}});
  EXPECT_EQ(status["status"]["sampler"]["budget"], 800);
  EXPECT_EQ(status["status"]["sampler"]["seed"], 7);
  EXPECT_TRUE(d.wait_log("set: sampler")) << d.log();
  EXPECT_EQ(d.stop(), 0) << d.log();
}

TEST(ServiceControl, BadRequestsGetAnErrorNamingThemAndChangeNothing) {
  TempDir tmp;
  Daemon d(tmp, base_config(tmp));
  d.wait_up();
  struct Case {
    std::string request;
    std::vector<std::string> named;  // in the error text
  };
  const std::vector<Case> cases = {
      {R"({"cmd": "frobnicate"})", {"unknown command", "frobnicate"}},
      {R"({"cmd": "set", "bogus_key": 1})", {"bogus_key"}},
      {R"({"cmd": "set", "budget": 5, "bogus_key": 1})", {"bogus_key"}},
      {R"({"cmd": "set", "budget": 0})", {"budget", "0"}},
      {R"({"cmd": "set", "budget": "many"})", {"budget"}},
      {R"({"cmd": "set", "mode": "wild"})", {"mode", "wild"}},
      {R"({"cmd": "set", "seed": -1})", {"seed"}},
      {R"({"cmd": "set", "uniform": 3})", {"uniform"}},
      {R"({"cmd": "set", "send_hwm": 0})", {"send_hwm"}},
      {R"({"cmd": "set", "log_level": "loud"})", {"log_level", "loud"}},
      {R"({"cmd": "set"})", {"nothing to set"}},
      {R"({"cmd": "status", "verbose": true})", {"verbose"}},
      {R"({"cmd": "stats", "x": 1})", {"x"}},
      {R"({"cmd": "reload", "file": "/etc/passwd"})", {"file"}},
      {R"({"cmd": 5})", {"cmd"}},
      {R"({"command": "status"})", {"cmd"}},
      {R"([1, 2])", {"not a JSON object"}},
      {R"(status please)", {"not a JSON object"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.request);
    const auto reply = d.request_raw(c.request);
    ASSERT_TRUE(reply) << "no reply\n" << d.log();
    EXPECT_FALSE((*reply)["ok"].get<bool>()) << reply->dump();
    ASSERT_TRUE((*reply)["error"].is_string()) << reply->dump();
    const std::string error = (*reply)["error"];
    for (const auto& n : c.named) EXPECT_NE(error.find(n), std::string::npos) << error;
    ASSERT_TRUE(d.process().running()) << d.log();
  }
  // A multipart request.
  {
    zmq::socket_t req(d.context(), zmq::socket_type::req);
    req.set(zmq::sockopt::linger, 0);
    req.connect(d.control_endpoint());
    req.send(zmq::buffer(std::string(R"({"cmd": "status"})")), zmq::send_flags::sndmore);
    req.send(zmq::buffer(std::string("extra")), zmq::send_flags::none);
    const auto parts = recv_parts(req, 20s);
    ASSERT_TRUE(parts);
    const Json reply = Json::parse(parts->front());
    EXPECT_FALSE(reply["ok"].get<bool>());
    EXPECT_NE(reply["error"].get<std::string>().find("2 frames"), std::string::npos) << reply.dump();
  }
  // Nothing changed, and the daemon still serves.
  const Json st = d.stats();
  EXPECT_EQ(st["sampler"]["budget"], 1500);
  EXPECT_EQ(st["sampler"]["mode"], "fast");
  auto sub = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  auto c = next_cloud(sub);
  ASSERT_TRUE(c) << d.log();
  EXPECT_EQ(c->decoded.header.budget, 1500u);
  EXPECT_EQ(d.stop(), 0) << d.log();
}

TEST(ServiceControl, ReloadCommandAppliesOrRefuses) {
  TempDir tmp;
  Json config = base_config(tmp);
  Daemon d(tmp, config);
  d.wait_up();
  config["sampler"]["seed"] = 42;
  config["publish"]["send_hwm"] = 16;
  d.write_config(config);
  Json reply = d.request({{"cmd", "reload"}}, 60s);
  ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump() << "\n" << d.log();
  const auto applied = reply["applied"].get<std::vector<std::string>>();
  EXPECT_NE(std::find(applied.begin(), applied.end(), "/sampler"), applied.end()) << reply.dump();
  EXPECT_NE(std::find(applied.begin(), applied.end(), "/publish/send_hwm"), applied.end()) << reply.dump();
  EXPECT_FALSE(reply["rig_restarted"].get<bool>());
  EXPECT_EQ(d.stats()["sampler"]["seed"], 42);

  // A key that needs a restart is reported, not applied.
  Json restart = config;
  restart["publish"]["endpoint"] = "ipc://" + (tmp / "elsewhere").string();
  d.write_config(restart);
  reply = d.request({{"cmd", "reload"}}, 60s);
  ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump();
  EXPECT_EQ(reply["ignored"], Json::array({"/publish/endpoint"})) << reply.dump();
  EXPECT_EQ(d.stats()["endpoints"]["publish"], d.publish());

  // A rig key reopens the rig.
  Json rig = config;
  rig["match"] = {{"block_size", 7}};
  d.write_config(rig);
  reply = d.request({{"cmd", "reload"}}, 60s);
  ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump();
  EXPECT_TRUE(reply["rig_restarted"].get<bool>()) << reply.dump();

  Json bad = rig;
  bad["sampler"]["mode"] = "wild";
  d.write_config(bad);
  reply = d.request({{"cmd", "reload"}}, 60s);
  EXPECT_FALSE(reply["ok"].get<bool>()) << reply.dump();
  EXPECT_NE(reply["error"].get<std::string>().find("/sampler/mode"), std::string::npos) << reply.dump();
  EXPECT_EQ(d.stats()["sampler"]["mode"], "fast");
  EXPECT_EQ(d.stats()["reloads"]["refused"], 1);
  auto sub = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  ASSERT_TRUE(next_cloud(sub)) << d.log();
  EXPECT_EQ(d.stop(), 0) << d.log();
}

// A live budget change holds from the `from_seq` the reply names: that cloud and every
// later one carries exactly the new number of records.
TEST(ServiceControl, LiveBudgetChangeTakesEffectOnTheNextCloud) {
  TempDir tmp;
  Daemon d(tmp, base_config(tmp));
  d.wait_up();
  auto sub = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  auto c = next_cloud(sub);
  ASSERT_TRUE(c) << d.log();
  EXPECT_EQ(c->decoded.samples.size(), 1500u);

  for (const uint64_t budget : {700u, 2100u}) {
    SCOPED_TRACE(budget);
    const Json reply = d.request({{"cmd", "set"}, {"budget", budget}});
    ASSERT_TRUE(reply["ok"].get<bool>()) << reply.dump();
    const uint64_t from = reply["from_seq"];
    int after = 0;
    while (after < 2) {
      c = next_cloud(sub);
      ASSERT_TRUE(c) << d.log();
      const auto& h = c->decoded.header;
      if (h.seq < from) continue;  // published before the change
      EXPECT_EQ(h.budget, budget) << "seq " << h.seq << " from " << from;
      EXPECT_EQ(h.count, budget);
      EXPECT_EQ(c->decoded.samples.size(), budget);
      EXPECT_EQ(c->payload_bytes, budget * kRecordBytes);
      if (!after) {
        EXPECT_LE(h.seq, from + 1) << "the change skipped clouds";
      }
      ++after;
    }
  }
  EXPECT_EQ(d.stop(), 0) << d.log();
}

// ---------------------------------------------------------------- subscribers

// A subscriber that connects and never reads: the reading one still gets every cloud,
// the daemon's queues stay within their bounds, its memory does not grow with what the
// stalled one did not take, and it still exits at once.
TEST(ServiceSubscribers, StalledSubscriberStallsNobody) {
  TempDir tmp;
  Json config = base_config(tmp);
  constexpr uint64_t kBudget = 60000;  // 2.2 MB a cloud: a backlog would show in the RSS
  config["sampler"]["budget"] = kBudget;
  config["sampler"]["level"] = 0;
  config["publish"]["endpoint"] = "tcp://127.0.0.1:*";
  config["publish"]["send_hwm"] = 2;
  config["publish"]["linger_ms"] = 500;
  Daemon d(tmp, config);
  d.wait_up();
  const std::string endpoint = d.stats()["endpoints"]["publish"];
  ASSERT_TRUE(endpoint.starts_with("tcp://127.0.0.1:")) << endpoint;

  auto stalled = subscriber(d.context(), endpoint, {""}, [](zmq::socket_t& s) {
    s.set(zmq::sockopt::rcvhwm, 1);
    s.set(zmq::sockopt::rcvbuf, 4096);
  });
  auto reader = subscriber(d.context(), endpoint, {"stipple/samples/"});
  auto first = next_cloud(reader, 60s);
  ASSERT_TRUE(first) << d.log();
  const size_t cloud_bytes = first->payload_bytes;
  ASSERT_GT(cloud_bytes, 1u << 20) << "clouds too small to show a backlog";
  uint64_t last = first->decoded.header.seq;
  for (int k = 0; k < 3; ++k) {  // warm up: the allocator's arenas reach their working size
    auto c = next_cloud(reader, 60s);
    ASSERT_TRUE(c) << d.log();
    last = c->decoded.header.seq;
  }
  const uint64_t rss0 = d.stats()["rss_bytes"];

  constexpr int kClouds = 12;
  int gaps = 0;
  for (int k = 0; k < kClouds; ++k) {
    auto c = next_cloud(reader, 60s);
    ASSERT_TRUE(c) << "the reader stalled at cloud " << k << "\n" << d.log();
    gaps += c->decoded.header.seq != last + 1;
    last = c->decoded.header.seq;
    const Json st = d.stats();
    for (const auto& q : st["runner"]["queues"]) {
      EXPECT_LE(q["depth"].get<uint64_t>(), q["bound"].get<uint64_t>()) << q.dump();
      EXPECT_LE(q["max_depth"].get<uint64_t>(), q["bound"].get<uint64_t>()) << q.dump();
    }
  }
  EXPECT_EQ(gaps, 0) << "the reading subscriber lost clouds";
  const Json st = d.stats();
  EXPECT_GE(st["publisher"]["subscriptions"].get<uint64_t>(), 2u);
  const Json status = d.request({{"cmd", "status"}});
  for (const auto& q : status["status"]["queues"]) EXPECT_LE(q["depth"], q["bound"]) << q.dump();
  // Without a bound the stalled subscriber's share would pile up: kClouds clouds.
  // Not under AddressSanitizer: its quarantine keeps freed memory out of reuse (up to
  // 256 MB), so RSS grows whatever the queues do; the ci phase checks this bound.
  const uint64_t rss1 = st["rss_bytes"];
  const int64_t growth = static_cast<int64_t>(rss1) - static_cast<int64_t>(rss0);
  if (!test::kAddressSanitizer) {
    EXPECT_LT(growth, static_cast<int64_t>(cloud_bytes * kClouds / 2))
        << "RSS " << rss0 << " -> " << rss1 << " over " << kClouds << " clouds of " << cloud_bytes << " bytes";
  }

  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(d.stop(SIGTERM, 5s), 0) << d.log();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s) << "a stalled subscriber delayed exit";
}

// A late subscriber gets the calibration and the status at once, not at the next
// periodic send (here a minute away).
TEST(ServiceSubscribers, LateSubscriberGetsCalibrationAndStatusAtOnce) {
  TempDir tmp;
  Json config = base_config(tmp);
  config["status"] = {{"interval_ms", 60000}};
  Daemon d(tmp, config);
  d.wait_up();
  auto early = subscriber(d.context(), d.publish(), {"stipple/samples/"});
  auto cloud = next_cloud(early);
  ASSERT_TRUE(cloud) << d.log();

  for (int round = 0; round < 2; ++round) {  // every late subscriber, not only the first
    SCOPED_TRACE(round);
    auto late = subscriber(d.context(), d.publish(), {"stipple/calib/", "stipple/status/"});
    bool got_calib = false, got_status = false;
    const auto end = std::chrono::steady_clock::now() + 20s;
    while (!(got_calib && got_status) && std::chrono::steady_clock::now() < end) {
      auto parts = recv_parts(late, 1s);
      if (!parts) continue;
      ASSERT_EQ(parts->size(), 2u);
      if ((*parts)[0] == "stipple/calib/svc") {
        const auto c = wire::decode_calibration((*parts)[0], (*parts)[1]);
        EXPECT_EQ(c.rig, "svc");
        EXPECT_EQ(c.calibration.id, cloud->decoded.header.calibration_id);
        got_calib = true;
      } else if ((*parts)[0] == "stipple/status/svc") {
        const auto s = wire::decode_status((*parts)[0], (*parts)[1]);
        EXPECT_EQ(s.rig, "svc");
        got_status = true;
      } else {
        ADD_FAILURE() << "unexpected topic " << (*parts)[0];
      }
    }
    EXPECT_TRUE(got_calib) << d.log();
    EXPECT_TRUE(got_status) << d.log();
  }
  EXPECT_EQ(d.stop(), 0) << d.log();
}

// ---------------------------------------------------------------- status

TEST(ServiceStatus, PublishedEverySecondWithTheDocumentedFields) {
  TempDir tmp;
  Daemon d(tmp, base_config(tmp));
  d.wait_up();
  auto sub = subscriber(d.context(), d.publish(), {"stipple/status/"});
  std::vector<wire::StatusReport> reports;
  Json last_raw;
  const auto end = std::chrono::steady_clock::now() + 60s;
  while (reports.size() < 5 && std::chrono::steady_clock::now() < end) {
    auto parts = recv_parts(sub, 5s);
    if (!parts) continue;
    ASSERT_EQ(parts->size(), 2u);
    EXPECT_EQ((*parts)[0], "stipple/status/svc");
    reports.push_back(wire::decode_status((*parts)[0], (*parts)[1]));  // checks schema, version, every key
    last_raw = Json::parse((*parts)[1]);
  }
  ASSERT_EQ(reports.size(), 5u) << d.log();
  // The first may be the copy a new subscriber gets; the rest are periodic.
  for (size_t i = 2; i < reports.size(); ++i) {
    EXPECT_EQ(reports[i].seq, reports[i - 1].seq + 1);
    const double dt = static_cast<double>(reports[i].time_ns - reports[i - 1].time_ns) / 1e9;
    // After a late report the next comes half an interval later (service.cpp).
    EXPECT_GE(dt, 0.45) << "status more often than once a second";
    EXPECT_LT(dt, 5.0) << "status far less often than once a second";
  }
  const double mean_dt = static_cast<double>(reports.back().time_ns - reports[1].time_ns) / 1e9 / 3;
  EXPECT_GT(mean_dt, 0.8) << "status more often than once a second";
  const wire::StatusReport& s = reports.back();
  EXPECT_EQ(s.rig, "svc");
  EXPECT_EQ(s.state, "running");
  EXPECT_FALSE(s.stalled);
  EXPECT_FALSE(s.calibration_id.empty());
  EXPECT_GT(s.uptime_s, 0);
  EXPECT_GE(s.since_last_pair_s, 0);
  EXPECT_GT(s.counters.at("published"), 0u);
  for (const char* k : {"pairs", "dropped", "unpaired_left", "unpaired_right", "failed", "published"})
    EXPECT_TRUE(s.counters.contains(k)) << k;
  std::set<std::string> queues;
  for (const auto& q : s.queues) {
    queues.insert(q.name);
    EXPECT_LE(q.depth, q.bound);
  }
  EXPECT_EQ(queues, (std::set<std::string>{"input", "surfaces", "clouds"}));
  ASSERT_EQ(s.cameras.size(), 2u);
  EXPECT_EQ(s.cameras[0].side, "left");
  EXPECT_EQ(s.cameras[1].side, "right");
  EXPECT_GT(s.cameras[0].counters.at("delivered"), 0u);
  EXPECT_GT(s.latency_ms.count, 0u);
  EXPECT_GT(s.latency_ms.p99, 0);
  EXPECT_GE(s.latency_ms.p99, s.latency_ms.p50);
  EXPECT_EQ(s.sampler.budget, 1500u);
  EXPECT_EQ(s.sampler.mode, "fast");
  for (const char* k : {"schema", "schema_version", "fps", "input_fps", "latency_ms", "stages_ms", "queues", "counters",
                        "cameras", "stalled", "state"})
    EXPECT_TRUE(last_raw.contains(k)) << k << " missing: " << last_raw.dump();
  EXPECT_EQ(d.stop(), 0) << d.log();
}

// ---------------------------------------------------------------- CURVE

struct Keys {
  std::string public_key, secret_key;
};

Keys keygen(const fs::path& dir, const std::string& name) {
  std::string out, err;
  EXPECT_EQ(run(kStipple, {"keygen", name, "-o", dir.string()}, &out, &err), 0) << err;
  const auto pair = wire::read_curve_secret(dir / (name + ".key_secret"));
  EXPECT_EQ(wire::read_curve_public(dir / (name + ".key")), pair.public_key);
  return {pair.public_key, pair.secret_key};
}

void curve_client(zmq::socket_t& s, const Keys& client, const std::string& server_public) {
  s.set(zmq::sockopt::curve_serverkey, server_public);
  s.set(zmq::sockopt::curve_publickey, client.public_key);
  s.set(zmq::sockopt::curve_secretkey, client.secret_key);
}

TEST(ServiceCurve, AnAllowedKeyReceivesAnUnknownKeyNothing) {
  TempDir tmp;
  const fs::path keys = tmp / "keys", allowed = tmp / "allowed";
  fs::create_directories(allowed);
  const Keys server = keygen(keys, "server"), client = keygen(keys, "client"), stranger = keygen(keys, "stranger");
  fs::copy_file(keys / "client.key", allowed / "client.key");
  Json config = base_config(tmp);
  const Json curve = {{"secret_key", (keys / "server.key_secret").string()}, {"authorized_keys", allowed.string()}};
  config["publish"]["curve"] = curve;
  config["control"]["curve"] = curve;
  Daemon d(tmp, config);
  ASSERT_TRUE(d.wait_log("with CURVE", 60s)) << d.log();

  // The control socket: the allowed client is answered, the stranger and a plain client not.
  const auto with = [&](const Keys& k) { return [&, k](zmq::socket_t& s) { curve_client(s, k, server.public_key); }; };
  const auto reply = d.request_raw(R"({"cmd": "stats"})", 60s, with(client));
  ASSERT_TRUE(reply) << d.log();
  ASSERT_TRUE((*reply)["ok"].get<bool>()) << reply->dump();
  EXPECT_GE((*reply)["stats"]["zap"]["accepted"].get<uint64_t>(), 1u);
  EXPECT_FALSE(d.request_raw(R"({"cmd": "status"})", 3s, with(stranger))) << "a stranger was answered";
  EXPECT_FALSE(d.request_raw(R"({"cmd": "status"})", 3s)) << "a client without CURVE was answered";

  auto good = subscriber(d.context(), d.publish(), {""}, with(client));
  auto bad = subscriber(d.context(), d.publish(), {""}, with(stranger));
  auto plain = subscriber(d.context(), d.publish(), {""});
  for (int k = 0; k < 2; ++k) {
    auto c = next_cloud(good, 60s);
    ASSERT_TRUE(c) << "the allowed key got no cloud\n" << d.log();
    EXPECT_EQ(c->decoded.samples.size(), 1500u);
  }
  EXPECT_FALSE(recv_parts(bad, 2s)) << "the unknown key received a message";
  EXPECT_FALSE(recv_parts(plain, 100ms)) << "a client without CURVE received a message";
  // stipple sub as a CURVE client: the allowed key writes clouds, the stranger times out.
  std::string out, err;
  EXPECT_EQ(run(kStipple,
                {"sub", d.publish(), "--count", "1", "--timeout", "60", "--curve-key",
                 (keys / "client.key_secret").string(), "--server-key", (keys / "server.key").string()},
                &out, &err),
            0)
      << out << err;
  EXPECT_NE(out.find("1500/1500 samples"), std::string::npos) << out;
  EXPECT_EQ(run(kStipple,
                {"sub", d.publish(), "--count", "1", "--timeout", "3", "--curve-key",
                 (keys / "stranger.key_secret").string(), "--server-key", (keys / "server.key").string()},
                &out, &err),
            1)
      << out << err;
  EXPECT_NE(err.find("no cloud for 3 s"), std::string::npos) << err;
  EXPECT_NE(run(kStipple, {"sub", d.publish(), "--curve-key", (keys / "client.key_secret").string()}, &out, &err), 0);
  EXPECT_NE(err.find("server-key"), std::string::npos) << err;
  const auto after = d.request_raw(R"({"cmd": "stats"})", 30s, with(client));
  ASSERT_TRUE(after);
  EXPECT_GE((*after)["stats"]["zap"]["refused"].get<uint64_t>(), 2u) << after->dump();
  EXPECT_NE(d.log().find("public key not in the allow-list (client key " + stranger.public_key), std::string::npos)
      << d.log();
  EXPECT_EQ(d.stop(), 0) << d.log();
}

TEST(ServiceCurve, KeygenWritesCertificatesAndRefusesToOverwrite) {
  TempDir tmp;
  const Keys k = keygen(tmp.path(), "rig1");
  EXPECT_TRUE(wire::is_z85_key(k.public_key));
  EXPECT_TRUE(wire::is_z85_key(k.secret_key));
  EXPECT_NE(k.public_key, k.secret_key);
  struct stat st {};
  ASSERT_EQ(::stat((tmp / "rig1.key_secret").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  ASSERT_EQ(::stat((tmp / "rig1.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);
  // The secret key's public half really is its public key.
  char derived[41] = {};
  ASSERT_EQ(zmq_curve_public(derived, k.secret_key.c_str()), 0);
  EXPECT_EQ(std::string(derived), k.public_key);

  std::string out, err;
  EXPECT_EQ(run(kStipple, {"keygen", "rig1", "-o", tmp.path().string()}, &out, &err), 2);
  EXPECT_NE(err.find("exists"), std::string::npos) << err;
  EXPECT_EQ(wire::read_curve_secret(tmp / "rig1.key_secret").secret_key, k.secret_key);
  EXPECT_EQ(run(kStipple, {"keygen", "rig1", "-o", tmp.path().string(), "--force"}, &out, &err), 0) << err;
  EXPECT_NE(wire::read_curve_secret(tmp / "rig1.key_secret").secret_key, k.secret_key);

  EXPECT_EQ(run(kStipple, {"--help"}, &out, &err), 0);
  EXPECT_NE(out.find("keygen"), std::string::npos) << out;
  EXPECT_EQ(run(kStipple, {"keygen", "--help"}, &out, &err), 0);
  EXPECT_NE(out.find("key_secret"), std::string::npos) << out;

  // pyzmq reads them as its own certificates.
  if (run("/usr/bin/python3", {"-c", "import zmq.auth"}) == 0) {
    EXPECT_EQ(run("/usr/bin/python3",
                  {"-c", "import sys, zmq.auth; p, s = zmq.auth.load_certificate(sys.argv[1]); print(p.decode())",
                   (tmp / "rig1.key_secret").string()},
                  &out, &err),
              0)
        << err;
    EXPECT_NE(out.find(wire::read_curve_public(tmp / "rig1.key")), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace stipple::test
