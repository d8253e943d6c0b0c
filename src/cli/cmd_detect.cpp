// softpick detect IMAGE... : find fruit in images, and with --pose, where they are
// in the robot base frame (fixed-height back-projection through the calibration).
// softpick detect --learn DIR : learn the chroma detector's colour model from
// labelled frames (cli/cmd_detect_learn.hpp).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <optional>

#include "cli/cmd_detect_learn.hpp"
#include "cli/commands.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/json_writer.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/vision/detector.hpp"
#include "softpick/vision/fruit_localizer.hpp"

namespace softpick::cli {
namespace {

struct DetectOptions {
  std::vector<std::string> images;
  LearnOptions learn;
  std::string config;
  std::string method;
  std::string pose;
  std::string annotate;
  bool json = false;
};

std::filesystem::path annotation_path(const std::string& out, const std::string& image, std::size_t count) {
  if (count == 1) return out;
  // Several images: OUT.png becomes OUT-<image stem>.png.
  const std::filesystem::path o(out);
  return o.parent_path() / fmt::format("{}-{}{}", o.stem().string(), std::filesystem::path(image).stem().string(),
                                       o.has_extension() ? o.extension().string() : ".png");
}

int run_detect(const DetectOptions& opt) {
  if (!opt.learn.dir.empty()) {
    LearnOptions learn = opt.learn;
    learn.config = opt.config;
    return run_detect_learn(learn);
  }
  if (opt.images.empty()) throw InputError("give the images to detect fruit in, or --learn DIR");
  const CellConfig config = load_cell_config(opt.config.empty() ? default_config_path() : std::filesystem::path(opt.config));
  DetectorSettings settings = config.vision;
  if (!opt.method.empty()) settings.method = parse_detection_method(opt.method);

  std::optional<FruitLocalizer> localizer;
  Eigen::Isometry3d T_base_flange = Eigen::Isometry3d::Identity();
  if (!opt.pose.empty()) {
    T_base_flange = isometry_from_ur_pose(parse_ur_pose(opt.pose));
    const CameraIntrinsics intrinsics = load_intrinsics(config.camera.intrinsics_file);
    const HandEyeCalibration hand_eye = load_hand_eye(config.camera.hand_eye_file);
    localizer.emplace(PinholeCamera(intrinsics), hand_eye.T_flange_camera, config.back_projection);
  }

  int exit_code = 0;
  for (const std::string& image : opt.images) {
    const cv::Mat bgr = cv::imread(image, cv::IMREAD_COLOR);
    if (bgr.empty()) {
      std::cerr << fmt::format("softpick detect: error: {}: cannot read image (missing, truncated or not an image)\n", image);
      exit_code = 2;
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<DetectedFruit> fruits = detect_fruit(bgr, settings);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();

    std::vector<std::optional<Eigen::Vector3d>> base(fruits.size());
    if (localizer) {
      for (std::size_t i = 0; i < fruits.size(); ++i) {
        try {
          base[i] = localizer->locate({fruits[i].u_px, fruits[i].v_px}, T_base_flange);
        } catch (const GeometryError& e) {
          spdlog::warn("{}: fruit {}: no base-frame position: {}", image, i, e.what());
        }
      }
    }

    if (opt.json) {
      JsonWriter w;
      w.begin_object().field("image", image).field("method", to_string(settings.method)).field("ms", ms);
      w.key("fruits").begin_array();
      for (std::size_t i = 0; i < fruits.size(); ++i) {
        const auto& f = fruits[i];
        w.begin_object().field("u", f.u_px).field("v", f.v_px).field("area_px", f.area_px);
        w.key("bbox").begin_array().value(f.bbox.x).value(f.bbox.y).value(f.bbox.width).value(f.bbox.height).end_array();
        w.field("diameter_px", f.diameter_px).field("score", f.score);
        if (base[i]) w.key("base_m").begin_array().value(base[i]->x()).value(base[i]->y()).value(base[i]->z()).end_array();
        w.end_object();
      }
      w.end_array().end_object();
      std::cout << w.str() << "\n";
    } else {
      std::cout << fmt::format("{}: {} fruit ({}, {:.2f} ms)\n", image, fruits.size(), to_string(settings.method), ms);
      for (std::size_t i = 0; i < fruits.size(); ++i) {
        const auto& f = fruits[i];
        std::string line = fmt::format("  #{:<2} u={:8.2f} v={:8.2f} px  diameter={:6.1f} px  area={:6d} px  score={:.2f}",
                                       i, f.u_px, f.v_px, f.diameter_px, f.area_px, f.score);
        if (base[i]) line += fmt::format("  base=[{:.4f}, {:.4f}, {:.4f}] m", base[i]->x(), base[i]->y(), base[i]->z());
        std::cout << line << "\n";
      }
    }
    std::cout.flush();

    if (!opt.annotate.empty()) {
      cv::Mat out = bgr.clone();
      annotate_detections(out, fruits);
      const auto path = annotation_path(opt.annotate, image, opt.images.size());
      if (!cv::imwrite(path.string(), out)) {
        std::cerr << fmt::format("softpick detect: error: cannot write annotated image '{}'\n", path.string());
        exit_code = std::max(exit_code, 1);
      }
    }
  }
  return exit_code;
}

}  // namespace

CommandRunner register_detect(CLI::App& app) {
  auto opt = std::make_shared<DetectOptions>();
  CLI::App* cmd = app.add_subcommand(
      "detect", "Find fruit in images; with --pose, also their base-frame position; with --learn, learn the colour model");
  CLI::Option* images = cmd->add_option("images", opt->images, "Colour images (PNG, JPEG, …)");
  cmd->add_option("-c,--config", opt->config, "Cell config (default: config/sim.yaml)");
  cmd->add_option("-m,--method", opt->method, "Detection method (default: the config's, chroma)")
      ->check(CLI::IsMember({"threshold", "chroma"}));
  cmd->add_option("-p,--pose", opt->pose,
                  "Robot flange pose at capture x,y,z,rx,ry,rz [m, rad]: adds base-frame positions");
  cmd->add_option("-a,--annotate", opt->annotate, "Write an annotated copy of the image (OUT.png)");
  cmd->add_flag("--json", opt->json, "One JSON object per image per line");
  CLI::Option* learn = cmd->add_option(
      "--learn", opt->learn.dir,
      "Learn the chroma detector's colour model (normalized-rg histograms of each fruit class and the background) "
      "from DIR/labels.yaml, which lists images in DIR and their fruit as circles by class:\n"
      "  images:\n"
      "    frame_000.png:\n"
      "      orange: [[312.5, 240.0, 38.0]]   # [u_px, v_px, radius_px] per fruit\n"
      "      lime: [[200, 310, 26], [420, 118, 24]]\n"
      "Label every fruit: the rest of an image is background. Saved to vision.colour_model_file, or "
      "colour_model.yaml in the config's calibration folder (beside camera.intrinsics_file); "
      "vision.colour_model_file makes the detector use it");
  learn->excludes(images);
  cmd->add_option("-o,--out", opt->learn.out, "With --learn: where to save the colour model")->needs(learn);
  return [opt] { return run_detect(*opt); };
}

}  // namespace softpick::cli
