#pragma once
// The simulated cell's scene: conveyor belt, fruit population, lighting,
// distractors, the TRUE eye-in-hand camera, a calibration checkerboard and the
// drop-off bin. Loaded from YAML (config/scenes/*.yaml) with softpick's strict
// reader: every key is validated, unknown keys are errors naming file, line and key.
//
// Frames: everything is in the robot base frame [m] unless a name says otherwise.
// The belt is the plane z = belt.height_m. Belt coordinates (s, w): s along
// belt.direction from belt.centre_xy_m (downstream positive), w across it, positive
// to the left of the direction (direction rotated +90° about base z).
//
// The camera here is the physical one the simulation renders with. It deliberately
// differs from the nominal calibration shipped in calib/ (sim_intrinsics.yaml,
// sim_handeye.yaml) by realistic amounts, so calibrating the cell matters.
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "softpick/vision/camera_model.hpp"

namespace softpick::sim {

/// BGR colour, each channel in [0, 255].
using ColourBgr = Eigen::Vector3d;

struct BeltSpec {
  double height_m = 0.0;                        ///< belt plane z in the base frame [m]
  Eigen::Vector2d centre_xy_m{0.0, -0.40};      ///< point of the centreline where s = 0 [m]
  Eigen::Vector2d direction{1.0, 0.0};          ///< unit vector of travel in base xy
  double speed_m_s = 0.0;                       ///< ≥ 0; 0 = the paper's static table
  double width_m = 0.40;                        ///< across the belt [m]
  double start_m = -0.60;                       ///< upstream end, s [m] (fruit appear here)
  double end_m = 0.60;                          ///< downstream end, s [m] (fruit leave here)
  /// Belt encoder resolution [counts/m]; absent = the belt has no encoder. On a real
  /// UR the encoder is wired to the controller's inputs and read by the robot program
  /// (encoder_get_tick_count); the program copies it to a general-purpose RTDE output
  /// register or a Modbus register for the PC. The sim exposes World::encoder_count().
  std::optional<double> encoder_counts_per_m;
  ColourBgr colour_bgr{60, 135, 50};            ///< mean belt colour under gain 1
  /// Unit vector across the belt (direction rotated +90° about z).
  Eigen::Vector2d across() const { return {-direction.y(), direction.x()}; }
};

struct FruitTypeSpec {
  std::string name;                    ///< apple, orange, lemon, lime or peach
  double diameter_min_mm = 0, diameter_max_mm = 0;  ///< uniform range of the widest diameter
  ColourBgr colour_bgr{0, 0, 0};       ///< base colour (before shading)
  double weight = 1.0;                 ///< relative frequency among the types, > 0
};

struct FruitPopulationSpec {
  /// Moving belt: mean time between arrivals at belt.start_m [s] (> 0).
  double spawn_interval_s = 0;
  /// Moving belt: arrival times jitter by ± this fraction of the interval, [0, 0.9].
  double spawn_jitter = 0.3;
  /// Static table: how many fruit lie on it (placed without overlap).
  int count = 0;
  std::vector<FruitTypeSpec> types;    ///< at least one
  /// Slight ellipsoid: each of the minor horizontal and the vertical semi-axes is
  /// the major one times (1 − q), q uniform in [0, squash_max], squash_max in [0, 0.3].
  double squash_max = 0.08;
  /// Fruit centres are uniform in w ∈ [−lateral_spread_m, +lateral_spread_m].
  double lateral_spread_m = 0.10;
  /// Probability that an arrival is a pair of fruit touching each other, [0, 1].
  double touching_probability = 0.1;
};

/// One hard directional light (the sun through a skylight, a single lamp at the
/// side of the belt): surfaces facing it are lit, the rest gets only the ambient
/// share, so a fruit shows a terminator and casts a shadow on the belt along the
/// light. Brightness of a surface with unit normal n, before the camera gain:
/// ambient + (1 − ambient)·max(0, n·l), l the unit vector towards the light (the
/// belt, n = +z, gets ambient + (1 − ambient)·sin(elevation); base_gain plays the
/// camera's exposure). The light may move during the run: both angles follow
/// angle(t) = angle + sweep·sin(2π t / sweep_period_s).
struct HardLightSpec {
  double azimuth_deg = 0;              ///< towards the light in base xy, from +x towards +y
  double elevation_deg = 30;           ///< above the belt plane; with the sweep within [10, 90]
  double ambient = 0.15;               ///< share reaching surfaces facing away, [0, 0.9]
  double azimuth_sweep_deg = 0;        ///< amplitude of the azimuth's sweep, [0, 180]
  double elevation_sweep_deg = 0;      ///< amplitude of the elevation's sweep
  double sweep_period_s = 60;          ///< > 0
  /// Unit vector towards the light at time t_s (base frame).
  Eigen::Vector3d direction_at(double t_s) const;
};

struct LightingSpec {
  double base_gain = 1.0;              ///< multiplies every pixel, (0, 4]
  double variation_amplitude = 0.0;    ///< gain = base·(1 + A·sin(2π t / period)), A in [0, 0.9]
  double variation_period_s = 60.0;    ///< > 0
  /// Absent: the diffuse lighting every scene had before (a soft key light, no
  /// cast shadows; the frames do not change when this is not given).
  std::optional<HardLightSpec> hard_light;
  /// Gain at time t_s.
  double gain_at(double t_s) const;
};

struct DistractorSpec {
  int leaves = 0;                      ///< leaves lying on the belt (per texture loop)
  int stains = 0;                      ///< stains on the belt (per texture loop)
};

struct TrueCameraSpec {
  CameraIntrinsics intrinsics;         ///< what the lens really does (k1 k2 p1 p2 k3)
  Eigen::Isometry3d T_flange_camera = Eigen::Isometry3d::Identity();  ///< p_flange = T · p_camera
  double exposure_s = 0.004;           ///< motion blur length = belt speed × exposure
  double noise_sigma = 1.5;            ///< Gaussian sensor noise, grey levels
};

struct CheckerboardSpec {
  bool enabled = false;
  int cols = 11;                       ///< inner corners along the board's x
  int rows = 8;                        ///< inner corners along the board's y
  double square_mm = 9.55;
  double margin_mm = 12.0;             ///< white border around the outer squares
  /// Board frame: origin at the first inner corner, x along cols, y along rows, the
  /// printed side faces +z. Inner corner (i, j) is at (i·square, j·square, 0).
  Eigen::Isometry3d T_base_board = Eigen::Isometry3d::Identity();
  /// Base-frame position of inner corner (col i, row j) [m].
  Eigen::Vector3d corner_base_m(int i, int j) const;
};

struct BinSpec {
  Eigen::Vector3d centre_m{0.30, 0.05, 0.10};  ///< drop-off point above the bin [m]
  Eigen::Vector2d size_m{0.30, 0.20};          ///< opening, base x by y [m]
};

/// The cell's air supply to the soft gripper, when the scene sets it (its
/// regulator): otherwise SoftGripperParams' 50 kPa.
struct AirSupplySpec {
  std::optional<double> pressure_kpa;
};

struct Scene {
  std::string name;
  std::filesystem::path file;          ///< where it was loaded from (empty if built in code)
  std::uint32_t seed = 1;              ///< default seed; a run's --seed overrides it
  BeltSpec belt;
  FruitPopulationSpec fruit;
  LightingSpec lighting;
  DistractorSpec distractors;
  TrueCameraSpec camera;
  CheckerboardSpec checkerboard;
  BinSpec bin;
  AirSupplySpec air_supply;

  bool is_static() const { return belt.speed_m_s == 0.0; }
};

/// Loads and validates a scene file. Throws ConfigError (file, line, dotted key) for
/// a missing file, bad YAML, a missing or out-of-range value or an unknown key.
Scene load_scene(const std::filesystem::path& path);

/// The fruit types softpick knows (the keys allowed under fruit.types).
const std::vector<std::string>& known_fruit_types();

}  // namespace softpick::sim
