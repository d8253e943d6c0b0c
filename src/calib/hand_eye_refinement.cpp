#include "hand_eye_refinement.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "softpick/core/pose.hpp"

namespace softpick::calib_detail {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat12 = Eigen::Matrix<double, 12, 12>;
using Mat12x6 = Eigen::Matrix<double, 12, 6>;

constexpr double kHuber = 3.0;  // in σ: beyond it a residual costs linearly
constexpr int kMaxIterations = 50;

// Left-multiplied rotation-vector increment, additive translation.
Eigen::Isometry3d apply_delta(const Eigen::Isometry3d& T, const Vec6& d) {
  Eigen::Isometry3d out = T;
  out.linear() = matrix_from_rotation_vector(d.head<3>()) * T.linear();
  out.translation() += d.tail<3>();
  return out;
}

double huber_cost(double s) { return s <= kHuber * kHuber ? s : 2 * kHuber * std::sqrt(s) - kHuber * kHuber; }
double huber_weight(double s) { return s <= kHuber * kHuber ? 1.0 : kHuber / std::sqrt(s); }

struct State {
  Eigen::Isometry3d X, T;
  std::vector<Eigen::Isometry3d> D;
};

class Solver {
 public:
  Solver(const HandEyeObservations& obs, const HandEyeErrorModel& model)
      : obs_(obs), model_(model), with_flange_(model.sigma_flange_m > 0 && model.sigma_flange_rad > 0) {}

  // Whitened corner residuals of view i (2 per corner).
  Eigen::VectorXd pixel_residuals(std::size_t i, const Eigen::Isometry3d& X, const Eigen::Isometry3d& T,
                                  const Eigen::Isometry3d& D) const {
    const auto r = view_residuals_px(obs_, i, X, T, D);
    Eigen::VectorXd out(static_cast<Eigen::Index>(2 * r.size()));
    for (std::size_t k = 0; k < r.size(); ++k) out.segment<2>(static_cast<Eigen::Index>(2 * k)) = r[k] / model_.sigma_px;
    return out;
  }

  // Whitened prior residual of a flange correction.
  Vec6 prior_residual(const Eigen::Isometry3d& D) const {
    Vec6 p;
    p.head<3>() = rotation_vector_from_matrix(D.linear()) / model_.sigma_flange_rad;
    p.tail<3>() = D.translation() / model_.sigma_flange_m;
    return p;
  }

  double cost(const State& s) const {
    double c = 0;
    for (std::size_t i = 0; i < obs_.size(); ++i) {
      const Eigen::VectorXd r = pixel_residuals(i, s.X, s.T, s.D[i]);
      for (Eigen::Index k = 0; k + 1 < r.size(); k += 2) c += huber_cost(r.segment<2>(k).squaredNorm());
      if (with_flange_) c += huber_cost(prior_residual(s.D[i]).squaredNorm());
    }
    return c;
  }

  // One damped Gauss–Newton step with the per-view corrections eliminated.
  bool step(const State& s, double lambda, State& out) const {
    const std::size_t n = obs_.size();
    Mat12 Hgg = Mat12::Zero();
    Vec12 bg = Vec12::Zero();
    std::vector<Mat12x6> Hgl(n, Mat12x6::Zero());
    std::vector<Mat6> Hll(n, Mat6::Zero());
    std::vector<Vec6> bl(n, Vec6::Zero());
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::VectorXd r = pixel_residuals(i, s.X, s.T, s.D[i]);
      const Eigen::Index m = r.size();
      Eigen::VectorXd w(m);
      for (Eigen::Index k = 0; k + 1 < m; k += 2) w.segment<2>(k).setConstant(huber_weight(r.segment<2>(k).squaredNorm()));
      Eigen::MatrixXd Jg(m, 12), Jl(m, 6);
      for (int p = 0; p < 12; ++p) {
        Vec6 d = Vec6::Zero();
        const double h = p % 6 < 3 ? 1e-7 : 1e-8;
        d(p % 6) = h;
        const Eigen::Isometry3d X1 = p < 6 ? apply_delta(s.X, d) : s.X;
        const Eigen::Isometry3d T1 = p < 6 ? s.T : apply_delta(s.T, d);
        Jg.col(p) = (pixel_residuals(i, X1, T1, s.D[i]) - r) / h;
      }
      const Eigen::MatrixXd JgW = Jg.transpose() * w.asDiagonal();
      Hgg += JgW * Jg;
      bg += JgW * r;
      if (!with_flange_) continue;
      for (int p = 0; p < 6; ++p) {
        Vec6 d = Vec6::Zero();
        const double h = p < 3 ? 1e-7 : 1e-8;
        d(p) = h;
        Jl.col(p) = (pixel_residuals(i, s.X, s.T, apply_delta(s.D[i], d)) - r) / h;
      }
      const Vec6 pr = prior_residual(s.D[i]);
      Mat6 Jp;
      for (int p = 0; p < 6; ++p) {
        Vec6 d = Vec6::Zero();
        const double h = p < 3 ? 1e-7 : 1e-8;
        d(p) = h;
        Jp.col(p) = (prior_residual(apply_delta(s.D[i], d)) - pr) / h;
      }
      const double wp = huber_weight(pr.squaredNorm());
      Hgl[i] = JgW * Jl;
      Hll[i] = Jl.transpose() * w.asDiagonal() * Jl + wp * Jp.transpose() * Jp;
      bl[i] = Jl.transpose() * w.asDiagonal() * r + wp * Jp.transpose() * pr;
    }
    // Marquardt damping on both blocks.
    const auto damp = [lambda](auto& H) {
      for (Eigen::Index k = 0; k < H.rows(); ++k) H(k, k) += lambda * std::max(H(k, k), 1e-9);
    };
    damp(Hgg);
    Mat12 S = Hgg;
    Vec12 rhs = -bg;
    std::vector<Eigen::LDLT<Mat6>> Hll_inv(n);
    if (with_flange_) {
      for (std::size_t i = 0; i < n; ++i) {
        damp(Hll[i]);
        Hll_inv[i].compute(Hll[i]);
        if (Hll_inv[i].info() != Eigen::Success) return false;
        S -= Hgl[i] * Hll_inv[i].solve(Hgl[i].transpose());
        rhs += Hgl[i] * Hll_inv[i].solve(bl[i]);
      }
    }
    const Eigen::LDLT<Mat12> S_inv(S);
    if (S_inv.info() != Eigen::Success) return false;
    const Vec12 dg = S_inv.solve(rhs);
    if (!dg.allFinite()) return false;
    out = s;
    out.X = apply_delta(s.X, dg.head<6>());
    out.T = apply_delta(s.T, dg.tail<6>());
    step_norm_ = dg.norm();
    if (with_flange_)
      for (std::size_t i = 0; i < n; ++i) {
        const Vec6 dl = Hll_inv[i].solve(-bl[i] - Hgl[i].transpose() * dg);
        if (!dl.allFinite()) return false;
        out.D[i] = apply_delta(s.D[i], dl);
        step_norm_ = std::max(step_norm_, dl.norm());
      }
    return true;
  }

