// softpick calibrate [wizard|auto|intrinsics|handeye|stereo] : camera intrinsics
// and eye-in-hand hand–eye calibration, interactively (wizard), by driving the
// arm itself (auto) or from folders of images for scripts and CI.
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "cli/cmd_calibrate_common.hpp"
#include "cli/commands.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/pose_file.hpp"
#include "softpick/calib/stereo_calibration.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/natural_order.hpp"
#include "softpick/core/pose.hpp"

namespace softpick::cli {

namespace fs = std::filesystem;

CheckerboardSpec parse_board(const std::string& text, double square_mm) {
  CheckerboardSpec spec;
  const auto x = text.find_first_of("xX");
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    std::size_t used_c = 0, used_r = 0;
    spec.cols = std::stoi(text.substr(0, x), &used_c);
    spec.rows = std::stoi(text.substr(x + 1), &used_r);
    if (used_c != x || used_r != text.size() - x - 1) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    throw InputError(fmt::format("--board '{}': expected COLSxROWS inner corners, e.g. 11x8", text));
  }
  spec.square_mm = square_mm;
  validate_checkerboard(spec);
  return spec;
}

std::vector<fs::path> list_images(const std::string& dir, const std::string& option) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw InputError(fmt::format("{} '{}': no such folder", option, dir));
  if (!fs::is_directory(dir, ec)) throw InputError(fmt::format("{} '{}': not a folder", option, dir));
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
      files.push_back(e.path());
  }
  if (files.empty()) throw InputError(fmt::format("{} '{}': no images (png, jpg, bmp, tif) in the folder", option, dir));
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return natural_less(a.filename().string(), b.filename().string());
  });
  return files;
}

std::vector<DetectedImage> detect_images(const std::vector<fs::path>& files, const CheckerboardSpec& spec,
                                         cv::Size& image_size) {
  std::vector<DetectedImage> out;
  image_size = {};
  for (const auto& f : files) {
    const cv::Mat img = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
    if (img.empty()) throw InputError(fmt::format("{}: cannot read image (missing, truncated or not an image)", f.string()));
    if (image_size.empty()) {
      image_size = img.size();
    } else if (img.size() != image_size) {
      throw InputError(fmt::format("{}: image is {}x{} px but {} is {}x{} px", f.string(), img.cols, img.rows,
                                   files.front().string(), image_size.width, image_size.height));
    }
    const CornerDetection d = detect_checkerboard(img, spec);
    out.push_back({f.filename().string(), d.found, d.corners_px});
    std::cout << fmt::format("  {:<32} {}\n", f.filename().string(), d.found ? "board found" : "board NOT found");
  }
  return out;
}

std::string bar(double fraction, int width) {
  const double f = std::clamp(fraction, 0.0, 1.0);
  const int full = static_cast<int>(f * width + 0.5);
  return fmt::format("[{}{}] {:.2f}", std::string(static_cast<std::size_t>(full), '#'),
                     std::string(static_cast<std::size_t>(width - full), '-'), fraction);
}

std::string coverage_line(const CoverageScores& c) {
  return fmt::format("x {}  y {}  size {}  skew {}", bar(c.x, 10), bar(c.y, 10), bar(c.size, 10), bar(c.skew, 10));
}

void print_intrinsics(const IntrinsicsCalibrationResult& r) {
  const auto& k = r.intrinsics;
  std::cout << "intrinsics:\n"
            << fmt::format("  fx {:.3f} ± {:.3f} px   fy {:.3f} ± {:.3f} px\n", k.fx_px, r.stddev.fx_px, k.fy_px, r.stddev.fy_px)
            << fmt::format("  cx {:.3f} ± {:.3f} px   cy {:.3f} ± {:.3f} px\n", k.cx_px, r.stddev.cx_px, k.cy_px, r.stddev.cy_px)
            << fmt::format("  distortion k1 k2 p1 p2 k3: [{:.5f}]\n", fmt::join(k.distortion, ", "))
            << fmt::format("  rms {:.4f} px over {} views", r.report.rms_px, r.view_names.size());
  if (!r.report.dropped_views.empty())
    std::cout << fmt::format(" (dropped as outliers: {})", fmt::join(r.report.dropped_views, ", "));
  std::cout << "\n  coverage: " << coverage_line(r.coverage) << "\n"
            << fmt::format("  max board tilt {:.1f}°, corners reach {:.0f}% of the half diagonal\n", r.max_board_tilt_deg,
                           100 * r.max_corner_radius_ratio);
  for (const auto& w : r.warnings) std::cout << "  warning: " << w << "\n";
}

