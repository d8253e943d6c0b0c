#include "softpick/calib/hand_eye_calibration.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "hand_eye_closed_form.hpp"
#include "hand_eye_refinement.hpp"
#include "hand_eye_validation.hpp"
#include "softpick/calib/intrinsics_calibration.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/core/statistics.hpp"

namespace softpick {
namespace {

using calib_detail::HandEyeErrorModel;
using calib_detail::HandEyeObservations;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kDistinctAxisDeg = 15.0;
constexpr double kMinRotationSpreadDeg = 15.0;
constexpr int kRecommendedPoses = 5;
constexpr double kMinCornerNoisePx = 0.05;  // below this a PnP fit's residual is round-off, not noise

constexpr std::array<HandEyeMethod, 5> kAllMethods{HandEyeMethod::tsai, HandEyeMethod::park, HandEyeMethod::horaud,
                                                   HandEyeMethod::andreff, HandEyeMethod::daniilidis};

using calib_detail::pick;

struct Deviation {
  std::vector<double> mm, deg;
};

// Distance of each view's implied board pose from the mean of the views closest
// to it (the better half), so the outliers themselves do not move the centre.
Deviation implied_target_deviation(const std::vector<Eigen::Isometry3d>& implied) {
  const auto deviation_from = [&](const Eigen::Isometry3d& centre) {
    Deviation d;
    for (const auto& T : implied) {
      d.mm.push_back(1e3 * (T.translation() - centre.translation()).norm());
      d.deg.push_back(rotation_angle_between_rad(T.linear(), centre.linear()) * kDegPerRad);
    }
    return d;
  };
  const Deviation first = deviation_from(calib_detail::mean_pose(implied));
  const double mm_cut = median(first.mm), deg_cut = median(first.deg);
  std::vector<Eigen::Isometry3d> core;
  for (std::size_t i = 0; i < implied.size(); ++i)
    if (first.mm[i] <= mm_cut && first.deg[i] <= deg_cut) core.push_back(implied[i]);
  return deviation_from(core.size() >= 2 ? calib_detail::mean_pose(core) : calib_detail::mean_pose(implied));
}

// Views far outside the others' spread: beyond median + 4·(1.4826·MAD) and beyond
// 3σ of what the arm's stated accuracy alone can explain.
std::vector<bool> outlier_flags(const Deviation& d, const HandEyeOptions& o) {
  const auto limit = [](const std::vector<double>& v, double floor) {
    const double med = median(v);
    std::vector<double> abs_dev;
    for (double x : v) abs_dev.push_back(std::abs(x - med));
    return std::max(med + 4 * 1.4826 * median(abs_dev), floor);
  };
  const double mm_limit = limit(d.mm, std::max(1.0, 3 * std::sqrt(3.0) * std::max(o.robot_accuracy_mm, 0.0)));
  const double deg_limit = limit(d.deg, std::max(0.1, 3 * std::sqrt(3.0) * std::max(o.robot_accuracy_deg, 0.0)));
  std::vector<bool> out;
  for (std::size_t i = 0; i < d.mm.size(); ++i) out.push_back(d.mm[i] > mm_limit || d.deg[i] > deg_limit);
  return out;
}

}  // namespace

std::string to_string(HandEyeMethod method) {
  switch (method) {
    case HandEyeMethod::tsai: return "tsai";
    case HandEyeMethod::park: return "park";
    case HandEyeMethod::horaud: return "horaud";
    case HandEyeMethod::andreff: return "andreff";
    case HandEyeMethod::daniilidis: return "daniilidis";
  }
  return "tsai";
}

HandEyeMethod parse_hand_eye_method(const std::string& name) {
  for (HandEyeMethod m : kAllMethods)
    if (to_string(m) == name) return m;
  throw InputError(
      fmt::format("unknown hand-eye method '{}': expected tsai, park, horaud, andreff or daniilidis", name));
}

HandEyeResult calibrate_hand_eye(const std::vector<HandEyeView>& views, const CameraIntrinsics& intrinsics,
                                 const CheckerboardSpec& spec, const HandEyeOptions& options) {
  const auto object = checkerboard_object_points_m(spec);
  const PinholeCamera camera(intrinsics);
  if (views.size() < 3)
    throw InputError(fmt::format("hand-eye calibration needs at least 3 poses (5 or more recommended), got {}",
                                 views.size()));
  for (const auto& v : views) {
    if (v.corners_px.size() != object.size())
      throw InputError(fmt::format("hand-eye view '{}': expected {} corners, got {}", v.name, object.size(),
                                   v.corners_px.size()));
    if (!v.T_base_flange.matrix().allFinite())
      throw InputError(fmt::format("hand-eye view '{}': the flange pose is not finite", v.name));
  }
  HandEyeResult result;

  // Stage 1: the board's pose in each image by PnP with the calibrated intrinsics
  // (cv::solvePnP, iterative); its residual measures the corner noise.
  const cv::Mat K = opencv_camera_matrix(intrinsics), dist = opencv_distortion(intrinsics);
  std::vector<Eigen::Isometry3d> T_camera_target_all;
  HandEyeObservations all;
  all.camera = &camera;
  for (const auto& p : object) all.object_m.emplace_back(p.x, p.y, p.z);
  double pnp_sum_sq = 0;
  std::size_t pnp_count = 0;
  for (const auto& v : views) {
    cv::Mat rvec, tvec;
    if (!cv::solvePnP(object, v.corners_px, K, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE))
      throw GeometryError(fmt::format("hand-eye view '{}': PnP found no board pose", v.name));
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
      T.translation()(r) = tvec.at<double>(r);
    }
    T_camera_target_all.push_back(T);
    all.T_base_flange.push_back(v.T_base_flange);
    std::vector<Eigen::Vector2d> c;
    for (const auto& p : v.corners_px) c.emplace_back(p.x, p.y);
    for (std::size_t j = 0; j < c.size(); ++j) {
      pnp_sum_sq += (camera.project(T * all.object_m[j]) - c[j]).squaredNorm();
      ++pnp_count;
    }
    all.corners_px.push_back(std::move(c));
  }
  const double dof_scale = std::sqrt(2.0 * static_cast<double>(object.size()) / (2.0 * static_cast<double>(object.size()) - 6.0));
  result.quality.corner_noise_px =
      std::max(kMinCornerNoisePx, dof_scale * std::sqrt(pnp_sum_sq / (2.0 * static_cast<double>(pnp_count))));

