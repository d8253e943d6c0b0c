#include "softpick/bringup/cell_hardware.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "softpick/arm/links.hpp"
#include "softpick/calib/calibration_files.hpp"
#include "softpick/camera/videocapture_camera.hpp"
#include "softpick/cell/monitor_feedback.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/gripper/make_valve.hpp"
#include "softpick/gripper/robot_output_valve.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/sim_cell.hpp"

namespace softpick {
namespace {

std::unique_ptr<Camera> make_real_camera(const CameraConfig& camera, const PoseHistory& history);
std::unique_ptr<StereoCamera> make_stereo_camera(const MonitorConfig& m, sim::SimCell* sim, const PoseHistory& history);
std::unique_ptr<GraspFeedback> make_monitor_feedback(const CellConfig& config, StereoCamera& stereo);

ValveSafeState safe_state_of(const ValveConfig& v) {
  return v.safe_state == ValveSafeStateKind::vent ? ValveSafeState::vent : ValveSafeState::hold;
}

}  // namespace

ScriptValve robot_output_wiring(const ValveConfig& v) {
  if (v.kind != ValveKind::robot_output) return {};
  return ScriptValve{v.output == RobotOutputKind::standard ? ScriptValveOutput::standard : ScriptValveOutput::tool,
                     v.pin, v.safe_state == ValveSafeStateKind::vent};
}

CellHardware::~CellHardware() = default;

std::unique_ptr<CellHardware> CellHardware::create(const CellConfig& config, const LinkOverrides& o) {
  std::unique_ptr<CellHardware> hw(new CellHardware());
  ArmConfig arm = config.arm;
  std::string host = o.host.value_or(arm.host);
  int rtde_port = arm.rtde_port, modbus_port = arm.modbus_port, script_port = arm.script_port;
  // 0 asks the in-process sim for a free port; any other controller listens on UR's 29999.
  int dashboard_port = arm.dashboard_port == 0 ? arm::DashboardClient::kDefaultPort : arm.dashboard_port;

  const bool in_process_sim = arm.link == ArmLink::sim && !o.host;
  if (o.link) arm.link = *o.link;
  if (arm.link == ArmLink::sim) arm.link = ArmLink::rtde;  // the simulated cell is driven over RTDE by default
  if (in_process_sim) {
    const auto scene_file = config.sim.scene_file.empty() ? default_scene_path() : config.sim.scene_file;
    sim::SimCellOptions so;
    so.controller.bind_host = "127.0.0.1";
    so.controller.rtde_port = config.arm.rtde_port;
    so.controller.modbus_port = config.arm.modbus_port;
    so.controller.script_port = config.arm.script_port;
    so.controller.dashboard_port = config.arm.dashboard_port;
    so.controller.initial_flange_pose = config.look_pose;
    so.seed = config.sim.seed;
    so.camera_max_fps = config.sim.camera_max_fps;
    so.camera_latency_s = config.sim.camera_latency_s;
    if (config.valve.kind == ValveKind::robot_output) so.valve_output = robot_output_wiring(config.valve);
    hw->sim_ = std::make_unique<sim::SimCell>(sim::load_scene(scene_file), so);
    auto& c = hw->sim_->controller();
    host = c.host();
    rtde_port = c.rtde_port();
    modbus_port = c.modbus_port();
    script_port = c.script_port();
    dashboard_port = c.dashboard_port();
    spdlog::info("simulated cell '{}' (seed {}): rtde {}:{}, modbus {}:{}, program {}:{}, dashboard {}:{}",
                 hw->sim_->scene().name, hw->sim_->seed(), host, rtde_port, host, modbus_port, host, script_port, host,
                 dashboard_port);
  }
  if (o.port) (arm.link == ArmLink::modbus ? modbus_port : rtde_port) = *o.port;
  const ScriptValve robot_valve = robot_output_wiring(config.valve);
  hw->arm_ = make_arm(arm, host, rtde_port, modbus_port, script_port, robot_valve);
  hw->history_ = std::make_unique<PoseHistory>();
  hw->dashboard_ = std::make_unique<arm::DashboardClient>(host, dashboard_port, config.recovery.dashboard_timeout_s);

  // The valve and camera of the simulated cell drive/see its world; a sim valve
  // without it (an external softpick-sim) is the stand-alone simulated valve.
  if (hw->sim_ && config.valve.kind == ValveKind::sim) {
    hw->valve_ = hw->sim_->make_valve(safe_state_of(config.valve));
  } else if (config.valve.kind == ValveKind::robot_output) {
    Arm* arm_ptr = hw->arm_.get();  // the valve is declared after the arm: destroyed first
    const double confirm_s = config.valve.confirm_timeout_s;
    hw->valve_ = std::make_unique<RobotOutputValve>(
        fmt::format("{} digital output {}", to_string(robot_valve.output), robot_valve.pin), safe_state_of(config.valve),
        [arm_ptr, confirm_s](bool energised) { arm_ptr->set_valve_output(energised, confirm_s); });
    hw->valve_->configure();
  } else {
    hw->valve_ = make_valve(config.valve);
  }
  if (!o.with_camera) {
    // arm/valve tools: no camera role
  } else if (config.camera.kind == CameraKind::sim) {
    if (!hw->sim_)
      throw InputError(fmt::format("{}: camera.kind is sim, which needs the in-process simulated cell (arm.link: "
                                   "sim without --host); for an external cell configure a v4l2 or folder camera",
                                   config.file.string()));
    hw->camera_ = hw->sim_->make_camera();
  } else {
    hw->camera_ = make_real_camera(config.camera, *hw->history_);
  }
  if (config.monitor.enabled && o.with_camera) {
    hw->stereo_ = make_stereo_camera(config.monitor, hw->sim_.get(), *hw->history_);
    hw->feedback_ = make_monitor_feedback(config, *hw->stereo_);
    spdlog::info("grasp feedback: stereo deformation monitor on {} (ease at {} mm, abort at {} mm)",
                 hw->stereo_->describe(), config.monitor.ease_at_mm, config.monitor.abort_at_mm);
  }
  hw->recorder_ = std::make_unique<PoseHistoryRecorder>(hw->arm_->reader(), *hw->history_);
  return hw;
}

namespace {

/// A real camera (V4L2, GStreamer, a network stream, a folder replayed live)
/// through the newest-frame VideoCapture reader, its frames stamped on the robot
/// clock the pose history keeps. Its size must be the calibration's.
std::unique_ptr<Camera> make_real_camera(const CameraConfig& camera, const PoseHistory& history) {
  const CameraIntrinsics intrinsics = load_intrinsics(camera.intrinsics_file);
  if (intrinsics.image_width_px != camera.width_px || intrinsics.image_height_px != camera.height_px)
    throw InputError(fmt::format("camera: width_px × height_px is {}x{}, but the intrinsics {} were calibrated at "
                                 "{}x{}: set the camera to the calibrated size, or calibrate at this one",
                                 camera.width_px, camera.height_px, camera.intrinsics_file.string(),
                                 intrinsics.image_width_px, intrinsics.image_height_px));
  auto cam = std::make_unique<VideoCaptureCamera>(
      videocapture_options_from_config(camera),
      [&history](std::chrono::steady_clock::time_point at) { return history.robot_time_of(at); });
  return cam;
}

/// The monitor's stereo pair, chosen by monitor.source: the simulated cell's rig
/// (only with the in-process sim), two live cameras stamped on the robot clock,
/// or two folders of recorded pairs.
std::unique_ptr<StereoCamera> make_stereo_camera(const MonitorConfig& m, sim::SimCell* sim, const PoseHistory& history) {
  switch (m.source) {
    case StereoSourceKind::sim:
      if (!sim)
        throw InputError("monitor.source: sim needs the in-process simulated cell (arm.link: sim); on a real cell "
                         "use cameras or folders");
      return sim->make_stereo_camera();
    case StereoSourceKind::folders: return open_recorded_stereo(m.left, m.right);
    case StereoSourceKind::cameras: break;
  }
  const auto live = [&](const std::string& source, const char* name) {
    VideoCaptureOptions o;
    o.source = source;
    o.name = name;
    o.width_px = m.width_px;
    o.height_px = m.height_px;
    return std::make_unique<VideoCaptureCamera>(
        o, [&history](std::chrono::steady_clock::time_point at) { return history.robot_time_of(at); });
  };
  return std::make_unique<PairedCameras>(live(m.left, "monitor left"), live(m.right, "monitor right"));
}

std::unique_ptr<GraspFeedback> make_monitor_feedback(const CellConfig& config, StereoCamera& stereo) {
  const MonitorConfig& m = config.monitor;
  monitor::StereoRectifier rectifier =
      m.rectified ? monitor::rectified_input(m.focal_px, m.baseline_m, cv::Size(m.width_px, m.height_px), m.cx_offset_px)
                  : monitor::load_stereo_rectifier(m.stereo_file);
  MonitorFeedbackSettings s;
  s.ease_at_mm = m.ease_at_mm;
  s.abort_at_mm = m.abort_at_mm;
  s.min_ease_interval_s = m.min_ease_interval_s;
  s.ease_vent_s = m.ease_vent_s;
  if (m.roi_px[2] > 0) s.roi_px = cv::Rect(m.roi_px[0], m.roi_px[1], m.roi_px[2], m.roi_px[3]);
  s.fruit_centre_gripper_m = Eigen::Vector3d(0, 0, config.picking.tool_length_m);
  s.options.T_gripper_rect = load_hand_stereo(m.hand_stereo_file).T_gripper_rect;
  s.options.disparity.matcher = m.matcher == "sgbm" ? monitor::Matcher::semi_global : monitor::Matcher::block_matching;
  s.options.disparity.min_disparity_px = m.min_disparity_px;
  s.options.disparity.num_disparities_px = m.num_disparities_px;
  s.options.disparity.block_size_px = m.block_size_px;
  s.options.mesh.step_px = m.grid_step_px;
  s.measures_file = m.measures_file;
  return std::make_unique<StereoMonitorFeedback>(stereo, std::move(rectifier), std::move(s));
}

}  // namespace
}  // namespace softpick
