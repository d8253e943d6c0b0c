// softpick monitor : the stereo deformation monitor on its own (issue 14), on a
// single pair of images, two folders of recorded pairs, two live cameras, or the
// simulated rig squeezing a fruit. Writes disparity.pfm (+ .png), mesh.ply,
// mesh_ascii.ply, mesh.obj, mesh.png and measures.jsonl into --out.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "cli/commands.hpp"
#include "cli/pixel_region.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/camera/stereo_camera.hpp"
#include "softpick/camera/videocapture_camera.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/monitor/deformation_monitor.hpp"
#include "softpick/monitor/mesh_io.hpp"
#include "softpick/sim/stereo_rig.hpp"
#include "softpick/vision/detector.hpp"

namespace softpick::cli {
namespace {

namespace fs = std::filesystem;

struct MonitorCliOptions {
  std::string left, right;
  std::string stereo, hand_stereo, config, out = "monitor_out", roi, matcher;
  bool rectified = false;
  double focal_px = 0, baseline_m = 0, cx_offset_px = 0;
  int min_disparity_px = -1, num_disparities_px = -1, frames = 0;
  std::vector<double> sim_squeeze_mm{0, 1, 2, 3, 4};
  double sim_diameter_mm = 70;
};

// The simulated rig squeezing one fruit through the given indentations, as a
// stereo source (the rig's images only; its truth stays in the simulator).
class SimSqueeze final : public StereoCamera {
 public:
  SimSqueeze(double diameter_mm, std::vector<double> squeeze_mm) : squeeze_(std::move(squeeze_mm)) {
    fruit_.diameter_m = diameter_mm * 1e-3;
    fruit_.colour_bgr = {20, 125, 240};  // an orange
  }
  std::optional<StereoFrame> grab(double) override {
    if (next_ >= squeeze_.size()) return std::nullopt;
    fruit_.squeeze_mm = squeeze_[next_];
    fruit_.frame_index = next_;
    StereoFrame f;
    renderer_.render(fruit_, f.left_bgr, f.right_bgr);
    f.index = next_;
    f.robot_time_s = 0.1 * static_cast<double>(next_);
    ++next_;
    return f;
  }
  std::string describe() const override { return "simulated stereo rig"; }
  const sim::StereoRigSpec& spec() const { return renderer_.spec(); }

