// softpick calibrate [wizard] | calibrate auto : calibration on the cell itself.
// The arm is moved to suggested poses around the board (or by hand, in
// free-drive), a frame is grabbed after it settles and paired with the flange
// pose at the frame's capture instant, and intrinsics then hand–eye are computed
// from the views with the board found.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "cli/cmd_calibrate_common.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/calib/calibration_poses.hpp"
#include "softpick/bringup/cell_hardware.hpp"
#include "softpick/config/cell_config.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick::cli {
namespace {

namespace fs = std::filesystem;

struct Capture {
  std::string name;
  cv::Mat bgr;
  Eigen::Isometry3d T_base_flange = Eigen::Isometry3d::Identity();
  bool found = false;
  std::vector<cv::Point2f> corners_px;
};

struct Computation {
  std::vector<CalibrationView> views;
  IntrinsicsCalibrationResult intrinsics;
  HandEyeResult hand_eye;
};

bool colour_out() { return isatty(STDOUT_FILENO) != 0; }
std::string green(const std::string& s) { return colour_out() ? "\033[32m" + s + "\033[0m" : s; }
std::string red(const std::string& s) { return colour_out() ? "\033[31m" + s + "\033[0m" : s; }

void progress(int done, int total, const std::string& what) {
  const int width = 30;
  const int full = total > 0 ? done * width / total : width;
  // On a terminal the bar redraws in place; in a log, one line per step.
  std::cout << fmt::format("{}[{}{}] {:3d}% {:<40}", colour_out() ? "\r" : "", std::string(static_cast<std::size_t>(full), '#'),
                           std::string(static_cast<std::size_t>(width - full), '-'), total > 0 ? 100 * done / total : 100,
                           what);
  if (done >= total || !colour_out()) std::cout << "\n";
  std::cout.flush();
}

Eigen::Vector3d parse_target(const std::string& text) {
  std::string t = text;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream in(t);
  Eigen::Vector3d v;
  if (!(in >> v.x() >> v.y() >> v.z()) || !v.allFinite() || !(in >> std::ws).eof())
    throw InputError(fmt::format("--target '{}': expected x,y,z in metres", text));
  return v;
}

class CellCalibration {
 public:
  explicit CellCalibration(const CalibrateOptions& o) : o_(o), spec_(parse_board(o.board, o.square_mm)) {
    config_ = load_cell_config(o.config.empty() ? default_config_path() : fs::path(o.config));
    if (config_.arm.link == ArmLink::sim) {
      config_.sim.scene_file = !o.scene.empty() ? fs::path(o.scene) : config_.file.parent_path() / "scenes" / "calibration.yaml";
    } else if (!o.scene.empty()) {
      throw InputError(fmt::format("--scene applies to a simulated cell only; {} has arm.link: {}", config_.file.string(),
                                   to_string(config_.arm.link)));
    }
    out_intrinsics_ = o.out_intrinsics.empty() ? config_.camera.intrinsics_file : fs::path(o.out_intrinsics);
    out_hand_eye_ = o.out_handeye.empty() ? config_.camera.hand_eye_file : fs::path(o.out_handeye);
    report_ = o.report.empty() ? out_intrinsics_.parent_path() / (out_intrinsics_.stem().string() + "_report.png")
                               : fs::path(o.report);

    // The current calibration only plans the poses; what is measured replaces it.
    const CameraIntrinsics guess = load_intrinsics(config_.camera.intrinsics_file);
    camera_name_ = guess.camera_name;
    const HandEyeCalibration guess_x = load_hand_eye(config_.camera.hand_eye_file);
    CalibrationPoseOptions po;
    po.target_base_m = parse_target(o.target);
    po.count = o.views + o.views / 2;  // spares for unreachable poses and views without the board
    po.workspace_min_m = config_.arm.limits.workspace_min_m;
    po.workspace_max_m = config_.arm.limits.workspace_max_m;
    po.seed = o.seed;
    suggested_ = suggest_calibration_poses(po, PinholeCamera(guess), guess_x.T_flange_camera, spec_);
    if (suggested_.size() < static_cast<std::size_t>(po.count))
      std::cout << fmt::format("{} of {} suggested poses lie outside the workspace box or cannot keep the board in view\n",
                               po.count - static_cast<int>(suggested_.size()), po.count);

    hw_ = CellHardware::create(config_);
    hw_->arm().connect();
    hw_->arm().activate();
    image_size_ = {hw_->camera().width_px(), hw_->camera().height_px()};
    std::cout << fmt::format("arm {}, camera {}, board {}x{} inner corners of {} mm near [{}] m\n",
                             hw_->arm().describe(), hw_->camera().describe(),
                             spec_.cols, spec_.rows, spec_.square_mm, o.target);
  }
  ~CellCalibration() { hw_->arm().deactivate(); }