void print_hand_eye(const HandEyeResult& r) {
  const auto& c = r.calibration;
  const auto pose_text = [](const Eigen::Isometry3d& T) {
    const UrPose x = ur_pose_from_isometry(T);
    return fmt::format("translation [{:.5f}, {:.5f}, {:.5f}] m   rotation vector [{:.5f}, {:.5f}, {:.5f}] rad", x[0],
                       x[1], x[2], x[3], x[4], x[5]);
  };
  std::cout << "hand-eye (T_flange_camera):\n  " << pose_text(c.T_flange_camera) << "\n"
            << fmt::format("  method {} ({}), {} poses, consistency residual {:.3f} mm / {:.4f}°, reprojection rms {:.4f} px\n",
                           c.method, c.refined ? "closed form refined by reprojection" : "closed form", c.poses_used,
                           c.residual_mm, c.residual_deg, r.reprojection_rms_px)
            << fmt::format("  motions used {}/{}, distinct rotation axes {}, largest rotation {:.1f}°, corner noise {:.3f} px\n",
                           r.quality.motion_pairs_used, r.quality.motion_pairs_total, r.quality.distinct_rotation_axes,
                           r.quality.max_relative_rotation_deg, r.quality.corner_noise_px);
  for (const auto& o : r.outliers)
    std::cout << fmt::format("  left out: {} (board pose off by {:.2f} mm / {:.3f}° from the others)\n", o.name,
                             o.translation_mm, o.rotation_deg);
  if (r.refinement_tried) {
    const auto moved = [&](const Eigen::Isometry3d& T) {
      return fmt::format("{:.3f} mm / {:.4f}°",
                         1e3 * (r.closed_form_T_flange_camera.translation() - T.translation()).norm(),
                         Eigen::AngleAxisd(r.closed_form_T_flange_camera.linear().transpose() * T.linear()).angle() *
                             180.0 / M_PI);
    };
    std::cout << fmt::format("  closed form ({}): {}\n      reprojection rms {:.4f} px, held-out prediction {:.4f} px\n",
                             c.method, pose_text(r.closed_form_T_flange_camera), r.closed_form_reprojection_rms_px,
                             r.held_out_closed_form_px)
              << fmt::format("  refined:          {}\n      reprojection rms {:.4f} px, held-out prediction {:.4f} px, "
                             "moved {} from the closed form\n",
                             pose_text(r.refined_T_flange_camera), r.refined_reprojection_rms_px, r.held_out_refined_px,
                             moved(r.refined_T_flange_camera))
              << "  " << r.refinement_decision << "\n";
  }
  std::cout << "  the methods' closed forms, for comparison (held-out: corner prediction error of views left out of "
               "the fit):\n";
  for (const auto& m : r.methods)
    std::cout << (m.ok ? fmt::format("  {:<10} rms {:.4f} px, held-out {:.4f} px, disagrees by ≤ {:.3f} mm / {:.4f}°\n",
                                     to_string(m.method), m.reprojection_rms_px, m.held_out_rms_px,
                                     m.max_disagreement_mm, m.max_disagreement_deg)
                       : fmt::format("  {:<10} failed: {}\n", to_string(m.method), m.error));
  for (const auto& w : r.warnings) std::cout << "  warning: " << w << "\n";
}

void write_report(const std::string& path, const std::vector<CalibrationView>& views,
                  const IntrinsicsCalibrationResult& result, const CheckerboardSpec& spec, cv::Size image_size,
                  const std::string& title) {
  if (path.empty()) return;
  CalibrationReportData data = make_report_data(views, result, spec, image_size);
  data.title = title;
  save_calibration_report(path, data);
  std::cout << "report image: " << path << "\n";
}

namespace {

std::vector<CalibrationView> found_views(const std::vector<DetectedImage>& images) {
  std::vector<CalibrationView> views;
  for (const auto& d : images)
    if (d.found) views.push_back({d.name, d.corners_px});
  return views;
}

void require_out(const CalibrateOptions& o) {
  if (o.out.empty()) throw InputError("--out FILE is required");
}

}  // namespace