  // Stage 2: the views that agree. The method's closed form on every view, then
  // views whose implied board pose lies far outside the others' spread are left
  // out and the closed form solved again (twice: an outlier also bends X).
  std::vector<std::size_t> used(views.size());
  for (std::size_t i = 0; i < used.size(); ++i) used[i] = i;
  if (options.reject_outlier_views) {
    for (int round = 0; round < 2; ++round) {
      Eigen::Isometry3d X0;
      try {
        X0 = calib_detail::closed_form_hand_eye(options.method, pick(all.T_base_flange, used),
                                                pick(T_camera_target_all, used), options.min_pair_rotation_deg,
                                                options.max_pair_rotation_deg);
      } catch (const std::exception&) {
        break;  // the method's own failure is reported below, with every view
      }
      const auto implied = calib_detail::implied_targets(all.T_base_flange, X0, T_camera_target_all);
      const Deviation d = implied_target_deviation(pick(implied, used));
      const std::vector<bool> flag = outlier_flags(d, options);
      std::vector<std::size_t> kept;
      std::vector<OutlierView> dropped;
      for (std::size_t k = 0; k < used.size(); ++k) {
        if (flag[k])
          dropped.push_back({views[used[k]].name, d.mm[k], d.deg[k]});
        else
          kept.push_back(used[k]);
      }
      // Never leave out more than a third: then the "outliers" are the data.
      if (dropped.empty() || 3 * kept.size() < 2 * used.size() || kept.size() < 3) break;
      used = kept;
      result.outliers.insert(result.outliers.end(), dropped.begin(), dropped.end());
    }
  }
  for (const auto& o : result.outliers)
    result.warnings.push_back(fmt::format(
        "view '{}' left out: its board pose disagrees with the other views by {:.2f} mm / {:.3f}° (a flange pose "
        "recorded while moving, or a misread board?)",
        o.name, o.translation_mm, o.rotation_deg));
  const HandEyeObservations obs = all.subset(used);
  const std::vector<Eigen::Isometry3d> T_camera_target = pick(T_camera_target_all, used);
  const std::vector<Eigen::Isometry3d>& T_base_flange = obs.T_base_flange;
  const std::size_t n = obs.size();