  bool poses_left() const { return next_pose_ < suggested_.size(); }
  std::size_t suggested_count() const { return suggested_.size(); }

  /// Moves to the next reachable suggested pose; false when none is left.
  bool move_to_next() {
    while (next_pose_ < suggested_.size()) {
      const std::size_t k = next_pose_++;
      MotionCommand c;
      c.code = regs::CommandCode::move_joint;
      c.target = ur_pose_from_isometry(suggested_[k].T_base_flange);
      c.speed = o_.joint_speed_rad_s;
      c.acceleration = 2.0 * o_.joint_speed_rad_s;
      for (int attempt = 1;; ++attempt) {
        try {
          // A link that dropped while the wizard waited for a key (no command to
          // fail) leaves the arm inactive: every pose would then be refused as
          // "not active" and skipped. Re-activate first instead.
          if (hw_->arm().lifecycle() != Lifecycle::active) reactivate();
          const std::int32_t seq = hw_->arm().commander().send(c);
          hw_->arm().commander().wait_until_done(seq, 30.0);
          return true;
        } catch (const CommandRejected& e) {
          std::cout << fmt::format("suggested pose {} {}: {} — skipped\n", k + 1, format_ur_pose(c.target), e.what());
          break;
        } catch (const LinkError& e) {
          // A dropped link reconnects by itself but leaves the arm inactive: a
          // short glitch (a loaded PC, a busy network) should not cost the views
          // captured so far, so re-activate and try the same pose again.
          if (attempt >= 3) throw;
          spdlog::warn("suggested pose {}: {}; re-activating the arm and trying again", k + 1, e.what());
          reactivate();
        }
      }
    }
    return false;
  }

  /// Waits for the link to come back and activates the arm, for up to 15 s: a
  /// link that drops again during the activation (a loaded PC) is waited for
  /// again rather than ending the wizard and the views captured so far.
  void reactivate() {
    Arm& arm = hw_->arm();
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    std::string last = arm.last_problem();
    while (std::chrono::steady_clock::now() < end) {
      if (arm.lifecycle() == Lifecycle::active) return;
      if (arm.lifecycle() == Lifecycle::disconnected) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        continue;
      }
      try {
        arm.activate();
      } catch (const LinkError& e) {
        last = e.what();
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }
    throw LinkError(fmt::format("{}: could not be re-activated within 15 s: {}", arm.describe(), last));
  }

  /// Grabs a frame after the arm settled and pairs it with the flange pose at its capture instant.
  Capture capture() {
    std::this_thread::sleep_for(std::chrono::duration<double>(o_.settle_s));
    auto frame = hw_->camera().grab(5.0);
    if (!frame) throw TimeoutError(fmt::format("{}: no frame", hw_->camera().describe()), 5.0);
    std::optional<Eigen::Isometry3d> pose;
    for (int i = 0; i < 300 && !pose; ++i) {
      pose = hw_->pose_history().pose_at(frame->robot_time_s);
      if (!pose) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!pose)
      throw LinkError(fmt::format("no arm pose around the frame's capture time {:.3f} s (arm link {})",
                                  frame->robot_time_s, hw_->arm().describe()));
    Capture c;
    c.name = fmt::format("view_{:02d}", ++capture_counter_);
    c.bgr = frame->bgr;
    c.T_base_flange = *pose;
    const CornerDetection d = detect_checkerboard(frame->bgr, spec_);
    c.found = d.found;
    c.corners_px = d.corners_px;
    return c;
  }

  std::vector<CalibrationView> views(const std::vector<Capture>& caps) const {
    std::vector<CalibrationView> v;
    for (const auto& c : caps)
      if (c.found) v.push_back({c.name, c.corners_px});
    return v;
  }

  /// "view_03: board found | coverage … | rms …"
  void print_capture(const Capture& c, const std::vector<Capture>& caps) const {
    const auto v = views(caps);
    std::cout << fmt::format("{}: {} at {}\n", c.name, c.found ? green("board found") : red("board NOT found"),
                             format_ur_pose(ur_pose_from_isometry(c.T_base_flange)));
    if (v.empty()) return;
    std::cout << fmt::format("  {} views with the board; coverage {}\n", v.size(),
                             coverage_line(coverage_scores(v, spec_, image_size_)));
    if (v.size() >= 3) {
      try {
        IntrinsicsOptions io;
        io.min_views = 3;
        io.drop_outliers = false;
        const auto r = calibrate_intrinsics(v, spec_, image_size_, io);
        std::cout << fmt::format("  running rms {:.4f} px (fx {:.1f} fy {:.1f} cx {:.1f} cy {:.1f})\n", r.report.rms_px,
                                 r.intrinsics.fx_px, r.intrinsics.fy_px, r.intrinsics.cx_px, r.intrinsics.cy_px);
      } catch (const Error& e) {
        std::cout << "  running rms: n/a (" << e.what() << ")\n";
      }
    }
  }

