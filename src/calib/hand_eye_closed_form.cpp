#include "hand_eye_closed_form.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
// OpenCV 4.6's rotation → quaternion conversion only takes the branch that keeps
// w > 0 when trace(R) > 0, i.e. rotation < 120°; beyond it the sign of the vector
// part can flip between the robot and camera motion of one pair (issue 24871).
// The poses handed to cv::calibrateHandEye are therefore chained below this.
constexpr double kOpenCvSafeMaxRotationDeg = 110.0;
// OpenCV's solvers allocate small cv::Mats per motion: 60 motions average the
// noise as well as hundreds and keep a cross-validated calibration of 90 views fast.
constexpr std::size_t kMaxOpenCvMotions = 60;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// Nearest rotation (SVD projection) of the sum of rotations: the chordal mean.
Eigen::Matrix3d mean_rotation(const std::vector<Eigen::Matrix3d>& Rs) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (const auto& R : Rs) M += R;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

cv::Mat to_cv(const Eigen::Matrix3d& R) {
  cv::Mat m(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = R(r, c);
  return m;
}
cv::Mat to_cv(const Eigen::Vector3d& t) { return (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z()); }

Eigen::Isometry3d from_cv(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  return T;
}

int cv_method(HandEyeMethod m) {
  switch (m) {
    case HandEyeMethod::tsai: return cv::CALIB_HAND_EYE_TSAI;
    case HandEyeMethod::park: return cv::CALIB_HAND_EYE_PARK;
    case HandEyeMethod::horaud: return cv::CALIB_HAND_EYE_HORAUD;
    case HandEyeMethod::andreff: return cv::CALIB_HAND_EYE_ANDREFF;
    case HandEyeMethod::daniilidis: return cv::CALIB_HAND_EYE_DANIILIDIS;
  }
  return cv::CALIB_HAND_EYE_TSAI;
}

Eigen::Vector3d rotation_axis(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d v = rotation_vector_from_matrix(R);
  const double n = v.norm();
  return n > 0 ? Eigen::Vector3d(v / n) : Eigen::Vector3d::Zero();
}

}  // namespace

namespace calib_detail {

Eigen::Isometry3d mean_pose(const std::vector<Eigen::Isometry3d>& poses) {
  std::vector<Eigen::Matrix3d> Rs;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const auto& T : poses) {
    Rs.push_back(T.linear());
    t += T.translation();
  }
  Eigen::Isometry3d mean = Eigen::Isometry3d::Identity();
  mean.linear() = mean_rotation(Rs);
  mean.translation() = t / static_cast<double>(poses.size());
  return mean;
}

std::vector<Eigen::Isometry3d> implied_targets(const std::vector<Eigen::Isometry3d>& T_base_flange,
                                               const Eigen::Isometry3d& X,
                                               const std::vector<Eigen::Isometry3d>& T_camera_target) {
  std::vector<Eigen::Isometry3d> Ts;
  for (std::size_t i = 0; i < T_base_flange.size(); ++i) Ts.push_back(T_base_flange[i] * X * T_camera_target[i]);
  return Ts;
}

MotionPairs motion_pairs(const std::vector<Eigen::Isometry3d>& T_base_flange,
                         const std::vector<Eigen::Isometry3d>& T_camera_target, double min_deg, double max_deg) {
  MotionPairs p;
  for (std::size_t i = 0; i < T_base_flange.size(); ++i)
    for (std::size_t j = i + 1; j < T_base_flange.size(); ++j) {
      ++p.total;
      const Eigen::Isometry3d a = T_base_flange[i].inverse() * T_base_flange[j];
      const double angle = rotation_angle_between_rad(Eigen::Matrix3d::Identity(), a.linear()) * kDegPerRad;
      p.max_relative_rotation_deg = std::max(p.max_relative_rotation_deg, angle);
      if (angle < min_deg || angle > max_deg) continue;
      p.A.push_back(a);
      p.B.push_back(T_camera_target[i] * T_camera_target[j].inverse());
      p.axes.push_back(rotation_axis(a.linear()));
    }
  return p;
}

Eigen::Isometry3d closed_form_hand_eye(HandEyeMethod method, const std::vector<Eigen::Isometry3d>& T_base_flange,
                                       const std::vector<Eigen::Isometry3d>& T_camera_target,
                                       double min_pair_rotation_deg, double max_pair_rotation_deg) {
  if (method == HandEyeMethod::tsai) {
    const MotionPairs p = motion_pairs(T_base_flange, T_camera_target, min_pair_rotation_deg, max_pair_rotation_deg);
    return solve_tsai_lenz(p.A, p.B);
  }
  const std::vector<std::size_t> order = safe_pose_order(
      T_base_flange, min_pair_rotation_deg, std::min(max_pair_rotation_deg, kOpenCvSafeMaxRotationDeg));
  if (order.size() < 3)
    throw GeometryError(fmt::format("only {} poses can be chained with consecutive rotations in [{}°, {}°]",
                                    order.size(), min_pair_rotation_deg, kOpenCvSafeMaxRotationDeg));
  std::vector<cv::Mat> Rg, tg, Rc, tc;
  for (std::size_t i : order) {
    Rg.push_back(to_cv(Eigen::Matrix3d(T_base_flange[i].linear())));
    tg.push_back(to_cv(Eigen::Vector3d(T_base_flange[i].translation())));
    Rc.push_back(to_cv(Eigen::Matrix3d(T_camera_target[i].linear())));
    tc.push_back(to_cv(Eigen::Vector3d(T_camera_target[i].translation())));
  }
  cv::Mat R, t;
  cv::calibrateHandEye(Rg, tg, Rc, tc, R, t, static_cast<cv::HandEyeCalibrationMethod>(cv_method(method)));
  if (R.empty() || !cv::checkRange(R) || !cv::checkRange(t)) throw GeometryError("non-finite result");
  Eigen::Isometry3d X = from_cv(R, t);
  X.linear() = mean_rotation({Eigen::Matrix3d(X.linear())});
  return X;
}

}  // namespace calib_detail

