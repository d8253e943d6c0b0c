#pragma once
// The stereo deformation monitor's camera pair, simulated (issue 14): two cameras
// on a bracket of the gripper watch the fruit held between the two soft fingers,
// as the paper's stereo pair watches the object in the Barrett hand. Both images
// are ray cast: the fruit is a shaded ellipsoid with a fine seeded skin texture,
// flattened at the two contacts by the squeeze, the fingers are soft grey pads
// that wrap a little around it, and behind them is a plain backdrop.
//
// Frames. The gripper frame G is the flange (tool) frame of soft_gripper.hpp: z
// along the gripper axis towards the fingertips, the grasp point (the held fruit's
// nominal centre) at z = grasp_point_m (= SoftGripperParams::tool_length_m). The
// two fingers close along ±x. Camera frames are OpenCV's (x right, y down, z
// forward); the "rig frame" is a camera frame at the mid-point of the two optical
// centres with the rig's viewing direction.
//
// The rig (the defaults, chosen so that block matching has an easy job and the
// contacts are where the monitor can measure them):
//  * It looks at the grasp point horizontally from −y, perpendicular to the
//    closing axis: the two contacts lie at the left and right ends of the fruit's
//    silhouette, so a squeeze narrows it. Image right is gripper −x, image down is
//    gripper +z (towards the fingertips: the fingers come down from the top).
//    view_yaw_deg swings the rig round the gripper axis to see a contact face
//    obliquely instead.
//  * Baseline 60 mm along image x, the rig's mid-point standoff_m = 0.25 m from the
//    grasp point; parallel optical axes (toe_in_deg = 0) and no distortion, so the
//    raw pair IS a rectified pair: one focal length, the same principal point in
//    both, rows aligned, disparity d = f·B/Z. A 70 mm fruit is ≈ 160 px wide and
//    its disparities run from ≈ 156 px (its front, Z ≈ 0.215 m) to ≈ 135 px (its
//    limb): a block matcher wants minDisparity ≈ 112 with 64 disparities (or 176
//    from 0). The views are 15° apart, so patches near the limb are sheared
//    between them.
//  * 640×480 px with f = 560 px (59° horizontal field of view); qvga(): 320×240
//    with f = 280 px. Toe-in and distortion may be set (for tests of a calibration
//    that rectifies); the true intrinsics and poses are then in StereoRigTruth.
//  * Light: one diffuse key light from above, on the cameras' side, plus ambient
//    (Lambert only, no highlight: a matte skin looks the same from both cameras,
//    as block matching assumes). No antialiasing: edges are sampled at pixel centres.
//
// The held fruit: an ellipsoid centred at the grasp point (+ centre_offset_m) with
// semi-axes (diameter/2, diameter/2, height/2) along G's (x, y, z), clipped by the
// two contact planes x = centre ± (diameter/2 − squeeze): the contact faces are
// flat discs where the finger pads press (no bulge elsewhere: a few mm of squeeze
// of a 70 mm fruit removes < 1 % of its volume). The skin texture (speckle, pores,
// lenticels and a low-frequency mottle, modulating the fruit's colour by ±30 %) is
// a cube map over the ellipsoid's normalized directions, so it sticks to the
// surface and both cameras see the same skin; seeded by texture_seed. Making a
// skin takes ≈ 15 ms (once per fruit: the last one is cached); a 640×480 pair then
// renders in ≈ 3 ms on one core (ray casting only the fruit's and fingers' boxes).
//
// Fingers: each is a box outward of its contact plane (thickness_m), width_m across
// (G's y), from above_centre_m above the fruit's centre to below_centre_m under it,
// and wrap_m inward of the contact plane wherever the fruit is not: the soft pad
// conforms to the fruit and hides a band of its surface next to the contact, as the
// paper's Barrett fingers hide the surface around their contacts.
//
// Truth (depth, the surface point of every pixel, the contacts, the true camera
// poses) is in StereoRigTruth, for tests and scoring only: what a controller gets
// is render()'s two images.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <vector>

#include "softpick/sim/scene.hpp"
#include "softpick/sim/soft_gripper.hpp"
#include "softpick/vision/camera_model.hpp"