  Computation compute(const std::vector<Capture>& caps) const {
    Computation out;
    out.views = views(caps);
    progress(0, 3, "intrinsics");
    IntrinsicsOptions io;
    io.min_views = 3;
    out.intrinsics = calibrate_intrinsics(out.views, spec_, image_size_, io);
    progress(1, 3, "hand-eye");
    std::vector<HandEyeView> he;
    for (const auto& c : caps) {
      if (!c.found) continue;
      if (std::find(out.intrinsics.view_names.begin(), out.intrinsics.view_names.end(), c.name) ==
          out.intrinsics.view_names.end())
        continue;  // dropped as an outlier by the intrinsics
      he.push_back({c.name, c.T_base_flange, c.corners_px});
    }
    HandEyeOptions ho;
    ho.method = parse_hand_eye_method(o_.method);
    ho.refine = o_.refine;
    ho.robot_accuracy_mm = o_.robot_accuracy_mm;
    ho.robot_accuracy_deg = o_.robot_accuracy_deg;
    out.hand_eye = calibrate_hand_eye(he, out.intrinsics.intrinsics, spec_, ho);
    progress(2, 3, "report");
    progress(3, 3, "done");
    print_intrinsics(out.intrinsics);
    print_hand_eye(out.hand_eye);
    return out;
  }

  void save(const Computation& c, const std::vector<Capture>& caps) const {
    CameraIntrinsics k = c.intrinsics.intrinsics;
    k.camera_name = camera_name_;  // the same camera, now measured
    save_intrinsics(out_intrinsics_, k, IntrinsicsFormat::opencv, c.intrinsics.report);
    save_hand_eye(out_hand_eye_, c.hand_eye.calibration);
    std::cout << "saved " << out_intrinsics_.string() << "\nsaved " << out_hand_eye_.string() << "\n";
    write_report(report_.string(), c.views, c.intrinsics, spec_, image_size_,
                 fmt::format("calibration of {} ({} views)", config_.name, c.views.size()));
    if (!o_.save_views.empty()) save_views(caps);
  }

  /// The captured images and a pose file, for `calibrate intrinsics` / `handeye` later.
  void save_views(const std::vector<Capture>& caps) const {
    const fs::path dir(o_.save_views);
    fs::create_directories(dir);
    std::string poses = "# flange poses of the views in this folder, in file-name order\n# units: m\n# rotation: axis-angle\n";
    for (const auto& c : caps) {
      const fs::path p = dir / (c.name + ".png");
      replace_file_atomically(p, [&](const fs::path& temp) {
        if (!cv::imwrite(temp.string(), c.bgr)) throw Error(fmt::format("{}: cannot write", p.string()));
      });
      const UrPose u = ur_pose_from_isometry(c.T_base_flange);
      poses += fmt::format("{:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", u[0], u[1], u[2], u[3], u[4], u[5]);
    }
    write_file_atomically(dir / "poses.txt", poses);
    std::cout << fmt::format("views and poses.txt saved in {}\n", dir.string());
  }

  int wanted_views() const { return o_.views; }