  double last_step_norm() const { return step_norm_; }

 private:
  const HandEyeObservations& obs_;
  HandEyeErrorModel model_;
  bool with_flange_;
  mutable double step_norm_ = 0;
};

}  // namespace

HandEyeObservations HandEyeObservations::subset(const std::vector<std::size_t>& indices) const {
  HandEyeObservations out;
  out.object_m = object_m;
  out.camera = camera;
  for (std::size_t i : indices) {
    out.T_base_flange.push_back(T_base_flange[i]);
    out.corners_px.push_back(corners_px[i]);
  }
  return out;
}

std::vector<Eigen::Vector2d> view_residuals_px(const HandEyeObservations& obs, std::size_t i,
                                               const Eigen::Isometry3d& X, const Eigen::Isometry3d& T_base_target,
                                               const Eigen::Isometry3d& correction) {
  const Eigen::Isometry3d T_camera_target = (obs.T_base_flange[i] * correction * X).inverse() * T_base_target;
  std::vector<Eigen::Vector2d> out;
  out.reserve(obs.corners_px[i].size());
  for (std::size_t j = 0; j < obs.corners_px[i].size(); ++j) {
    const Eigen::Vector3d p = T_camera_target * obs.object_m[j];
    out.push_back(p.z() > 1e-6 ? Eigen::Vector2d(obs.camera->project(p) - obs.corners_px[i][j])
                               : Eigen::Vector2d(1e3, 1e3));
  }
  return out;
}

std::vector<double> per_view_reprojection_rms_px(const HandEyeObservations& obs, const Eigen::Isometry3d& X,
                                                 const Eigen::Isometry3d& T_base_target) {
  std::vector<double> out;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    double sum = 0;
    const auto r = view_residuals_px(obs, i, X, T_base_target);
    for (const auto& e : r) sum += e.squaredNorm();
    out.push_back(r.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(r.size())));
  }
  return out;
}

double reprojection_rms_px(const HandEyeObservations& obs, const Eigen::Isometry3d& X,
                           const Eigen::Isometry3d& T_base_target) {
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < obs.size(); ++i)
    for (const auto& e : view_residuals_px(obs, i, X, T_base_target)) {
      sum += e.squaredNorm();
      ++count;
    }
  return count ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
}

HandEyeRefinement refine_hand_eye(const HandEyeObservations& obs, const Eigen::Isometry3d& X0,
                                  const Eigen::Isometry3d& T_base_target0, const HandEyeErrorModel& model) {
  Solver solver(obs, model);
  State s{X0, T_base_target0, std::vector<Eigen::Isometry3d>(obs.size(), Eigen::Isometry3d::Identity())};
  double cost = solver.cost(s);
  double lambda = 1e-3;
  HandEyeRefinement out;
  for (int iter = 0; iter < kMaxIterations; ++iter) {
    bool improved = false;
    for (int attempt = 0; attempt < 10 && !improved; ++attempt) {
      State next;
      if (solver.step(s, lambda, next)) {
        const double next_cost = solver.cost(next);
        if (std::isfinite(next_cost) && next_cost < cost) {
          const double gain = (cost - next_cost) / std::max(cost, 1e-300);
          s = std::move(next);
          cost = next_cost;
          lambda = std::max(lambda / 10, 1e-12);
          improved = true;
          out.iterations = iter + 1;
          if (gain < 1e-10 || solver.last_step_norm() < 1e-12) iter = kMaxIterations;
          continue;
        }
      }
      lambda *= 10;
    }
    if (!improved) break;
  }
  out.T_flange_camera = s.X;
  out.T_base_target = s.T;
  out.flange_correction = std::move(s.D);
  return out;
}

}  // namespace softpick::calib_detail