namespace softpick::sim {

/// How a held fruit gives under the fingers: a linear stiffness from the first
/// touch, tied to the gripper's damage table so that the fruit is indented by
/// damage_squeeze_mm exactly at the pressure SoftGripper calls damaging:
///   squeeze_mm = damage_squeeze_mm · (p − p_contact) / (p_damage − p_contact)  for p > p_contact,
///   0 below contact (and when the fingertips never reach the fruit),
///   capped at max_squeeze_fraction × the fruit's radius (the fingers bottom out),
/// with p_contact = SoftGripper::contact_pressure_kpa(d), p_damage =
/// SoftGripper::damage_pressure_kpa(d). So "squeezed more than damage_squeeze_mm"
/// ⇔ "damaged" (while the cap stays above damage_squeeze_mm: fruit ≥ 23 mm). With
/// the default gripper at its 50 kPa supply: 70 mm fruit touch at 15 kPa, would be
/// damaged at 85 kPa and are squeezed 2.2 mm; 45 mm fruit 3.6 mm (damage at 55
/// kPa); 40 mm fruit 5.2 mm, past the 4.5 mm bruise (damage at 48 kPa).
struct FruitSqueezeModel {
  double damage_squeeze_mm = 4.5;    ///< indentation at the damage pressure [mm], > 0
  double max_squeeze_fraction = 0.4;  ///< cap, × the fruit's radius, in (0, 0.9)
};

/// Linear stiffness of the model above [kPa per mm of indentation]; +∞ when the
/// fruit is damaged at the touch (p_damage ≤ p_contact). Throws InputError for a
/// diameter that is not finite and > 0 or a bad model.
double fruit_stiffness_kpa_per_mm(const SoftGripper& gripper, double diameter_m, const FruitSqueezeModel& model = {});
/// Indentation of each contact [mm] at this gripper pressure (see FruitSqueezeModel).
double squeeze_mm_at_pressure(const SoftGripper& gripper, double diameter_m, double pressure_kpa,
                              const FruitSqueezeModel& model = {});

struct StereoFingerSpec {
  /// The dent's shape. 0: a rigid pad, the fruit is clipped by flat contact faces.
  /// > 0: a soft pad that conforms, the fruit's radius towards direction u shrinks
  /// by squeeze · w², w = (cos∠(u, ±x) − cos α)/(1 − cos α) within α of the closing
  /// axis: the full squeeze at the contact, smoothly nothing at α, so the dent is
  /// wider than the pad and shows beside it (what the monitor can measure).
  double dent_half_angle_deg = 0;
  double width_m = 0.032;         ///< across the pad (G's y)
  double thickness_m = 0.010;     ///< outward of the contact plane (G's x)
  double wrap_m = 0.008;          ///< inward of the contact plane, around the fruit
  double above_centre_m = 0.075;  ///< the finger reaches up (towards the flange) this far above the fruit centre
  double below_centre_m = 0.016;  ///< and its tip this far below it
  ColourBgr colour_bgr{205, 205, 198};  ///< soft grey-white silicone
  bool visible = true;            ///< false: no fingers (truth of the bare fruit, tests)
};

struct StereoRigSpec {
  int width_px = 640, height_px = 480;  ///< both cameras
  double focal_px = 560;                ///< both cameras, fx = fy
  double cx_px = -1, cy_px = -1;        ///< principal point of both; < 0: the image centre ((w−1)/2, (h−1)/2)
  std::array<double, 5> distortion{0, 0, 0, 0, 0};  ///< OpenCV k1 k2 p1 p2 k3, both cameras
  double baseline_m = 0.060;   ///< between the optical centres, along the rig's x
  double standoff_m = 0.25;    ///< rig mid-point → grasp point, along the rig's z (G's y)
  double toe_in_deg = 0;       ///< each camera turned towards the rig axis by this, [0, 10]
  /// The rig swung about G's z through the grasp point, [−80, 80]: > 0 brings it
  /// round towards the +x finger, so that contact's face turns towards the cameras
  /// (0: both contacts on the silhouette's edges, seen edge-on).
  double view_yaw_deg = 0;
  double grasp_point_m = 0.12; ///< G's z of the grasp point: SoftGripperParams::tool_length_m
  StereoFingerSpec fingers;
  ColourBgr background_bgr{92, 78, 70};  ///< plain backdrop (the bracket's dark blue-grey shroud)
  Eigen::Vector3d to_light_gripper{0.25, -0.55, -0.80};  ///< towards the key light, G frame (normalized on use)
  double ambient = 0.35;       ///< share of the unlit brightness, [0, 1]
  double noise_sigma = 1.0;    ///< sensor noise [grey levels], ≥ 0; 0 = none
  std::uint32_t noise_seed = 1;

