// The deformation monitor's per-frame pipeline on synthetic rectified pairs (the
// fruit squeezed 3 mm between two fingers, tests/support/synthetic_stereo): both
// images segmented, masked block matching with the left–right check, grid
// sampling, mesh and deformation measures against the reference (first contact).
// Single-threaded like the paper's Python baseline. tools/bench compares the two:
// with SOFTPICK_BENCH_STEREO_DIR set, the pairs are written there as
// left_<W>.png / right_<W>.png for ../shared/baselines/paper_monitor.py.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "softpick/monitor/deformation_monitor.hpp"
#include "support/synthetic_stereo.hpp"

namespace {

using namespace softpick::monitor;

struct Pairs {
  softpick::testing::SyntheticStereo contact, squeezed;
};

const Pairs& pairs(int width) {
  auto make = [](int w) {
    softpick::testing::StereoSceneParams p;
    p.width_px = w;
    p.height_px = w * 3 / 4;
    p.focal_px = 400.0 * w / 320;
    p.fingers = true;
    Pairs out;
    out.contact = softpick::testing::render_stereo(p);
    p.squeeze_mm = 3;
    out.squeezed = softpick::testing::render_stereo(p);
    if (const char* dir = std::getenv("SOFTPICK_BENCH_STEREO_DIR"); dir != nullptr && *dir != '\0') {
      const std::filesystem::path d(dir);
      std::filesystem::create_directories(d);
      cv::imwrite((d / ("left_" + std::to_string(w) + ".png")).string(), out.squeezed.left);
      cv::imwrite((d / ("right_" + std::to_string(w) + ".png")).string(), out.squeezed.right);
    }
    return out;
  };
  if (width == 320) {
    static const Pairs p320 = make(320);
    return p320;
  }
  static const Pairs p640 = make(640);
  return p640;
}

/// The search range for the working distance, 0.19 to 0.30 m from the left camera,
/// of which twice the depth span of a 70 mm fruit at 0.25 m is searched, placed by
/// the masks (as tests/monitor/monitor_scenes.hpp sets it).
MonitorOptions options_for(const softpick::testing::SyntheticStereo& s, const RectifiedStereo& g) {
  MonitorOptions o;
  o.T_gripper_rect = s.T_object_camera;
  const int lo = static_cast<int>(std::floor(g.disparity_px(0.30)));
  const int hi = static_cast<int>(std::ceil(g.disparity_px(0.19)));
  o.disparity.min_disparity_px = lo;
  o.disparity.num_disparities_px = (hi - lo + 16) / 16 * 16;
  const double span = g.disparity_px(0.25 - 0.035) - g.disparity_px(0.25);
  o.disparity.search_px = static_cast<int>(std::ceil(2 * span / 16)) * 16;
  o.mesh.step_px = s.left.cols / 64;
  return o;
}

void run_pipeline(benchmark::State& state, int width) {
  cv::setNumThreads(1);
  const Pairs& p = pairs(width);
  const StereoRectifier rect = rectified_input(p.contact.focal_px, p.contact.baseline_m, p.contact.left.size());
  const cv::Rect box = p.contact.fruit_box;
  const cv::Rect roi(box.x + box.width / 4, box.y + box.height / 4, box.width / 2, box.height / 2);
  DeformationMonitor monitor(rect, roi, options_for(p.contact, rect.geometry));
  monitor.process(p.contact.left, p.contact.right);  // the reference at first contact
  double indentation = 0;
  int vertices = 0;
  for (auto _ : state) {
    MonitorFrame f = monitor.process(p.squeezed.left, p.squeezed.right);
    indentation = f.measures ? f.measures->max_indentation_mm : -1;
    vertices = static_cast<int>(f.mesh.vertices_m.size());
    benchmark::DoNotOptimize(f.mesh.vertices_m.data());
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["vertices"] = vertices;
  state.counters["indentation_mm"] = indentation;
}

void BM_MonitorPipeline320(benchmark::State& state) { run_pipeline(state, 320); }
BENCHMARK(BM_MonitorPipeline320)->Unit(benchmark::kMillisecond);

void BM_MonitorPipeline640(benchmark::State& state) { run_pipeline(state, 640); }
BENCHMARK(BM_MonitorPipeline640)->Unit(benchmark::kMillisecond);

}  // namespace