Eigen::Isometry3d solve_tsai_lenz(const std::vector<Eigen::Isometry3d>& A, const std::vector<Eigen::Isometry3d>& B) {
  if (A.size() != B.size())
    throw GeometryError(fmt::format("Tsai–Lenz: {} robot motions but {} camera motions", A.size(), B.size()));
  if (A.size() < 2)
    throw GeometryError(fmt::format("Tsai–Lenz needs at least 2 motions with distinct rotation axes, got {}", A.size()));
  const Eigen::Index n = static_cast<Eigen::Index>(A.size());
  // Rotation: skew(Pa + Pb) · P' = Pb − Pa with P = 2 sin(θ/2) n (θ ∈ [0, π]).
  Eigen::MatrixXd M(3 * n, 3);
  Eigen::VectorXd b(3 * n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const auto modified_rodrigues = [](const Eigen::Matrix3d& R) {
      const Eigen::Vector3d v = rotation_vector_from_matrix(R);
      const double theta = v.norm();
      return theta > 0 ? Eigen::Vector3d(2.0 * std::sin(theta / 2.0) * v / theta) : Eigen::Vector3d::Zero();
    };
    const Eigen::Vector3d pa = modified_rodrigues(A[static_cast<std::size_t>(k)].linear());
    const Eigen::Vector3d pb = modified_rodrigues(B[static_cast<std::size_t>(k)].linear());
    M.block<3, 3>(3 * k, 0) = skew(pa + pb);
    b.segment<3>(3 * k) = pb - pa;
  }
  const Eigen::Vector3d p_prime = M.colPivHouseholderQr().solve(b);
  const Eigen::Vector3d px = 2.0 * p_prime / std::sqrt(1.0 + p_prime.squaredNorm());
  const double px2 = px.squaredNorm();
  Eigen::Matrix3d Rx = (1.0 - px2 / 2.0) * Eigen::Matrix3d::Identity() +
                       0.5 * (px * px.transpose() + std::sqrt(std::max(0.0, 4.0 - px2)) * skew(px));
  // Project onto SO(3) against round-off of the least-squares solution.
  Rx = mean_rotation({Rx});
  // Translation: (Ra − I) · tx = Rx · tb − ta.
  Eigen::MatrixXd C(3 * n, 3);
  Eigen::VectorXd d(3 * n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const auto& a = A[static_cast<std::size_t>(k)];
    const auto& bb = B[static_cast<std::size_t>(k)];
    C.block<3, 3>(3 * k, 0) = a.linear() - Eigen::Matrix3d::Identity();
    d.segment<3>(3 * k) = Rx * bb.translation() - a.translation();
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Rx;
  X.translation() = C.colPivHouseholderQr().solve(d);
  return X;
}

std::vector<std::size_t> safe_pose_order(const std::vector<Eigen::Isometry3d>& T_base_flange, double min_deg,
                                         double max_deg) {
  const std::size_t n = T_base_flange.size();
  std::vector<std::size_t> order;
  if (n == 0) return order;
  // Admissible motions between poses, as angles (-1: outside the band).
  std::vector<std::vector<double>> angle(n, std::vector<double>(n, -1));
  std::vector<int> degree(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const double a = rotation_angle_between_rad(T_base_flange[i].linear(), T_base_flange[j].linear()) * kDegPerRad;
      if (a >= min_deg && a <= max_deg) {
        angle[i][j] = a;
        ++degree[i];
      }
    }
  // A greedy walk over unused admissible motions (a pose may be revisited, so
  // OpenCV, which only builds consecutive motions, sees as many as possible):
  // from the last pose take the unused motion with the largest rotation; stop
  // when the last pose has none left or the walk holds 3 motions per pose (enough
  // to average the noise; OpenCV's solvers slow down on long lists).
  std::vector<std::vector<bool>> used(n, std::vector<bool>(n, false));
  order.push_back(static_cast<std::size_t>(std::max_element(degree.begin(), degree.end()) - degree.begin()));
  const std::size_t max_motions = std::min<std::size_t>(3 * n, kMaxOpenCvMotions);
  while (order.size() < max_motions + 1) {
    const std::size_t last = order.back();
    double best = -1;
    std::size_t best_k = 0;
    for (std::size_t k = 0; k < n; ++k)
      if (angle[last][k] > best && !used[last][k]) {
        best = angle[last][k];
        best_k = k;
      }
    if (best < 0) break;
    used[last][best_k] = used[best_k][last] = true;
    order.push_back(best_k);
  }
  return order;
}

}  // namespace softpick