int run_calibrate_intrinsics(const CalibrateOptions& o) {
  require_out(o);
  const CheckerboardSpec spec = parse_board(o.board, o.square_mm);
  const auto files = list_images(o.images, "--images");
  std::cout << fmt::format("{} images in {}:\n", files.size(), o.images);
  cv::Size size;
  const auto images = detect_images(files, spec, size);
  const auto views = found_views(images);
  const IntrinsicsCalibrationResult r = calibrate_intrinsics(views, spec, size);
  print_intrinsics(r);
  save_intrinsics(o.out, r.intrinsics, IntrinsicsFormat::opencv, r.report);
  std::cout << "saved " << o.out << "\n";
  write_report(o.report, views, r, spec, size, fmt::format("intrinsics from {}", o.images));
  return 0;
}

int run_calibrate_handeye(const CalibrateOptions& o) {
  require_out(o);
  if (o.poses.empty()) throw InputError("--poses FILE is required");
  if (o.intrinsics.empty()) throw InputError("--intrinsics FILE is required");
  const CheckerboardSpec spec = parse_board(o.board, o.square_mm);
  HandEyeOptions options;
  options.method = parse_hand_eye_method(o.method);
  options.refine = o.refine;
  options.robot_accuracy_mm = o.robot_accuracy_mm;
  options.robot_accuracy_deg = o.robot_accuracy_deg;
  const auto files = list_images(o.images, "--images");
  const PoseFile poses = load_pose_file(o.poses);
  if (poses.T_base_flange.size() != files.size())
    throw InputError(fmt::format("--images '{}' holds {} images but --poses '{}' holds {} poses: they are matched in order",
                                 o.images, files.size(), o.poses, poses.T_base_flange.size()));
  const CameraIntrinsics intrinsics = load_intrinsics(o.intrinsics);
  std::cout << fmt::format("{} images in {} with the poses of {}:\n", files.size(), o.images, o.poses);
  cv::Size size;
  const auto images = detect_images(files, spec, size);
  if (intrinsics.image_width_px != size.width || intrinsics.image_height_px != size.height)
    throw InputError(fmt::format("--intrinsics '{}' is for {}x{} px images but the images are {}x{} px", o.intrinsics,
                                 intrinsics.image_width_px, intrinsics.image_height_px, size.width, size.height));
  std::vector<HandEyeView> views;
  for (std::size_t i = 0; i < images.size(); ++i)
    if (images[i].found) views.push_back({images[i].name, poses.T_base_flange[i], images[i].corners_px});
  const HandEyeResult r = calibrate_hand_eye(views, intrinsics, spec, options);
  print_hand_eye(r);
  save_hand_eye(o.out, r.calibration);
  std::cout << "saved " << o.out << "\n";
  return 0;
}

int run_calibrate_stereo(const CalibrateOptions& o) {
  require_out(o);
  const CheckerboardSpec spec = parse_board(o.board, o.square_mm);
  const auto left_files = list_images(o.left, "--left");
  const auto right_files = list_images(o.right, "--right");
  if (left_files.size() != right_files.size())
    throw InputError(fmt::format("--left '{}' holds {} images but --right '{}' holds {}: they are paired in order", o.left,
                                 left_files.size(), o.right, right_files.size()));
  cv::Size left_size, right_size;
  std::cout << "left camera:\n";
  const auto left = detect_images(left_files, spec, left_size);
  std::cout << "right camera:\n";
  const auto right = detect_images(right_files, spec, right_size);
  std::cout << "left ";
  const IntrinsicsCalibrationResult kl = calibrate_intrinsics(found_views(left), spec, left_size);
  print_intrinsics(kl);
  std::cout << "right ";
  const IntrinsicsCalibrationResult kr = calibrate_intrinsics(found_views(right), spec, right_size);
  print_intrinsics(kr);
  std::vector<StereoView> pairs;
  for (std::size_t i = 0; i < left.size(); ++i)
    if (left[i].found && right[i].found)
      pairs.push_back({left[i].name + "|" + right[i].name, left[i].corners_px, right[i].corners_px});
  const StereoCalibrationResult s = calibrate_stereo(pairs, spec, kl.intrinsics, kr.intrinsics);
  std::cout << fmt::format("stereo: {} pairs, rms {:.4f} px, epipolar error {:.4f} px, baseline {:.2f} mm\n", pairs.size(),
                           s.rms_px, s.mean_epipolar_error_px, 1000 * s.baseline_m);
  save_stereo_calibration(o.out, s);
  std::cout << "saved " << o.out << "\n";
  return 0;
}