  /// 320×240 with f = 280 px, otherwise the defaults.
  static StereoRigSpec qvga();
  /// The rig as mounted on the simulated cell (SimCell::make_stereo_camera, and
  /// calib/sim_nominal_hand_stereo.yaml gives its pose): swung 40° round towards
  /// the +x finger, so that finger's contact face is seen obliquely, with the
  /// narrow pads of a soft pneumatic gripper's fingers (14 mm wide, wrapping 2 mm),
  /// soft pads that conform, so the fruit takes a smooth dent 55° wide round each
  /// contact (dent_half_angle_deg), which shows beside the pad: what lets the
  /// monitor see a dent grow. Side-on with rigid 32 mm pads (the defaults) the
  /// contact is edge-on and the pads hide the whole flat face.
  static StereoRigSpec on_cell();
  /// The principal point actually used (cx/cy < 0 resolved).
  double cx_used_px() const noexcept { return cx_px < 0 ? (width_px - 1) / 2.0 : cx_px; }
  double cy_used_px() const noexcept { return cy_px < 0 ? (height_px - 1) / 2.0 : cy_px; }
};

/// The fruit in the gripper at one instant.
struct HeldFruitState {
  double diameter_m = 0.070;  ///< across, along the closing axis (G's x) and the view (G's y)
  double height_m = 0;        ///< along the gripper axis (G's z); 0 = 0.95 × diameter
  ColourBgr colour_bgr{40, 45, 185};  ///< base colour (an apple), before shading and texture
  double squeeze_mm = 0;      ///< each contact plane moved inward by this [mm], [0, 0.6 × radius]
  std::uint32_t texture_seed = 1;  ///< the skin: same seed → same skin
  Eigen::Vector3d centre_offset_m = Eigen::Vector3d::Zero();  ///< fruit centre − grasp point, G frame
  std::uint64_t frame_index = 0;   ///< seeds the sensor noise (with StereoRigSpec::noise_seed)
};

enum class StereoSide { left, right };

class StereoRigTruth;

class StereoRigRenderer {
 public:
  /// Precomputes the ray tables and the noise table. Throws InputError naming the
  /// value for an invalid spec (sizes, focal, baseline, standoff, toe-in, ambient…).
  explicit StereoRigRenderer(StereoRigSpec spec = {});
  ~StereoRigRenderer();
  StereoRigRenderer(const StereoRigRenderer&) = delete;
  StereoRigRenderer& operator=(const StereoRigRenderer&) = delete;

  /// The pair (CV_8UC3, BGR) seeing `fruit`; images are reallocated only when
  /// their size or type is wrong. Deterministic: the same state gives the same
  /// pixels. Thread-safe (the skin of the last texture seed is cached). Throws
  /// InputError naming the value for a bad state (diameter, height, squeeze).
  void render(const HeldFruitState& fruit, cv::Mat& left, cv::Mat& right) const;

  const StereoRigSpec& spec() const noexcept { return spec_; }

 private:
  friend class StereoRigTruth;
  struct Camera {
    CameraIntrinsics intrinsics;
    Eigen::Isometry3d T_gripper_camera = Eigen::Isometry3d::Identity();
    /// Per pixel, the ray direction in G with unit camera-z component (so a hit's
    /// ray parameter is its depth in that camera) as 3 floats.
    std::vector<float> rays;
  };
  struct Skin;
  /// The skin of this seed: the cached one, or a new one made (and cached).
  std::shared_ptr<const Skin> skin(std::uint32_t seed) const;
  static std::shared_ptr<const Skin> make_skin(std::uint32_t seed);
  void render_one(const HeldFruitState& fruit, const Skin& skin, const Camera& camera, std::uint64_t noise_stream,
                  cv::Mat& out) const;

  StereoRigSpec spec_;
  std::array<Camera, 2> cameras_;  ///< [left, right]
  cv::Mat noise_pos_, noise_neg_;  ///< CV_8U rows of pre-drawn N(0, σ): max(0, x), max(0, −x)
  mutable std::mutex skin_mutex_;
  mutable std::shared_ptr<const Skin> skin_;
};

/// What each pixel of one camera truly sees.
struct StereoTruthView {
  enum Label : std::uint8_t { background = 0, skin = 1, contact_face = 2, finger = 3 };
  cv::Mat label;            ///< CV_8U, Label
  cv::Mat depth_m;          ///< CV_32F: z in that camera's frame [m]; NaN on the background
  cv::Mat point_gripper_m;  ///< CV_32FC3: the surface point seen, G frame [m]; NaN on the background
};

/// The contacts as they truly are.
struct ContactTruth {
  double indentation_mm = 0;     ///< of each contact (= the squeeze)
  double width_m = 0;            ///< between the two contact planes
  double free_width_m = 0;       ///< the same before the squeeze (the diameter)
  /// Of each flat contact face (an ellipse), or of a soft dent's core (where it is
  /// deeper than half the squeeze): its semi-axis along G's y
  double contact_radius_y_m = 0;
  double contact_radius_z_m = 0;  ///< ... and along G's z
  std::array<Eigen::Vector3d, 2> centre_gripper_m;  ///< contact face centres, G frame: [0] at +x, [1] at −x
};

/// Ground truth of a StereoRigRenderer, for tests and scoring: none of it is what a
/// controller may use (it gets the images, and its own calibration).
class StereoRigTruth {
 public:
  explicit StereoRigTruth(const StereoRigRenderer& renderer) : renderer_(renderer) {}

  StereoTruthView view(const HeldFruitState& fruit, StereoSide side) const;
  ContactTruth contacts(const HeldFruitState& fruit) const;
  Eigen::Isometry3d T_gripper_camera(StereoSide side) const;
  /// The right camera in the left camera's frame (p_left = T · p_right).
  Eigen::Isometry3d T_left_right() const;
  const CameraIntrinsics& intrinsics(StereoSide side) const;

 private:
  const StereoRigRenderer& renderer_;
};

}  // namespace softpick::sim
