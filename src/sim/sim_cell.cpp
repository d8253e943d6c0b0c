#include "softpick/sim/sim_cell.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include "softpick/core/errors.hpp"
#include "softpick/gripper/sim_valve.hpp"
#include "softpick/sim/sim_camera.hpp"

namespace softpick::sim {
namespace {
// How far the closing fingers shove a fruit they hit [m].
constexpr double kKnockPushMinM = 0.02;
constexpr double kKnockPushMaxM = 0.05;
}  // namespace

BinRegion bin_region(const Scene& scene) {
  BinRegion b;
  b.centre_xy_m = scene.bin.centre_m.head<2>();
  b.half_size_xy_m = scene.bin.size_m / 2;
  b.top_z_m = scene.belt.height_m;  // released anywhere above the footprint, the fruit falls in
  return b;
}

// ---- CellModel ----------------------------------------------------------------------

CellModel::CellModel(Scene scene, std::uint32_t seed, SoftGripperParams gripper)
    : world_(std::move(scene), seed), gripper_(std::move(gripper)), bin_(bin_region(world_.scene())), seed_(seed) {
  world_.set_on_removed([this](const RemovedFruit& r) { on_removed(r); });
  for (const auto& f : world_.fruits()) max_id_seen_ = std::max(max_id_seen_, f.id);
}

void CellModel::on_removed(const RemovedFruit& r) {
  if (r.reason != kLeftBelt) return;  // our own removals are recorded where they happen
  FateRecord rec;
  rec.fruit_id = static_cast<int>(r.fruit.id);
  rec.fate = Fate::left_belt;
  rec.time_s = r.time_s;
  rec.fruit_type = r.fruit.type;
  score_.record(std::move(rec));
}

void CellModel::valve_command(bool inflate, double robot_time_s) { gripper_.command(inflate, robot_time_s); }

void CellModel::step(double robot_time_s, const Eigen::Isometry3d& flange,
                     const Eigen::Vector3d& flange_velocity_m_s) {
  world_.advance_to(robot_time_s);
  candidates_.clear();
  for (const auto& f : world_.fruits()) {
    max_id_seen_ = std::max(max_id_seen_, f.id);
    candidates_.push_back(GraspCandidate{static_cast<int>(f.id), f.position_m, 2 * f.semi_axes_m.x(),
                                         2 * f.semi_axes_m.z()});
  }
  for (const auto& r : world_.removed()) max_id_seen_ = std::max(max_id_seen_, r.fruit.id);

  const GripperStepResult res = gripper_.step(robot_time_s, flange, flange_velocity_m_s, candidates_);
  if (res.release) {
    const ReleaseEvent& rel = *res.release;
    FateRecord rec;
    rec.fruit_id = rel.fruit_id;
    rec.fate = fate_of_release(rel, bin_);
    rec.time_s = rel.time_s;
    if (held_grasp_) {
      rec.fruit_type = held_grasp_->type;
      rec.grasp_time_s = held_grasp_->time_s;
      rec.fruit_centre_m = held_grasp_->fruit_centre_m;
      rec.grasp_point_m = held_grasp_->grasp_point_m;
    }
    held_grasp_.reset();
    score_.record(std::move(rec));
  }
  if (res.grasp) {
    const GraspEvent& g = *res.grasp;
    const Fruit* f = g.fruit_id >= 0 ? world_.find_fruit(static_cast<std::uint64_t>(g.fruit_id)) : nullptr;
    const std::string type = f ? f->type : std::string();
    if (g.outcome == GraspOutcome::captured) {
      held_grasp_ = GraspInfo{g.time_s, g.fruit_centre_m, g.grasp_point_m, type};
      world_.remove_fruit(static_cast<std::uint64_t>(g.fruit_id), "grasped");
    } else {
      FateRecord rec;
      rec.fruit_id = g.fruit_id;
      rec.fate = g.outcome == GraspOutcome::knocked ? Fate::knocked : Fate::missed;
      if (g.outcome == GraspOutcome::knocked && g.fruit_id >= 0)
        push_aside(static_cast<std::uint64_t>(g.fruit_id), g.grasp_point_m);
      rec.time_s = g.time_s;
      rec.fruit_type = type;
      rec.grasp_time_s = g.time_s;
      rec.grasp_point_m = g.grasp_point_m;
      if (g.fruit_id >= 0) rec.fruit_centre_m = g.fruit_centre_m;
      score_.record(std::move(rec));
    }
  }
}

void CellModel::push_aside(std::uint64_t fruit_id, const Eigen::Vector3d& grasp_point_m) {
  Fruit* f = world_.find_fruit(fruit_id);
  if (f == nullptr) return;
  // Seeded by (run seed, fruit id): the same knock always lands the fruit in the
  // same place, independent of how many other fruit were knocked before.
  std::seed_seq seq{seed_, static_cast<std::uint32_t>(fruit_id), static_cast<std::uint32_t>(fruit_id >> 32), 0x6b6eu};
  std::mt19937 rng(seq);
  const double push_m = std::uniform_real_distribution<double>(kKnockPushMinM, kKnockPushMaxM)(rng);
  const double jitter_rad = std::uniform_real_distribution<double>(-0.3, 0.3)(rng);
  // Away from the gripper axis in the horizontal plane; a fruit hit dead centre
  // goes a seeded way.
  Eigen::Vector2d away = f->position_m.head<2>() - grasp_point_m.head<2>();
  if (away.norm() < 1e-3) {
    const double a = std::uniform_real_distribution<double>(-M_PI, M_PI)(rng);
    away = Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  away = Eigen::Rotation2Dd(jitter_rad) * away.normalized();
  Eigen::Vector3d p = f->position_m;
  p.head<2>() += push_m * away;
  // It stays on the belt (or table): the side rails stop it.
  const double half_w = 0.5 * world_.scene().belt.width_m - f->semi_axes_m.x();
  const double w = world_.belt_coordinates_w(p);
  if (half_w > 0 && std::fabs(w) > half_w) {
    const Eigen::Vector2d across = world_.scene().belt.across();
    p.head<2>() -= (w - std::copysign(half_w, w)) * across;
  }
  f->position_m = p;
}

Score CellModel::score() const {
  Score s = score_;
  s.set_fruit_seen(static_cast<int>(max_id_seen_));
  s.set_duration_s(world_.time_s());
  return s;
}

// ---- SimCell ------------------------------------------------------------------------

struct SimCell::Shared {
  Shared(Scene scene, std::uint32_t seed, SoftGripperParams gripper)
      : model(std::move(scene), seed, std::move(gripper)) {}

  mutable std::mutex mu;
  CellModel model;                        // guarded by mu
  SimController* controller = nullptr;    // guarded by mu; null once the cell is gone
  bool stepping = false;                  // guarded by mu: the clock mapping below is live
  double last_robot_s = 0;                // guarded by mu
  std::chrono::steady_clock::time_point last_steady{};  // guarded by mu
  bool step_error_logged = false;         // guarded by mu
  std::uint32_t valve_output_mask = 0;    // the digital output bit the valve hangs on (0: none)
  bool valve_output_on = false;           // guarded by mu: that bit at the latest step

  /// Robot time of a steady-clock instant, from the latest step (valid to a cycle).
  double robot_time_of(std::chrono::steady_clock::time_point at) const {
    if (!stepping) return last_robot_s;
    const double dt = std::chrono::duration<double>(at - last_steady).count();
    return last_robot_s + std::max(0.0, dt);
  }
};

namespace {
/// The gripper as the scene's air supply drives it.
SoftGripperParams gripper_for(const Scene& scene, SoftGripperParams gripper) {
  if (scene.air_supply.pressure_kpa) gripper.supply_pressure_kpa = *scene.air_supply.pressure_kpa;
  return gripper;
}
}  // namespace

SimCell::SimCell(Scene scene, SimCellOptions options)
    : scene_(std::move(scene)),
      seed_(options.seed.value_or(scene_.seed)),
      camera_max_fps_(options.camera_max_fps),
      camera_latency_s_(options.camera_latency_s),
      shared_(std::make_shared<Shared>(scene_, seed_, gripper_for(scene_, options.gripper))),
      controller_(std::make_unique<SimController>(options.controller)) {
  Shared* s = shared_.get();  // outlives the controller: the cell stops it before letting go of shared_
  {
    std::lock_guard lock(s->mu);
    s->controller = controller_.get();
    const auto& out = options.valve_output;
    if (out.output != ScriptValveOutput::none)
      s->valve_output_mask = 1u << ((out.output == ScriptValveOutput::tool ? 16 : 0) + out.pin);
  }
  controller_->set_step_callback([s](const SimArmSnapshot& snap) {
    // The controller's thread: nothing may escape into it.
    std::lock_guard lock(s->mu);
    s->last_robot_s = snap.robot_time_s;
    s->last_steady = std::chrono::steady_clock::now();
    s->stepping = true;
    // The robot program drives the valve output: the fingers follow it on the robot clock.
    const bool on = s->valve_output_mask != 0 && (snap.digital_output_bits & s->valve_output_mask) != 0;
    try {
      if (on != s->valve_output_on) {
        s->valve_output_on = on;
        s->model.valve_command(on, snap.robot_time_s);
      }
      s->model.step(snap.robot_time_s, snap.flange, snap.linear_velocity_m_s);
    } catch (const std::exception& e) {
      if (!s->step_error_logged) spdlog::error("sim cell: world step at {:.3f} s failed: {}", snap.robot_time_s, e.what());
      s->step_error_logged = true;
    }
  });
}

SimCell::~SimCell() {
  stop();
  std::lock_guard lock(shared_->mu);
  shared_->controller = nullptr;
}

void SimCell::stop() {
  controller_->stop();  // joins the control thread (which takes shared_->mu): never call with mu held
  std::lock_guard lock(shared_->mu);
  shared_->stepping = false;
}

Score SimCell::score() const {
  std::lock_guard lock(shared_->mu);
  return shared_->model.score();
}

double SimCell::gripper_pressure_kpa() const {
  std::lock_guard lock(shared_->mu);
  return shared_->model.gripper().pressure_kpa_at(shared_->model.time_s());
}

std::unique_ptr<Valve> SimCell::make_valve(ValveSafeState safe_state) {
  auto valve = std::make_unique<SimValve>(safe_state, "sim gripper valve");
  std::weak_ptr<Shared> weak = shared_;
  valve->set_observer([weak](const ValveTransition& t) {
    const auto s = weak.lock();
    if (!s) return;  // the cell is gone: there is no gripper to drive
    std::lock_guard lock(s->mu);
    // The valve writes on the controller code's thread with a steady-clock
    // stamp; the model runs on the robot clock, mapped from the latest step.
    s->model.valve_command(t.energised, s->robot_time_of(t.at));
  });
  return valve;
}

std::unique_ptr<Camera> SimCell::make_camera() {
  std::weak_ptr<Shared> weak = shared_;
  auto locked = [weak](const char* what) {
    auto s = weak.lock();
    if (!s) throw HardwareError(fmt::format("sim camera: {}: the simulated cell is gone", what));
    return s;
  };
  SimCameraSource src;
  src.robot_time_s = [locked]() {
    const auto s = locked("clock");
    std::lock_guard lock(s->mu);
    if (!s->controller) throw HardwareError("sim camera: clock: the simulated controller is gone");
    return s->controller->robot_time_s();
  };
  // Only a copy of the fruit and the pose is taken under the cell's lock: the
  // render itself (milliseconds) must not stall the 500 Hz step, which takes
  // that lock. The copy is the state at one robot time, so the frame is the same
  // as rendering under the lock. `fruits` is reused from frame to frame.
  src.render_now = [locked, fruits = std::vector<Fruit>()](Renderer& renderer, cv::Mat& out,
                                                           std::uint64_t frame_index) mutable {
    const auto s = locked("render");
    double t = 0, world_t = 0;
    Eigen::Isometry3d flange;
    {
      std::lock_guard lock(s->mu);
      if (!s->controller) throw HardwareError("sim camera: render: the simulated controller is gone");
      // The world may have been stepped to just after the controller's clock was read.
      t = std::max(s->controller->robot_time_s(), s->model.time_s());
      flange = s->controller->flange_pose_at(t);
      const auto& now = s->model.world().fruits();
      fruits.assign(now.begin(), now.end());
      world_t = s->model.time_s();
    }
    renderer.render_into(out, fruits, world_t, flange, t, frame_index);
    return t;
  };
  SimCameraOptions camera_options;
  camera_options.max_fps = camera_max_fps_;
  camera_options.delivery_latency_s = camera_latency_s_;
  return std::make_unique<SimCamera>(scene_, seed_, std::move(src), std::move(camera_options));
}

namespace {

// The stereo rig's view of the cell: what the fingers hold or close on, as the
// gripper sees it, rendered outside the cell's lock.
class SimStereoCamera final : public StereoCamera {
 public:
  using Snapshot = std::function<std::optional<double>(HeldFruitState&)>;
  SimStereoCamera(StereoRigSpec spec, double max_fps, Snapshot snapshot)
      : renderer_(std::move(spec)), period_(1.0 / std::max(max_fps, 0.1)), snapshot_(std::move(snapshot)) {}

  std::optional<StereoFrame> grab(double timeout_s) override {
    // Pace like a camera: a pair every period, or none within the timeout.
    const auto now = std::chrono::steady_clock::now();
    const auto due = last_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(period_));
    if (due > now) {
      if (due - now > std::chrono::duration<double>(timeout_s)) {
        std::this_thread::sleep_for(std::chrono::duration<double>(timeout_s));
        return std::nullopt;
      }
      std::this_thread::sleep_until(due);
    }
    last_ = std::chrono::steady_clock::now();
    HeldFruitState fruit;
    const std::optional<double> t = snapshot_(fruit);
    if (!t) throw HardwareError("sim stereo camera: the simulated cell is gone");
    fruit.frame_index = index_;
    StereoFrame f;
    renderer_.render(fruit, f.left_bgr, f.right_bgr);
    f.robot_time_s = *t;
    f.index = index_++;
    return f;
  }
  std::string describe() const override { return "simulated stereo rig on the gripper"; }

 private:
  StereoRigRenderer renderer_;
  double period_;
  Snapshot snapshot_;
  std::chrono::steady_clock::time_point last_{};
  std::uint64_t index_ = 0;
};

}  // namespace

std::unique_ptr<StereoCamera> SimCell::make_stereo_camera(StereoRigSpec spec, double max_fps) {
  std::weak_ptr<Shared> weak = shared_;
  spec.grasp_point_m = shared_->model.gripper().params().tool_length_m;
  // Colours of the fruit seen near the fingers, by id: a held fruit has left the
  // world (and its colour with it) but looks the same in the gripper.
  auto colours = std::make_shared<std::map<int, ColourBgr>>();
  auto snapshot = [weak, colours](HeldFruitState& out) -> std::optional<double> {
    const auto s = weak.lock();
    if (!s) return std::nullopt;
    std::lock_guard lock(s->mu);
    if (!s->controller) return std::nullopt;
    const double t = s->model.time_s();
    const Eigen::Isometry3d flange = s->controller->flange_pose_at(t);
    const SoftGripper& gripper = s->model.gripper();
    const Eigen::Vector3d grasp_point = flange * Eigen::Vector3d(0, 0, gripper.params().tool_length_m);
    std::optional<GraspCandidate> fruit;
    if (gripper.held()) {
      fruit = gripper.held()->fruit;
      fruit->centre_m = gripper.held()->centre_m;
    } else {
      double best = 0.05;
      for (const Fruit& f : s->model.world().fruits()) {
        const double d = (f.position_m - grasp_point).norm();
        if (d < best) {
          best = d;
          fruit = GraspCandidate{static_cast<int>(f.id), f.position_m, f.diameter_mm * 1e-3, 2 * f.semi_axes_m.z()};
          (*colours)[static_cast<int>(f.id)] = f.colour_bgr;
        }
      }
    }
    if (!fruit) {
      out.centre_offset_m = Eigen::Vector3d(0, 0, 1.0);  // nothing in the fingers: out of the rig's view
      return t;
    }
    out.diameter_m = fruit->diameter_m;
    out.height_m = fruit->height_m;
    const auto c = colours->find(fruit->fruit_id);
    if (c != colours->end()) out.colour_bgr = c->second;
    out.texture_seed = static_cast<std::uint32_t>(fruit->fruit_id);
    out.centre_offset_m = flange.inverse() * fruit->centre_m - Eigen::Vector3d(0, 0, gripper.params().tool_length_m);
    out.squeeze_mm = squeeze_mm_at_pressure(gripper, fruit->diameter_m, gripper.pressure_kpa_at(t));
    return t;
  };
  return std::make_unique<SimStereoCamera>(std::move(spec), max_fps, std::move(snapshot));
}

}  // namespace softpick::sim