 private:
  const CalibrateOptions& o_;
  CheckerboardSpec spec_;
  CellConfig config_;
  fs::path out_intrinsics_, out_hand_eye_, report_;
  std::vector<SuggestedPose> suggested_;
  std::size_t next_pose_ = 0;
  std::unique_ptr<CellHardware> hw_;
  cv::Size image_size_;
  int capture_counter_ = 0;
  std::string camera_name_;
};

int found_count(const std::vector<Capture>& caps) {
  int n = 0;
  for (const auto& c : caps) n += c.found ? 1 : 0;
  return n;
}

/// Keys from the terminal one at a time (raw mode, restored on destruction), or,
/// when stdin is not a terminal, line by line: an empty line is Enter, other
/// lines are their characters in order.
class KeyReader {
 public:
  KeyReader() : tty_(isatty(STDIN_FILENO) != 0) {
    if (tty_ && tcgetattr(STDIN_FILENO, &saved_) == 0) {
      termios raw = saved_;
      raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
      raw.c_cc[VMIN] = 1;
      raw.c_cc[VTIME] = 0;
      restore_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
    }
  }
  ~KeyReader() {
    if (restore_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
  }
  KeyReader(const KeyReader&) = delete;
  KeyReader& operator=(const KeyReader&) = delete;

  /// The next key ('\n' for Enter), or std::nullopt at end of input.
  std::optional<char> next() {
    if (tty_) {
      char c = 0;
      while (true) {
        const ssize_t n = ::read(STDIN_FILENO, &c, 1);
        if (n == 1) return c == '\r' ? '\n' : c;
        if (n == 0 || errno != EINTR) return std::nullopt;
      }
    }
    while (pending_.empty()) {
      std::string line;
      if (!std::getline(std::cin, line)) return std::nullopt;
      std::string keys;
      for (char c : line)
        if (c != ' ' && c != '\t' && c != '\r') keys += c;
      if (keys.empty()) return '\n';
      pending_ = keys;
    }
    const char c = pending_.front();
    pending_.erase(0, 1);
    return c;
  }

 private:
  bool tty_;
  bool restore_ = false;
  termios saved_{};
  std::string pending_;
};

}  // namespace

int run_calibrate_auto(const CalibrateOptions& o) {
  CellCalibration cell(o);
  std::vector<Capture> caps;
  progress(0, o.views, "views with the board");
  while (found_count(caps) < o.views && cell.move_to_next()) {
    caps.push_back(cell.capture());
    if (!caps.back().found) std::cout << fmt::format("\n{}: board NOT found — skipped\n", caps.back().name);
    progress(found_count(caps), o.views, fmt::format("views with the board ({} captured)", caps.size()));
  }
  if (found_count(caps) < o.views) {
    std::cout << "\n";
    spdlog::warn("only {} of the {} views wanted have the board (suggested poses exhausted)", found_count(caps), o.views);
  }
  const Computation c = cell.compute(caps);
  cell.save(c, caps);
  return 0;
}

int run_calibrate_wizard(const CalibrateOptions& o) {
  CellCalibration cell(o);
  KeyReader keys;
  std::vector<Capture> caps;
  std::optional<Computation> result;
  bool at_fresh_pose = false;  // after 's': Enter captures here instead of moving on
  std::cout << fmt::format("calibration wizard: {} suggested poses, aim for {} views with the board\n",
                           cell.suggested_count(), o.views)
            << (o.free_drive ? "free-drive: move the arm by hand, then press Enter to capture\n" : "");
  while (true) {
    std::cout << fmt::format("[{} views, {} with the board] keys: Enter capture, s next pose, d drop last, c compute, "
                             "a accept and save, q quit > ",
                             caps.size(), found_count(caps));
    std::cout.flush();
    const auto key = keys.next();
    if (!key) {
      std::cout << "\ninput ended: nothing saved\n";
      return 1;
    }
    std::cout << (*key == '\n' ? std::string("Enter") : std::string(1, *key)) << "\n";
    switch (*key) {
      case '\n': {
        if (!o.free_drive && !at_fresh_pose) {
          if (!cell.move_to_next()) {
            std::cout << "no suggested pose left: press c to compute (or run with --free-drive)\n";
            break;
          }
        }
        at_fresh_pose = false;
        caps.push_back(cell.capture());
        result.reset();
        cell.print_capture(caps.back(), caps);
        break;
      }
      case 's':
        if (cell.move_to_next()) {
          at_fresh_pose = true;
          std::cout << "at the next suggested pose: Enter captures\n";
        } else {
          std::cout << "no suggested pose left\n";
        }
        break;
      case 'd':
        if (caps.empty()) {
          std::cout << "no view to drop\n";
        } else {
          std::cout << "dropped " << caps.back().name << "\n";
          caps.pop_back();
          result.reset();
          if (!caps.empty()) cell.print_capture(caps.back(), caps);
        }
        break;
      case 'c':
      case 'a':
        if (!result) {
          try {
            result = cell.compute(caps);
          } catch (const Error& e) {
            std::cout << red("cannot compute: ") << e.what() << "\n";
            break;
          }
        }
        if (*key == 'a') {
          cell.save(*result, caps);
          return 0;
        }
        std::cout << "a: accept and save, d: drop the last view, Enter: capture more\n";
        break;
      case 'q':
        std::cout << "quit: nothing saved\n";
        return 0;
      default:
        std::cout << fmt::format("unknown key '{}'\n", *key);
    }
  }
}

}  // namespace softpick::cli