  // Motion diversity of the views used.
  HandEyeQuality& q = result.quality;
  const calib_detail::MotionPairs pairs = calib_detail::motion_pairs(
      T_base_flange, T_camera_target, options.min_pair_rotation_deg, options.max_pair_rotation_deg);
  q.motion_pairs_total = pairs.total;
  q.motion_pairs_used = static_cast<int>(pairs.A.size());
  q.max_relative_rotation_deg = pairs.max_relative_rotation_deg;
  std::vector<Eigen::Vector3d> distinct;
  for (std::size_t i = 0; i < pairs.axes.size(); ++i) {
    for (std::size_t j = i + 1; j < pairs.axes.size(); ++j)
      q.max_axis_angle_deg = std::max(
          q.max_axis_angle_deg, std::acos(std::min(1.0, std::abs(pairs.axes[i].dot(pairs.axes[j])))) * kDegPerRad);
    const bool is_new = std::all_of(distinct.begin(), distinct.end(), [&](const Eigen::Vector3d& d) {
      return std::acos(std::min(1.0, std::abs(d.dot(pairs.axes[i])))) * kDegPerRad >= kDistinctAxisDeg;
    });
    if (is_new) distinct.push_back(pairs.axes[i]);
  }
  q.distinct_rotation_axes = static_cast<int>(distinct.size());
  if (pairs.A.size() < 2)
    throw GeometryError(fmt::format(
        "hand-eye calibration: only {} of {} pose pairs rotate between {}° and {}° relative to each other (largest "
        "relative rotation {:.1f}°); move the flange through larger rotations about different axes",
        pairs.A.size(), q.motion_pairs_total, options.min_pair_rotation_deg, options.max_pair_rotation_deg,
        q.max_relative_rotation_deg));
  if (n < static_cast<std::size_t>(kRecommendedPoses))
    result.warnings.push_back(fmt::format("only {} poses: {} or more are needed for a trustworthy hand-eye result", n,
                                          kRecommendedPoses));
  if (q.distinct_rotation_axes < 3)
    result.warnings.push_back(fmt::format(
        "the poses rotate about only {} distinct axis/axes (largest angle between motion axes {:.1f}°): the "
        "hand-eye rotation and the translation along the axis are not determined; rotate the flange about all "
        "three axes",
        q.distinct_rotation_axes, q.max_axis_angle_deg));
  if (q.max_relative_rotation_deg < kMinRotationSpreadDeg)
    result.warnings.push_back(fmt::format(
        "the poses span only {:.1f}° of rotation (at least {:.0f}° needed): the result is dominated by noise",
        q.max_relative_rotation_deg, kMinRotationSpreadDeg));

  // Stage 3: every method's closed form, options.method first, each with its
  // reprojection error and its cross-validated prediction error.
  calib_detail::HeldOutOptions cv_options;
  cv_options.folds = options.validation_folds;
  cv_options.min_pair_rotation_deg = options.min_pair_rotation_deg;
  cv_options.max_pair_rotation_deg = options.max_pair_rotation_deg;
  HandEyeErrorModel model;
  model.sigma_px = q.corner_noise_px;
  model.sigma_flange_m = options.robot_accuracy_mm * 1e-3;
  model.sigma_flange_rad = options.robot_accuracy_deg / kDegPerRad;
  std::vector<HandEyeMethod> methods{options.method};
  for (HandEyeMethod m : kAllMethods)
    if (m != options.method) methods.push_back(m);
  for (HandEyeMethod m : methods) {
    HandEyeMethodResult r;
    r.method = m;
    try {
      r.T_flange_camera = calib_detail::closed_form_hand_eye(m, T_base_flange, T_camera_target,
                                                             options.min_pair_rotation_deg,
                                                             options.max_pair_rotation_deg);
      r.reprojection_rms_px = calib_detail::reprojection_rms_px(
          obs, r.T_flange_camera,
          calib_detail::mean_pose(calib_detail::implied_targets(T_base_flange, r.T_flange_camera, T_camera_target)));
      r.held_out_rms_px = calib_detail::held_out_error(m, obs, T_camera_target, cv_options, nullptr).closed_form.rms_px;
      r.ok = std::isfinite(r.reprojection_rms_px);
      if (!r.ok) r.error = "non-finite reprojection error";
    } catch (const cv::Exception& e) {
      r.error = e.what();
    } catch (const GeometryError& e) {
      r.error = e.what();
    }
    result.methods.push_back(r);
  }
  const HandEyeMethodResult* best = nullptr;
  for (auto& r : result.methods) {
    if (!r.ok) continue;
    const auto score = [](const HandEyeMethodResult& m) { return m.held_out_rms_px >= 0 ? m.held_out_rms_px : 1e300; };
    if (!best || score(r) < score(*best)) best = &r;
    for (const auto& o : result.methods) {
      if (!o.ok || &o == &r) continue;
      r.max_disagreement_mm = std::max(
          r.max_disagreement_mm, 1e3 * (r.T_flange_camera.translation() - o.T_flange_camera.translation()).norm());
      r.max_disagreement_deg =
          std::max(r.max_disagreement_deg,
                   rotation_angle_between_rad(r.T_flange_camera.linear(), o.T_flange_camera.linear()) * kDegPerRad);
    }
  }
  if (!best) {
    std::string why;
    for (const auto& r : result.methods) why += fmt::format("; {}: {}", to_string(r.method), r.error);
    throw GeometryError("hand-eye calibration: every method failed" + why);
  }
  if (!options.choose_best_method) {
    if (!result.methods.front().ok)
      throw GeometryError(fmt::format("hand-eye method {} failed: {}", to_string(options.method),
                                      result.methods.front().error));
    best = &result.methods.front();
  }
  result.winner = best->method;
  Eigen::Isometry3d X = best->T_flange_camera;
  Eigen::Isometry3d T_base_target =
      calib_detail::mean_pose(calib_detail::implied_targets(T_base_flange, X, T_camera_target));
  result.closed_form_T_flange_camera = X;
  result.closed_form_reprojection_rms_px = best->reprojection_rms_px;
  result.held_out_closed_form_px = best->held_out_rms_px;

