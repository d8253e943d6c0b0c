#pragma once
// Synthetic rectified stereo pairs of a fruit held by a gripper, with known truth,
// for the deformation monitor's tests and benchmarks. A ray caster renders:
//  * the fruit: an ellipsoid with a fine solid noise texture (pores, mottling) so
//    block matching finds it, Lambertian shading (view-independent, so both
//    cameras see the same surface colours);
//  * optional indentation at the two contacts on the object's ±x axis: the radius
//    towards direction u shrinks by squeeze·w(angle from the contact axis), w = 1 at
//    the contact, falling smoothly to 0 at dent_half_angle_deg (a soft finger's
//    dent, wider than its pad, so part of it shows beside the finger);
//  * optional fingers: grey boxes pressing on the contacts (they move in with the
//    squeeze and occlude part of the fruit);
//  * optional same-coloured distractor spheres;
//  * a plain dark background.
// The object (gripper) frame: origin at the fruit's centre, x the squeeze axis,
// y down. The rectified left camera looks at the origin from distance_m, turned
// by view_yaw_deg about y so the +x contact faces it obliquely (seen head-on
// from the gripper's approach axis the contacts would be on the silhouette's
// edge, where no camera can see a dent). The right camera is baseline_m along
// the left camera's x. Pixel (u, v)'s centre is at (u, v) (OpenCV's).
//
// Everything random comes from seeded generators or a seeded hash: a scene is
// reproducible bit for bit.
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace softpick::testing {

struct FingerSpec {
  double pad_half_height_m = 0.009;  ///< along y
  double pad_half_depth_m = 0.011;   ///< along z
  double thickness_m = 0.016;        ///< along x, outwards from the contact
};

struct DistractorSphere {
  Eigen::Vector3d centre_m{0, 0, 0};  ///< object frame
  double radius_m = 0.005;
};

struct StereoSceneParams {
  int width_px = 320, height_px = 240;
  double focal_px = 400;
  double baseline_m = 0.06;
  double distance_m = 0.25;   ///< left camera centre to the fruit's centre
  double view_yaw_deg = 40;   ///< rotation of the view about the object's y axis
  Eigen::Vector3d semi_axes_m{0.036, 0.034, 0.035};
  double squeeze_mm = 0;             ///< indentation at each contact, radial [mm]
  double dent_half_angle_deg = 60;   ///< angle from the contact axis where the dent ends
  bool fingers = false;
  FingerSpec finger;
  std::vector<DistractorSphere> distractors;
  cv::Vec3d fruit_bgr{35, 125, 235};  ///< orange, before shading and texture
  double texture_contrast = 0.3;      ///< relative brightness modulation by the texture
  cv::Vec3d finger_bgr{120, 118, 115};
  cv::Vec3d background_bgr{22, 20, 18};
  double noise_sigma = 1.0;           ///< sensor noise per channel [DN]
  int supersampling = 3;              ///< rays per pixel axis (anti-aliasing)
  std::uint32_t seed = 1;             ///< texture and noise
};

struct SyntheticStereo {
  cv::Mat left, right;  ///< rectified BGR, CV_8UC3
  double focal_px = 0, baseline_m = 0, cx_px = 0, cy_px = 0;
  /// The rectified left camera in the object frame: p_object = T · p_camera.
  Eigen::Isometry3d T_object_camera = Eigen::Isometry3d::Identity();
  // Truth at each left pixel's centre ray.
  cv::Mat depth_m;           ///< CV_64F camera z of the fruit seen there; +inf where no fruit
  cv::Mat point_m;           ///< CV_64FC3 fruit point in the object frame; NaN where no fruit
  cv::Mat indentation_mm;    ///< CV_64F radial indentation of the fruit point seen; NaN where no fruit
  cv::Mat disparity_px;      ///< CV_32F true disparity of the fruit; +inf elsewhere
  cv::Mat fruit_mask;        ///< CV_8U 255 where the left pixel sees the fruit
  cv::Mat finger_mask;       ///< CV_8U 255 where it sees a finger
  cv::Mat distractor_mask;   ///< CV_8U 255 where it sees a distractor
  cv::Mat right_fruit_mask;  ///< CV_8U, the right image's fruit
  cv::Rect fruit_box;        ///< bounding box of fruit_mask
  double max_visible_indentation_mm = 0;  ///< over fruit_mask
};

SyntheticStereo render_stereo(const StereoSceneParams& params);

}  // namespace softpick::testing
