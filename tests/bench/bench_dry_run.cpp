// Dry-run throughput (issue 7): on 640×480 frames, ≥ 300 frames/s on one core
// without annotation output and ≥ 60 frames/s with annotated PNGs written. The
// frames are rendered once by the simulated camera into a temporary folder
// (a plain image folder, so PNG decoding is part of what is measured), written
// as `softpick run --record` writes them (PngEncoding::Stored, its default); a
// third benchmark replays the same frames written compact, and a fourth frames
// written by cv::imwrite's defaults (PNGs from elsewhere), for comparison.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "softpick/camera/png_writer.hpp"
#include "softpick/cell/dry_run.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/renderer.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/world.hpp"

namespace {

namespace fs = std::filesystem;
constexpr int kFrames = 60;

/// The rendered frames, written on first use and removed at exit.
class BenchFrames {
 public:
  BenchFrames() : dir_(fs::temp_directory_path() / ("softpick-bench-dry-run-" + std::to_string(::getpid()))) {
    for (const char* d : {"stored", "compact", "opencv"}) fs::create_directories(dir_ / d);
    const auto scene = softpick::sim::load_scene(fs::path(SOFTPICK_SOURCE_DIR) / "config/scenes/slow_belt.yaml");
    softpick::sim::World world(scene, 1);
    softpick::sim::Renderer renderer(scene, 1);
    const softpick::CellConfig config = softpick::load_cell_config(fs::path(SOFTPICK_SOURCE_DIR) / "config/sim.yaml");
    const Eigen::Isometry3d look = softpick::isometry_from_ur_pose(config.look_pose);
    cv::Mat frame;
    for (int i = 0; i < kFrames; ++i) {
      // 10 fps like the made-up clock of an image folder, so the tracker sees a belt.
      const double t_s = 0.1 * i;
      world.advance_to(t_s);
      renderer.render_into(frame, world, look, t_s, static_cast<std::uint64_t>(i));
      const std::string name = cv::format("frame_%06d.png", i);
      softpick::write_png(dir_ / "stored" / name, frame, softpick::PngEncoding::Stored);
      softpick::write_png(dir_ / "compact" / name, frame, softpick::PngEncoding::Compact);
      cv::imwrite((dir_ / "opencv" / name).string(), frame);
    }
  }
  ~BenchFrames() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path frames(const char* encoding) const { return dir_ / encoding; }
  fs::path out(const char* name) const { return dir_ / name; }

 private:
  fs::path dir_;
};

const BenchFrames& bench_frames() {
  static const BenchFrames frames;
  return frames;
}

void dry_run_bench(benchmark::State& state, bool annotate, const char* input = "stored") {
  cv::setNumThreads(1);
  const auto& frames = bench_frames();
  const softpick::CellConfig config = softpick::load_cell_config(fs::path(SOFTPICK_SOURCE_DIR) / "config/sim.yaml");
  softpick::DryRunOptions o;
  o.source = frames.frames(input);
  o.out_dir = frames.out(annotate ? "out_annotated" : "out_plain");  // annotated: compact, the default
  o.annotate = annotate;
  softpick::DryRunSummary last;
  for (auto _ : state) {
    softpick::DryRun dry(config, o);
    last = dry.run();
  }
  const double n = static_cast<double>(last.frames_processed);
  state.counters["fps"] = benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  // Where the time goes, per frame [ms], from the last run's stage timings.
  state.counters["read_ms"] = 1e3 * last.timing.read_s / n;
  state.counters["detect_ms"] = 1e3 * last.timing.detect_s / n;
  state.counters["annotate_ms"] = 1e3 * last.timing.annotate_s / n;
  state.counters["write_ms"] = 1e3 * last.timing.write_s / n;
  state.counters["fruit_per_frame"] = [&] {
    double f = 0;
    for (int c : last.fruit_per_frame) f += c;
    return f / n;
  }();
}

void BM_DryRunNoAnnotate(benchmark::State& state) { dry_run_bench(state, false); }
BENCHMARK(BM_DryRunNoAnnotate)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DryRunAnnotated(benchmark::State& state) { dry_run_bench(state, true); }
BENCHMARK(BM_DryRunAnnotated)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DryRunNoAnnotateCompactInput(benchmark::State& state) { dry_run_bench(state, false, "compact"); }
BENCHMARK(BM_DryRunNoAnnotateCompactInput)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DryRunNoAnnotateOpenCvInput(benchmark::State& state) { dry_run_bench(state, false, "opencv"); }
BENCHMARK(BM_DryRunNoAnnotateOpenCvInput)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
