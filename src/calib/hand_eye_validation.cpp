#include "hand_eye_validation.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>

#include "hand_eye_closed_form.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::calib_detail {
namespace {

struct Accumulator {
  double sum_sq = 0;
  std::size_t corners = 0;
  int failed = 0;

  void add(const HandEyeObservations& obs, const std::vector<std::size_t>& held_out, const Eigen::Isometry3d& X,
           const Eigen::Isometry3d& T_base_target) {
    for (std::size_t i : held_out)
      for (const auto& e : view_residuals_px(obs, i, X, T_base_target)) {
        sum_sq += e.squaredNorm();
        ++corners;
      }
  }
  HeldOutError result(int folds) const {
    HeldOutError r;
    r.folds = folds;
    r.failed_folds = failed;
    if (corners > 0) r.rms_px = std::sqrt(sum_sq / static_cast<double>(corners));
    return r;
  }
};

using calib_detail::pick;

}  // namespace

HeldOutComparison held_out_error(HandEyeMethod method, const HandEyeObservations& obs,
                                 const std::vector<Eigen::Isometry3d>& T_camera_target, const HeldOutOptions& options,
                                 const HandEyeErrorModel* refine_model) {
  const std::size_t n = obs.size();
  const int K = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(options.folds, 2)), n));
  Accumulator closed, refined;
  for (int f = 0; f < K; ++f) {
    std::vector<std::size_t> train, test;
    for (std::size_t i = 0; i < n; ++i) (static_cast<int>(i % static_cast<std::size_t>(K)) == f ? test : train).push_back(i);
    if (train.size() < 3 || test.empty()) continue;
    const auto flange = pick(obs.T_base_flange, train);
    const auto camera = pick(T_camera_target, train);
    Eigen::Isometry3d X;
    try {
      X = closed_form_hand_eye(method, flange, camera, options.min_pair_rotation_deg, options.max_pair_rotation_deg);
    } catch (const GeometryError&) {
      ++closed.failed;
      ++refined.failed;
      continue;
    } catch (const cv::Exception&) {
      ++closed.failed;
      ++refined.failed;
      continue;
    }
    const Eigen::Isometry3d T_base_target = mean_pose(implied_targets(flange, X, camera));
    closed.add(obs, test, X, T_base_target);
    if (refine_model) {
      const HandEyeRefinement r = refine_hand_eye(obs.subset(train), X, T_base_target, *refine_model);
      refined.add(obs, test, r.T_flange_camera, r.T_base_target);
    }
  }
  return {closed.result(K), refine_model ? refined.result(K) : HeldOutError{}};
}

}  // namespace softpick::calib_detail