  // Stage 4 (on request): the refinement, kept only when it earns its place: when,
  // cross-validated, it predicts held-out views better than the closed form by
  // min_held_out_gain. The model carries the arm's stated pose accuracy, so a few
  // poses the arm got wrong move their own flange corrections, not X. (Taking
  // the poses as exact, robot_accuracy 0, often predicts the held-out views a
  // little better on a noisy arm while rotating X by tenths of a degree: the
  // accuracy is the user's statement about the arm, not a free parameter.)
  if (options.refine) {
    result.refinement_tried = true;
    const calib_detail::HandEyeRefinement refined = calib_detail::refine_hand_eye(obs, X, T_base_target, model);
    result.refined_T_flange_camera = refined.T_flange_camera;
    result.refined_reprojection_rms_px =
        calib_detail::reprojection_rms_px(obs, refined.T_flange_camera, refined.T_base_target);
    result.held_out_refined_px =
        calib_detail::held_out_error(best->method, obs, T_camera_target, cv_options, &model).refined.rms_px;
    const std::string model_text =
        model.sigma_flange_m > 0 && model.sigma_flange_rad > 0
            ? fmt::format("with the arm's pose error in the model, ±{:.2f} mm and ±{:.3f}° per axis",
                          options.robot_accuracy_mm, options.robot_accuracy_deg)
            : std::string("taking the arm's poses as exact");
    const double closed_px = result.held_out_closed_form_px, refined_px = result.held_out_refined_px;
    result.refinement_kept =
        closed_px >= 0 && refined_px >= 0 && refined_px < (1.0 - options.min_held_out_gain) * closed_px;
    if (result.refinement_kept) {
      X = refined.T_flange_camera;
      T_base_target = refined.T_base_target;
      result.refinement_decision = fmt::format(
          "refinement kept ({}): it predicts held-out views to {:.3f} px against the closed form's {:.3f} px", model_text,
          refined_px, closed_px);
    } else {
      result.refinement_decision = fmt::format(
          "refinement rejected, closed form kept: refined ({}) it predicts held-out views to {:.3f} px against the "
          "closed form's {:.3f} px and must do {:.0f}% better; it fits the views it saw, not the arm",
          model_text, refined_px, closed_px, 100 * options.min_held_out_gain);
    }
  }

  // Quality with the final X.
  const std::vector<Eigen::Isometry3d> implied = calib_detail::implied_targets(T_base_flange, X, T_camera_target);
  const Eigen::Isometry3d mean_implied = calib_detail::mean_pose(implied);
  const std::vector<double> view_rms = calib_detail::per_view_reprojection_rms_px(obs, X, T_base_target);
  double sum_mm2 = 0, sum_deg2 = 0;
  for (std::size_t k = 0; k < n; ++k) {
    PoseConsistency c;
    c.name = views[used[k]].name;
    c.translation_mm = 1e3 * (implied[k].translation() - mean_implied.translation()).norm();
    c.rotation_deg = rotation_angle_between_rad(implied[k].linear(), mean_implied.linear()) * kDegPerRad;
    c.reprojection_rms_px = view_rms[k];
    c.T_camera_target = T_camera_target[k];
    sum_mm2 += c.translation_mm * c.translation_mm;
    sum_deg2 += c.rotation_deg * c.rotation_deg;
    q.per_pose.push_back(c);
  }
  result.T_base_target = T_base_target;
  result.reprojection_rms_px = calib_detail::reprojection_rms_px(obs, X, T_base_target);
  result.calibration.T_flange_camera = X;
  result.calibration.method = to_string(best->method);
  result.calibration.refined = result.refinement_kept;
  result.calibration.poses_used = static_cast<int>(n);
  result.calibration.residual_mm = std::sqrt(sum_mm2 / static_cast<double>(n));
  result.calibration.residual_deg = std::sqrt(sum_deg2 / static_cast<double>(n));
  return result;
}

}  // namespace softpick