 private:
  sim::StereoRigRenderer renderer_{sim::StereoRigSpec::on_cell()};
  sim::HeldFruitState fruit_;
  std::vector<double> squeeze_;
  std::size_t next_ = 0;
};

std::unique_ptr<Camera> live_camera(const std::string& source, const std::string& name, int width_px,
                                    int height_px) {
  VideoCaptureOptions o;
  o.source = source;
  o.name = name;
  o.width_px = width_px;
  o.height_px = height_px;
  return std::make_unique<VideoCaptureCamera>(o, [](std::chrono::steady_clock::time_point at) -> std::optional<double> {
    return std::chrono::duration<double>(at.time_since_epoch()).count();
  });
}

// A camera index, a device, a stream URL or a GStreamer pipeline; anything else
// is a file or a folder (and a missing one is reported as such).
bool is_live(const std::string& source) {
  const bool digits = !source.empty() && std::all_of(source.begin(), source.end(), [](unsigned char c) {
    return std::isdigit(c) != 0;
  });
  return digits || source.rfind("/dev/", 0) == 0 || source.find("://") != std::string::npos ||
         source.find('!') != std::string::npos;
}

int run_monitor(const MonitorCliOptions& o) {
  std::optional<CellConfig> config;
  if (!o.config.empty()) config = load_cell_config(o.config);
  const MonitorConfig mc = config ? config->monitor : MonitorConfig{};

  // The source.
  std::unique_ptr<StereoCamera> camera;
  const SimSqueeze* sim = nullptr;
  if (o.left == "sim" || o.right == "sim") {
    auto s = std::make_unique<SimSqueeze>(o.sim_diameter_mm, o.sim_squeeze_mm);
    sim = s.get();
    camera = std::move(s);
  } else if (is_live(o.left) && is_live(o.right)) {
    camera = std::make_unique<PairedCameras>(live_camera(o.left, "left", mc.width_px, mc.height_px),
                                             live_camera(o.right, "right", mc.width_px, mc.height_px));
  } else {
    camera = open_recorded_stereo(o.left, o.right);
  }

  // The geometry: a calibrated pair, an already-rectified one, or (the simulated
  // rig) its published design values, as a datasheet gives them.
  monitor::StereoRectifier rectifier;
  auto first = camera->grab(5.0);
  if (!first) throw InputError(fmt::format("no stereo pair from {}", camera->describe()));
  const cv::Size size = first->left_bgr.size();
  const std::string stereo_file = !o.stereo.empty() ? o.stereo : mc.stereo_file.string();
  if (o.rectified) {
    rectifier = monitor::rectified_input(o.focal_px, o.baseline_m, size, o.cx_offset_px);
  } else if (!stereo_file.empty()) {
    rectifier = monitor::load_stereo_rectifier(stereo_file);
  } else if (config && mc.rectified) {
    rectifier = monitor::rectified_input(mc.focal_px, mc.baseline_m, size, mc.cx_offset_px);
  } else if (sim) {
    rectifier = monitor::rectified_input(sim->spec().focal_px, sim->spec().baseline_m, size, 0,
                                         sim->spec().cx_used_px(), sim->spec().cy_used_px());
  } else {
    throw InputError("give the pair's geometry: --stereo FILE (softpick calibrate stereo), or --rectified "
                     "--focal-px F --baseline-m B [--cx-offset-px D], or --config with a monitor: section");
  }

  monitor::MonitorOptions options;
  const std::string hand_stereo = !o.hand_stereo.empty() ? o.hand_stereo : mc.hand_stereo_file.string();
  if (!hand_stereo.empty()) options.T_gripper_rect = load_hand_stereo(hand_stereo).T_gripper_rect;
  const std::string matcher = !o.matcher.empty() ? o.matcher : mc.matcher;
  options.disparity.matcher = matcher == "sgbm" ? monitor::Matcher::semi_global : monitor::Matcher::block_matching;
  options.disparity.min_disparity_px = o.min_disparity_px >= 0 ? o.min_disparity_px : mc.min_disparity_px;
  options.disparity.num_disparities_px = o.num_disparities_px > 0 ? o.num_disparities_px : mc.num_disparities_px;
  options.disparity.block_size_px = mc.block_size_px;
  options.mesh.step_px = mc.grid_step_px;
  if (sim && o.min_disparity_px < 0 && !config) {
    // The simulated fruit sits 0.2–0.25 m away: search the disparities that covers.
    options.disparity.min_disparity_px =
        static_cast<int>(std::floor(rectifier.geometry.disparity_px(0.30) / 16.0) * 16.0);
    options.disparity.num_disparities_px = 128;
  }

  // The object's region: --roi, the config's, or the fruit detector's largest find.
  cv::Rect roi;
  if (!o.roi.empty()) {
    roi = parse_pixel_region(o.roi, "--roi");
  } else if (mc.roi_px[2] > 0) {
    roi = {mc.roi_px[0], mc.roi_px[1], mc.roi_px[2], mc.roi_px[3]};
  } else {
    const auto fruit = detect_fruit(first->left_bgr, config ? config->vision : DetectorSettings{});
    if (fruit.empty())
      throw InputError("no fruit found in the first left image to learn its colour from: give --roi x,y,w,h");
    roi = std::max_element(fruit.begin(), fruit.end(), [](const auto& a, const auto& b) { return a.area_px < b.area_px; })
              ->bbox;
    std::cout << fmt::format("object region from the fruit detector: {},{},{},{}\n", roi.x, roi.y, roi.width,
                             roi.height);
  }
  if ((roi & cv::Rect(0, 0, size.width, size.height)) != roi)
    throw InputError(fmt::format("--roi {},{},{},{} lies outside the {}x{} px image", roi.x, roi.y, roi.width,
                                 roi.height, size.width, size.height));

  fs::create_directories(o.out);
  std::ofstream jsonl(fs::path(o.out) / "measures.jsonl");
  if (!jsonl) throw Error(fmt::format("cannot write '{}'", (fs::path(o.out) / "measures.jsonl").string()));
  monitor::DeformationMonitor mon(rectifier, roi, options);
  std::optional<monitor::MonitorFrame> last;
  int processed = 0;
  for (auto pair = std::move(first); pair; pair = camera->grab(2.0)) {
    monitor::MonitorFrame f = mon.process(pair->left_bgr, pair->right_bgr, pair->robot_time_s);
    ++processed;
    if (f.measures && processed > 1) {
      jsonl << monitor::measures_json(*f.measures) << "\n" << std::flush;
      std::cout << fmt::format("frame {:>3}: {} vertices, {} holes, indentation {:.2f} mm, area {:+.1f} %, volume "
                               "{:+.1f} %\n",
                               f.measures->frame, f.measures->vertices, f.measures->hole_samples,
                               f.measures->max_indentation_mm, 100 * f.measures->area_change,
                               100 * f.measures->volume_change);
    } else {
      if (f.measures) jsonl << monitor::measures_json(*f.measures) << "\n" << std::flush;
      std::cout << fmt::format("frame {:>3}: {} vertices, {} holes (reference)\n", processed - 1,
                               f.mesh.vertices_m.size(), f.mesh.hole_samples);
    }
    last = std::move(f);
    if (o.frames > 0 && processed >= o.frames) break;
  }
  const fs::path out(o.out);
  monitor::write_pfm(out / "disparity.pfm", last->disparity);
  monitor::write_disparity_png(out / "disparity.png", last->disparity);
  monitor::write_ply(out / "mesh.ply", last->mesh, monitor::PlyEncoding::binary_little_endian);
  monitor::write_ply(out / "mesh_ascii.ply", last->mesh, monitor::PlyEncoding::ascii);
  monitor::write_obj(out / "mesh.obj", last->mesh);
  monitor::write_mesh_png(out / "mesh.png", last->mesh, size, nullptr);
  std::cout << fmt::format("{} pairs from {}; wrote disparity.pfm, mesh.ply, mesh_ascii.ply, mesh.obj, mesh.png and "
                           "measures.jsonl in {}\n",
                           processed, camera->describe(), o.out);
  return 0;
}

}  // namespace

CommandRunner register_monitor(CLI::App& app) {
  auto o = std::make_shared<MonitorCliOptions>();
  CLI::App* cmd = app.add_subcommand(
      "monitor", "The stereo deformation monitor on a recorded or live stereo pair, or the simulated rig");
  cmd->add_option("--left", o->left, "Left source: an image, a folder of images, a camera (index, device, URL), or sim")
      ->required();
  cmd->add_option("--right", o->right, "Right source, of the same kind (sim: the simulated rig)")->required();
  cmd->add_option("--stereo", o->stereo, "Stereo calibration file (softpick calibrate stereo)");
  cmd->add_flag("--rectified", o->rectified, "The pair is already rectified (public stereo data sets)");
  cmd->add_option("--focal-px", o->focal_px, "Rectified focal length [px] (with --rectified)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--baseline-m", o->baseline_m, "Baseline [m] (with --rectified)")->check(CLI::PositiveNumber);
  cmd->add_option("--cx-offset-px", o->cx_offset_px, "cx_right − cx_left [px] (with --rectified; default 0)");
  cmd->add_option("--hand-stereo", o->hand_stereo,
                  "Hand-to-stereo calibration: vertices in the gripper frame (default: the rectified left camera's)");
  cmd->add_option("--roi", o->roi, "The object's region x,y,w,h in the left image (default: the fruit detector's)");
  cmd->add_option("-c,--config", o->config, "Cell config whose monitor: section gives the defaults");
  cmd->add_option("--matcher", o->matcher, "bm (Konolige block matching, default) or sgbm")
      ->check(CLI::IsMember({"bm", "sgbm"}));
  cmd->add_option("--min-disparity", o->min_disparity_px, "First disparity searched [px]");
  cmd->add_option("--num-disparities", o->num_disparities_px, "Disparities searched, a multiple of 16");
  cmd->add_option("--frames", o->frames, "Stop after this many pairs (0: all)");
  cmd->add_option("--sim-squeeze-mm", o->sim_squeeze_mm, "sim: the indentations to render, in order")
      ->delimiter(',');
  cmd->add_option("--sim-diameter-mm", o->sim_diameter_mm, "sim: the fruit's diameter")->check(CLI::Range(30.0, 120.0));
  cmd->add_option("-o,--out", o->out, "Output folder (default monitor_out)");
  return [o] {
    if (o->rectified && (o->focal_px <= 0 || o->baseline_m <= 0))
      throw InputError("--rectified needs --focal-px and --baseline-m");
    return run_monitor(*o);
  };
}

}  // namespace softpick::cli
