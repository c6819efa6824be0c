// stipple bench: every sampler side by side, on one core, with quality figures.
#include <fmt/format.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/types/error.hpp"
#include "drivers/capture.hpp"
#include "drivers/ground_truth.hpp"
#include "pipeline/analysis.hpp"
#include "pipeline/pipeline.hpp"
#include "tools/bench_daemon.hpp"
#include "tools/bench_scenes.hpp"
#include "tools/commands.hpp"
#include "tools/median.hpp"
#include "tools/quality.hpp"

namespace stipple::tools {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct BenchOptions {
  std::vector<std::string> scenes = {"Adirondack", "aloe", "wall", "box"};
  std::vector<uint64_t> budgets = {500, 1000, 5000, 20000};
  std::vector<std::string> methods = {"naive2d", "paper", "fast", "direct3d"};
  std::string radii = "both";  // uniform, features or both
  int runs = 3;
  int cpu = 0;
  bool table1 = false;
  std::string json;
  std::string work = (fs::temp_directory_path() / "stipple-bench").string();
  std::string middlebury = STIPPLE_DATA_DIR "/middlebury";
  std::string python = "/usr/bin/python3";
  bool daemon = false;              // --daemon: the whole stippled against the matcher alone
  std::string soak;                 // --soak DURATION
  DaemonBenchOptions daemon_bench;  // --daemon and --soak
};

// "600", "600s", "10m", "1h" -> seconds.
double parse_duration(const std::string& text) {
  size_t end = 0;
  double v = 0;
  try {
    v = std::stod(text, &end);
  } catch (const std::exception&) {
    end = 0;
  }
  const std::string unit = text.substr(end);
  const double scale = unit.empty() || unit == "s" ? 1 : unit == "m" ? 60 : unit == "h" ? 3600 : -1;
  if (end == 0 || scale < 0 || v <= 0)
    throw InputError("--soak", "bad duration \"" + text + "\" (e.g. 600, 600s, 10m, 1h)");
  return v * scale;
}

struct Row {
  std::string scene, method;
  uint64_t budget = 0;
  bool uniform = false;
  double classify_ms = 0, sample_ms = 0;
  size_t count = 0;
  double rho_geodesic = 0, rho_euclidean = 0;
  std::optional<double> lfe;
  double time_vs_fast = 0, rho_vs_fast = 0;
};

// The POI grid as a triangle mesh (two triangles per 2x2 block of joined pixels), for
// Open3D: binary little-endian PLY.
void write_mesh(const fs::path& file, const pipeline::Surface& s) {
  const pipeline::PoiGraph& g = s.graph;
  const int w = g.width(), h = g.height();
  std::vector<int> index(static_cast<size_t>(w) * h, -1);
  std::vector<cv::Vec3f> verts;
  for (int p = 0; p < w * h; ++p)
    if (g.in_poi(p)) {
      index[static_cast<size_t>(p)] = static_cast<int>(verts.size());
      verts.push_back(s.points.at<cv::Vec3f>(p / w, p % w));
    }
  std::vector<std::array<int, 3>> tris;
  for (int v = 0; v + 1 < h; ++v)
    for (int u = 0; u + 1 < w; ++u) {
      const int p = v * w + u;
      if (g.joined(p, 0) && g.joined(p, 2) && g.joined(p + 1, 1))
        tris.push_back({index[p], index[p + 1], index[p + w]});
      if (g.joined(p + 1, 2) && g.joined(p + w, 0) && g.joined(p + 1, 1))
        tris.push_back({index[p + 1], index[p + w + 1], index[p + w]});
    }
  std::ofstream out(file, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << verts.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << tris.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  out.write(reinterpret_cast<const char*>(verts.data()),
            static_cast<std::streamsize>(verts.size() * sizeof(cv::Vec3f)));
  for (const auto& t : tris) {
    const uint8_t three = 3;
    out.write(reinterpret_cast<const char*>(&three), 1);
    out.write(reinterpret_cast<const char*>(t.data()), 12);
  }
  if (!out) throw InputError(file.string(), "cannot write mesh");
}

// Open3D's points as samples on the surface: each projected into the rectified left
// image and snapped to its pixel (for the geodesic figures); points off the POI keep
// their 3D position only.
std::vector<Sample> as_samples(const std::vector<float>& xyz, const pipeline::Surface& s, const StereoCalibration& c) {
  std::vector<Sample> out;
  const double f = c.P1.at<double>(0, 0), cx = c.P1.at<double>(0, 2), cy = c.P1.at<double>(1, 2);
  for (size_t i = 0; i + 2 < xyz.size(); i += 3) {
    Sample smp{xyz[i], xyz[i + 1], xyz[i + 2], 0, 0, 0, 0, -1, -1, 0};
    const int u = static_cast<int>(std::lround(f * smp.x / smp.z + cx)),
              v = static_cast<int>(std::lround(f * smp.y / smp.z + cy));
    if (u >= 0 && v >= 0 && u < s.poi.cols && v < s.poi.rows && s.poi.at<uint8_t>(v, u)) {
      smp.u = static_cast<float>(u);
      smp.v = static_cast<float>(v);
    }
    out.push_back(smp);
  }
  return out;
}

int run_bench(BenchOptions o) {
  if (o.daemon || !o.soak.empty()) {
    DaemonBenchOptions& d = o.daemon_bench;
    if (d.work.empty()) d.work = o.work;
    if (!o.json.empty()) d.json = o.json;
    if (o.soak.empty()) return run_daemon_bench(d);
    d.soak_s = parse_duration(o.soak);
    return run_soak(d);
  }
  if (o.table1) {
    o.scenes = {"box", "pipe"};
    o.budgets = {500, 1000, 5000};
    o.methods = {"naive2d", "paper"};
    o.radii = "features";
  }
  if (o.cpu >= 0) {
    // Wall time on one core, as `taskset -c CPU` would (the Open3D child inherits it).
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(o.cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) std::cerr << "stipple bench: cannot pin to CPU " << o.cpu << "\n";
    setenv("OMP_NUM_THREADS", "1", 1);
  }
  cv::setNumThreads(1);
  std::vector<bool> variants;
  if (o.radii != "features") variants.push_back(true);
  if (o.radii != "uniform") variants.push_back(false);
  std::vector<Row> rows;
  nlohmann::json stages_json;
  for (const auto& name : o.scenes) {
    const fs::path dir = prepare_scene(name, o.work, o.middlebury);
    const drivers::Capture cap = drivers::open_capture(dir);
    const FramePair pair = drivers::read_pair(cap, 0);
    const pipeline::Pipeline pl(cap.calibration, pipeline::PipelineOptions{});
    std::map<std::string, std::vector<double>> stage_runs;
    pipeline::Surface surface;
    // One warm-up run first (not counted): a daemon runs warm, with its caches, its
    // heap and OpenCV's buffers already there.
    for (int r = -1; r < o.runs; ++r) {
      pipeline::StageTimes t;
      surface = pl.surface(pair, &t);
      if (r >= 0)
        for (const auto& [k, ms] : t) stage_runs[k].push_back(ms);
    }
    std::map<std::string, double> stages;
    for (const auto& [k, v] : stage_runs) stages[k] = median(v);
    stages_json[name] = stages;
    // Classification: everything from the matched disparity to the pixel classes.
    const double classify_ms = stages["graph"] + stages["normals"] + stages["classify"];
    std::cout << fmt::format(
                     "{}: {}x{}, POI {} px; median of {}: match {:.0f} ms, graph {:.0f} ms, normals {:.0f} ms, "
                     "triangulate {:.0f} ms, classify {:.0f} ms\n",
                     name, cap.calibration.image_size.width, cap.calibration.image_size.height,
                     cv::countNonZero(surface.poi), o.runs, stages["match"], stages["graph"], stages["normals"],
                     stages["triangulate"], stages["classify"])
              << std::flush;
    std::optional<SurfaceFrame> frame;
    if (drivers::has_ground_truth(dir)) frame = spectrum_frame(drivers::read_ground_truth(dir).scene);
    const double area = pipeline::poi_area(surface);
    const fs::path mesh = fs::path(o.work) / (name + "-mesh.ply");
    bool mesh_written = false;
    for (uint64_t n : o.budgets)
      for (bool uniform : variants)
        for (const auto& method : o.methods) {
          Row row;
          row.scene = name;
          row.method = method;
          row.budget = n;
          row.uniform = uniform;
          std::vector<std::vector<Sample>> clouds;
          std::vector<double> times;
          if (method == "direct3d") {
            if (!uniform) continue;  // Open3D has no feature order
            if (!mesh_written) write_mesh(mesh, surface), mesh_written = true;
            const fs::path xyz = fs::path(o.work) / (name + "-direct3d.xyz");
            const std::string cmd = fmt::format("{} {}/tools/direct3d.py {} {} {} --runs {}", o.python,
                                                STIPPLE_SOURCE_DIR, mesh.string(), n, xyz.string(), o.runs);
            FILE* pipe = popen(cmd.c_str(), "r");
            std::string out;
            char buf[4096];
            while (pipe && fgets(buf, sizeof buf, pipe)) out += buf;
            if (!pipe || pclose(pipe) != 0) {
              std::cerr << "stipple bench: direct3d failed (needs python3-open3d: tools/install-deps --bench)\n";
              continue;
            }
            const auto j = nlohmann::json::parse(out);
            for (double ms : j["ms"]) times.push_back(ms);
            std::ifstream in(xyz, std::ios::binary);
            std::vector<float> pts(static_cast<size_t>(j["count"].get<int>()) * 3);
            in.read(reinterpret_cast<char*>(pts.data()), static_cast<std::streamsize>(pts.size() * sizeof(float)));
            clouds.push_back(as_samples(pts, surface, cap.calibration));
          } else {
            pipeline::SamplerOptions so;
            so.mode = *pipeline::sampler_mode_from_string(method);
            so.budget = n;
            so.uniform = uniform;
            for (int r = 0; r < o.runs; ++r) {
              const auto t0 = Clock::now();
              SampleCloud c = pipeline::sample_surface(surface, so, static_cast<uint64_t>(r + 1));
              times.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
              clouds.push_back(std::move(c.samples));
            }
            row.classify_ms = uniform ? 0 : classify_ms;
          }
          row.sample_ms = median(times);
          row.count = clouds.front().size();
          std::vector<Sample> on_poi;
          for (const Sample& s : clouds.front())
            if (s.u >= 0) on_poi.push_back(s);
          row.rho_geodesic = pipeline::geodesic_spacing(on_poi, surface.graph, area).rho;
          row.rho_euclidean = pipeline::euclidean_spacing(clouds.front(), area).rho;
          if (frame) row.lfe = pipeline::power_spectrum(surface_sets(clouds, *frame)).low_frequency_energy;
          rows.push_back(row);
          std::cout << fmt::format("  {:<9} N={:<6} {:<8} sample {:9.1f} ms, count {:6}, rho geo {:.3f} euc {:.3f}{}\n",
                                   method, n, uniform ? "uniform" : "features", row.sample_ms, row.count,
                                   row.rho_geodesic, row.rho_euclidean,
                                   row.lfe ? fmt::format(", LFE {:.3f}", *row.lfe) : "")
                    << std::flush;
        }
  }
  // Ratios against fast in the same scene, budget and radii.
  for (Row& r : rows)
    for (const Row& f : rows)
      if (f.method == "fast" && f.scene == r.scene && f.budget == r.budget && f.uniform == r.uniform) {
        r.time_vs_fast = f.sample_ms > 0 ? r.sample_ms / f.sample_ms : 0;
        r.rho_vs_fast = f.rho_geodesic > 0 ? r.rho_geodesic / f.rho_geodesic : 0;
      }
  std::cout << "\n"
            << fmt::format("{:<11} {:>6} {:<9} {:<8} {:>11} {:>11} {:>7} {:>8} {:>8} {:>7} {:>9} {:>8}\n", "scene", "N",
                           "method", "radii", "classify ms", "sample ms", "count", "rho geo", "rho euc", "LFE",
                           "time/fast", "rho/fast");
  for (const Row& r : rows)
    std::cout << fmt::format(
        "{:<11} {:>6} {:<9} {:<8} {:>11.1f} {:>11.1f} {:>7} {:>8.3f} {:>8.3f} {:>7} {:>9.2f} {:>8.2f}\n", r.scene,
        r.budget, r.method, r.uniform ? "uniform" : "features", r.classify_ms, r.sample_ms, r.count, r.rho_geodesic,
        r.rho_euclidean, r.lfe ? fmt::format("{:.3f}", *r.lfe) : "-", r.time_vs_fast, r.rho_vs_fast);
  if (!o.json.empty()) {
    nlohmann::json j = {
        {"runs", o.runs}, {"cpu", o.cpu}, {"stages_ms", stages_json}, {"rows", nlohmann::json::array()}};
    for (const Row& r : rows)
      j["rows"].push_back({{"scene", r.scene},
                           {"budget", r.budget},
                           {"method", r.method},
                           {"uniform", r.uniform},
                           {"classify_ms", r.classify_ms},
                           {"sample_ms", r.sample_ms},
                           {"count", r.count},
                           {"rho_geodesic", r.rho_geodesic},
                           {"rho_euclidean", r.rho_euclidean},
                           {"low_frequency_energy", r.lfe ? nlohmann::json(*r.lfe) : nlohmann::json()},
                           {"time_vs_fast", r.time_vs_fast},
                           {"rho_vs_fast", r.rho_vs_fast}});
    std::ofstream(o.json) << j.dump(2) << "\n";
  }
  return 0;
}

}  // namespace

void add_bench_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<BenchOptions>();
  CLI::App* cmd = app.add_subcommand("bench", "every sampler side by side on one core: timings, counts, rho, spectra");
  cmd->add_option("--scenes", o->scenes, "Middlebury scene names, aloe, box, pipe, wall")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--budgets", o->budgets, "sample budgets N")->delimiter(',')->capture_default_str();
  cmd->add_option("--methods", o->methods, "naive2d, paper, fast, direct3d (Open3D)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--radii", o->radii, "uniform, features or both")
      ->check(CLI::IsMember({"uniform", "features", "both"}))
      ->capture_default_str();
  cmd->add_option("--runs", o->runs, "runs per configuration (the median is reported; seeds 1..runs)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--cpu", o->cpu, "pin to this CPU (-1: no pinning)")->capture_default_str();
  cmd->add_flag("--table1", o->table1, "the paper's Table 1: naive2d and paper on box and pipe, 500/1k/5k samples");
  cmd->add_option("--json", o->json, "write every row as JSON");
  cmd->add_option("--work", o->work, "where prepared scenes are cached")->capture_default_str();
  cmd->add_option("--middlebury", o->middlebury, "Middlebury scenes directory")->capture_default_str();
  auto& d = o->daemon_bench;
  d.capture = STIPPLE_DATA_DIR "/captures/adirondack";
  cmd->add_flag("--daemon", o->daemon,
                "replay throughput of the whole stippled (all cores) against the matcher alone, latency p50/p99");
  cmd->add_option("--soak", o->soak,
                  "run stippled on a looped replay this long (600, 10m, 1h): RSS, p99, drops per window");
  cmd->add_option("--capture", d.capture, "--daemon/--soak: capture replayed")->capture_default_str();
  cmd->add_option("--budget", d.budget, "--daemon/--soak: samples per cloud")->capture_default_str();
  cmd->add_option("--seconds", d.seconds, "--daemon: the daemon's measured seconds, over all rounds")
      ->capture_default_str();
  cmd->add_option("--rounds", d.rounds,
                  "--daemon: turns of the matcher alone (the daemon paused) and the daemon; the median round's ratio "
                  "is reported")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--warmup", d.warmup_s, "--daemon/--soak: seconds before measuring")->capture_default_str();
  cmd->add_option("--window", d.window_s, "--soak: seconds per reporting window")->capture_default_str();
  cmd->add_option("--period", d.period_ms, "--soak: ms between pairs (0: as fast as stippled goes)")
      ->capture_default_str();
  cmd->add_option("--stippled", d.stippled, "--daemon/--soak: the stippled binary (default: beside stipple, or PATH)");
  cmd->callback([o, &exit_code] { exit_code = run_bench(*o); });
}

}  // namespace stipple::tools