CommandRunner register_calibrate(CLI::App& app) {
  auto o = std::make_shared<CalibrateOptions>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate",
      "Calibrate the camera (intrinsics) and hand-eye. Without a mode: the interactive wizard on the cell");
  auto board_options = [o](CLI::App* c) {
    c->add_option("--board", o->board, "Checkerboard inner corners COLSxROWS (default 11x8)");
    c->add_option("--square-mm", o->square_mm, "Side of one square [mm] (default 9.55)")->check(CLI::PositiveNumber);
  };
  auto hand_eye_options = [o](CLI::App* c) {
    c->add_option("--method", o->method, "Hand-eye method whose result is saved (default tsai); the others are "
                                         "printed for comparison, each with its held-out prediction error")
        ->check(CLI::IsMember({"tsai", "park", "horaud", "andreff", "daniilidis"}));
    c->add_flag("--refine", o->refine,
                "Try refining the method's closed form by reprojection through the kinematic chain, with the arm's "
                "pose error in the model; kept only when it predicts held-out views better (both results are "
                "printed; the file records which was kept)");
    c->add_option("--robot-accuracy-mm", o->robot_accuracy_mm,
                  "The arm's absolute position accuracy per axis, the refinement's prior (default 0.5; 0: exact "
                  "poses)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--robot-accuracy-deg", o->robot_accuracy_deg,
                  "The arm's absolute rotation accuracy per axis (default 0.05)")
        ->check(CLI::NonNegativeNumber);
  };
  auto cell_options = [o, hand_eye_options](CLI::App* c) {
    c->add_option("-c,--config", o->config, "Cell config (default: config/sim.yaml)");
    c->add_option("--scene", o->scene,
                  "Simulated cell only: scene to run (default: scenes/calibration.yaml in the config's folder)");
    c->add_option("--target", o->target,
                  "Approximate board centre x,y,z in the base frame [m] (default 0,-0.40,0: where the simulated "
                  "cell's board lies; use --target=… for negative values)");
    c->add_option("--out-intrinsics", o->out_intrinsics, "Intrinsics file (default: the config's camera.intrinsics_file)");
    c->add_option("--out-handeye", o->out_handeye, "Hand-eye file (default: the config's camera.hand_eye_file)");
    c->add_option("--report", o->report, "Report image (PNG; default: <intrinsics file stem>_report.png beside it)");
    c->add_option("--views", o->views, "Views to capture with the board found (default 15)")->check(CLI::Range(3, 200));
    c->add_option("--seed", o->seed, "Seed of the suggested poses' jitter (default 1)");
    c->add_option("--joint-speed", o->joint_speed_rad_s, "Joint speed of the moves [rad/s] (default 1.0)")
        ->check(CLI::PositiveNumber);
    c->add_option("--settle-s", o->settle_s, "Wait after each move before grabbing [s] (default 0.2)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--save-views", o->save_views, "Also save the captured images and their poses.txt in this folder");
    hand_eye_options(c);
  };
  board_options(cmd);
  cell_options(cmd);
  cmd->add_flag("--free-drive", o->free_drive, "Wizard: Enter captures where the arm is (moved by hand)");

  CLI::App* wizard = cmd->add_subcommand("wizard", "Interactive calibration on the cell (the default)");
  board_options(wizard);
  cell_options(wizard);
  wizard->add_flag("--free-drive", o->free_drive, "Enter captures where the arm is (moved by hand)");

  CLI::App* aut = cmd->add_subcommand("auto", "Drive the arm through the suggested poses, calibrate, save");
  board_options(aut);
  cell_options(aut);

  CLI::App* intr = cmd->add_subcommand("intrinsics", "Intrinsics from a folder of images");
  board_options(intr);
  intr->add_option("--images", o->images, "Folder of images (natural file-name order)")->required();
  intr->add_option("--out", o->out, "Intrinsics file to write (OpenCV YAML)")->required();
  intr->add_option("--report", o->report, "Also write the report image (PNG)");

  CLI::App* he = cmd->add_subcommand("handeye", "Hand-eye from images and the flange poses they were taken at");
  board_options(he);
  he->add_option("--images", o->images, "Folder of images (in natural file-name order, view2 before view10, matched to the pose file's lines)")
      ->required();
  he->add_option("--poses", o->poses, "Pose file (header '# units: m' and '# rotation: axis-angle|matrix4x4')")->required();
  he->add_option("--intrinsics", o->intrinsics, "Intrinsics file of the camera")->required();
  hand_eye_options(he);
  he->add_option("--out", o->out, "Hand-eye file to write (OpenCV YAML)")->required();

  CLI::App* st = cmd->add_subcommand("stereo", "Stereo pair from two folders of simultaneous images");
  board_options(st);
  st->add_option("--left", o->left, "Folder of left images (sorted, paired in order)")->required();
  st->add_option("--right", o->right, "Folder of right images")->required();
  st->add_option("--out", o->out, "Stereo file to write (OpenCV YAML)")->required();

  auto hs = std::make_shared<HandStereoCliOptions>();
  CLI::App* hsc = cmd->add_subcommand(
      "hand-stereo", "Where the monitor's stereo pair sits in the gripper: one pair of images of the 4x3 pattern in "
                     "the palm (the paper's section III.A), with the PnP solution beside it");
  hsc->add_option("--left", hs->left, "Left image of the pattern")->required();
  hsc->add_option("--right", hs->right, "Right image of the pattern")->required();
  hsc->add_option("--stereo", hs->stereo, "Stereo calibration file (softpick calibrate stereo)");
  hsc->add_flag("--rectified", hs->rectified, "The pair is already rectified");
  hsc->add_option("--focal-px", hs->focal_px, "Rectified focal length [px] (with --rectified)")->check(CLI::PositiveNumber);
  hsc->add_option("--baseline-m", hs->baseline_m, "Baseline [m] (with --rectified)")->check(CLI::PositiveNumber);
  hsc->add_option("--cx-offset-px", hs->cx_offset_px, "cx_right - cx_left [px] (with --rectified; default 0)");
  hsc->add_option("--left-roi", hs->left_roi,
                  "The pattern's region x,y,w,h in the left image, white margin included (the mean-value threshold "
                  "is taken over it)")
      ->required();
  hsc->add_option("--right-roi", hs->right_roi, "The pattern's region in the right image")->required();
  hsc->add_option("--square-mm", hs->square_mm, "Side of one pattern square [mm] (default 10)")->check(CLI::PositiveNumber);
  hsc->add_option("--thickness-mm", hs->thickness_mm, "The pattern's thickness above the palm [mm] (default 4)")
      ->check(CLI::NonNegativeNumber);
  hsc->add_option("--palm-pose", hs->palm_pose,
                  "The palm (under the pattern's centre) in the gripper frame, x,y,z,rx,ry,rz [m, axis-angle rad] "
                  "(default: the gripper frame itself)");
  hsc->add_option("--expected", hs->expected, "A drawing's T_gripper_rect x,y,z,rx,ry,rz, printed against both solutions");
  hsc->add_option("--method", hs->method, "The solution saved: paper (default) or pnp")
      ->check(CLI::IsMember({"paper", "pnp"}));
  hsc->add_option("--out", hs->out, "Hand-to-stereo file to write (monitor.hand_stereo_file)")->required();

  CLI::App* lat = cmd->add_subcommand(
      "latency", "Measure the camera latency on the cell: sweep the camera over a still fruit, find the time shift "
                 "that makes it stand still");
  lat->add_option("-c,--config", o->config, "Cell config (default: config/sim.yaml)");
  lat->add_option("--scene", o->scene, "Simulated cell only: scene (default: scenes/static_table.yaml beside the config)");
  lat->add_option("--sweep-m", o->latency_sweep_m, "Length of each sweep along base x [m] (default 0.12)")
      ->check(CLI::Range(0.02, 0.5));
  lat->add_option("--speed-m-s", o->latency_speed_m_s, "Sweep speed [m/s] (default 0.10)")->check(CLI::Range(0.01, 0.5));
  lat->add_option("--cycles", o->latency_cycles, "Out-and-back sweeps (default 4; at least 2)")->check(CLI::Range(2, 50));
  lat->add_option("--out", o->out,
                  "Latency file to write (default: camera_latency.yaml beside the config's intrinsics file)");

  return [o, hs, wizard, aut, intr, he, st, hsc, lat] {
    if (lat->parsed()) return run_calibrate_latency(*o);
    if (hsc->parsed()) return run_calibrate_hand_stereo(*hs);
    if (intr->parsed()) return run_calibrate_intrinsics(*o);
    if (he->parsed()) return run_calibrate_handeye(*o);
    if (st->parsed()) return run_calibrate_stereo(*o);
    if (aut->parsed()) return run_calibrate_auto(*o);
    (void)wizard;
    return run_calibrate_wizard(*o);
  };
}

}  // namespace softpick::cli
