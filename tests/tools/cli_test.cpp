// Both executables: --help, --version, and one-line errors with exit code 2.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "tests/support/test_support.hpp"

namespace stipple {
namespace {

const std::string kStippled = STIPPLE_STIPPLED;
const std::string kStipple = STIPPLE_STIPPLE;

TEST(Cli, HelpAndVersion) {
  std::string out;
  EXPECT_EQ(test::run(kStippled, {"--help"}, &out), 0);
  EXPECT_NE(out.find("--config"), std::string::npos);
  EXPECT_NE(out.find("--replay"), std::string::npos);
  EXPECT_EQ(test::run(kStippled, {"--version"}, &out), 0);
  EXPECT_NE(out.find("stippled 0."), std::string::npos);
  EXPECT_EQ(test::run(kStipple, {"--help"}, &out), 0);
  EXPECT_NE(out.find("sub"), std::string::npos);
  EXPECT_NE(out.find("sample"), std::string::npos);
  for (const char* cmd : {"sub", "sample"}) {
    EXPECT_EQ(test::run(kStipple, {cmd, "--help"}, &out), 0) << cmd;
    EXPECT_NE(out.find("--"), std::string::npos) << cmd;
  }
  EXPECT_EQ(test::run(kStipple, {"--version"}, &out), 0);
  EXPECT_NE(out.find("stipple 0."), std::string::npos);
}

TEST(Cli, BadInputExitsTwoWithOneLine) {
  test::TempDir tmp;
  std::string out, err;
  // Missing config.
  EXPECT_EQ(test::run(kStippled, {"--config", (tmp / "none.json").string()}, &out, &err), 2);
  EXPECT_EQ(err, "stippled: " + (tmp / "none.json").string() + ": cannot open config file\n");
  // A bad value.
  test::write_text(tmp / "bad.json", R"({"replay": {"path": "x"}, "sampler": {"budget": -5}})");
  EXPECT_EQ(test::run(kStippled, {"--config", (tmp / "bad.json").string()}, &out, &err), 2);
  EXPECT_EQ(
      err, "stippled: " + (tmp / "bad.json").string() + ": /sampler/budget: expected a non-negative integer, got -5\n");
  // A capture that does not exist: found when the rig opens.
  EXPECT_EQ(test::run(kStippled, {"--replay", (tmp / "nocap").string()}, &out, &err), 2);
  EXPECT_NE(err.find((tmp / "nocap").string() + ": capture directory does not exist"), std::string::npos) << err;
  // Neither --config nor --replay.
  EXPECT_EQ(test::run(kStippled, {}, &out, &err), 2);
  EXPECT_NE(err.find("--config or --replay"), std::string::npos) << err;
  // The tool: unknown subcommand and bad input.
  EXPECT_EQ(test::run(kStipple, {"frobnicate"}, &out, &err), 2);
  EXPECT_EQ(test::run(kStipple, {"sample", (tmp / "nocap").string(), "-n", "10"}, &out, &err), 2);
  EXPECT_EQ(err, "stipple: " + (tmp / "nocap").string() + ": capture directory does not exist\n");
}

// A short run of the daemon bench: the daemon is paused while the matcher runs alone
// and resumed for its turn, every round is reported, and both daemons exit cleanly.
TEST(Cli, BenchDaemonMeasuresInTurns) {
  test::TempDir tmp;
  std::string out, err;
  const auto json = tmp / "bench.json";
  ASSERT_EQ(test::run(kStipple,
                      {"bench", "--daemon", "--capture", (test::data_dir() / "captures" / "adirondack").string(),
                       "--budget", "300", "--seconds", "2", "--rounds", "2", "--warmup", "0.5", "--stippled", kStippled,
                       "--work", tmp.path().string(), "--json", json.string()},
                      &out, &err),
            0)
      << out << err;
  const auto j = nlohmann::json::parse(test::read_text(json));
  ASSERT_EQ(j.at("rounds").size(), 2u) << j.dump(2);
  for (const auto& r : j.at("rounds")) {
    EXPECT_GT(r.at("matcher_fps_before").get<double>(), 0);
    EXPECT_GT(r.at("matcher_fps_after").get<double>(), 0);
    EXPECT_GT(r.at("daemon_fps").get<double>(), 0) << "the daemon did not run again after its pause";
  }
  EXPECT_GT(j.at("ratio").get<double>(), 0);
  // Of two rounds the median is their mean, not the better one.
  const double r0 = j["rounds"][0].at("ratio").get<double>(), r1 = j["rounds"][1].at("ratio").get<double>();
  EXPECT_NEAR(j.at("ratio").get<double>(), (r0 + r1) / 2, 1e-9) << j.dump(2);
  EXPECT_LE(j.at("steady_rounds").get<int>(), 2);
  EXPECT_EQ(j.at("ratio_steady").is_null(), j.at("steady_rounds").get<int>() == 0) << j.dump(2);
  EXPECT_EQ(j.at("short_clouds").get<int>(), 0);
  EXPECT_GT(j.at("latency_p50_ms").get<double>(), 0);
  EXPECT_NE(out.find("round"), std::string::npos) << out;
}

TEST(Cli, SampleWritesPlyAndStats) {
  test::TempDir tmp;
  std::string out, err;
  ASSERT_EQ(test::run(kStipple,
                      {"sample", test::middlebury_dir("ArtL").string(), "--budget", "300", "-o",
                       (tmp / "a.ply").string(), "--stats-json", (tmp / "s.json").string()},
                      &out, &err),
            0)
      << err;
  for (const char* stage : {"rectify", "match", "triangulate", "sample", "total"})
    EXPECT_NE(out.find(stage), std::string::npos) << out;
  const auto j = nlohmann::json::parse(test::read_text(tmp / "s.json"));
  EXPECT_EQ(j["count"], 300);
  EXPECT_EQ(j["budget"], 300);
  EXPECT_GT(j["poi_pixels"].get<int>(), 10000);
  for (const char* stage : {"rectify", "match", "triangulate", "sample"}) EXPECT_TRUE(j["stages_ms"].contains(stage));
  EXPECT_TRUE(std::filesystem::exists(tmp / "a.ply"));
}

}  // namespace
}  // namespace stipple
