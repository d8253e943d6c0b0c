#include "softpick/arm/pose_history.hpp"

#include <algorithm>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

double steady_seconds(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(t.time_since_epoch()).count();
}

}  // namespace

PoseHistory::PoseHistory(double window_s) : window_s_(window_s) {
  if (!(window_s > 0)) throw InputError("pose history: the window must be > 0 s");
}

void PoseHistory::record(const ArmState& state) {
  std::lock_guard lock(mu_);
  if (!poses_.empty() && state.robot_time_s <= poses_.back().robot_time_s) return;
  poses_.push_back({state.robot_time_s, isometry_from_ur_pose(state.tcp_pose)});
  offsets_.push_back({state.robot_time_s, state.robot_time_s - steady_seconds(state.received)});
  while (poses_.size() > 2 && poses_.front().robot_time_s < state.robot_time_s - window_s_) poses_.pop_front();
  while (offsets_.size() > 1 && offsets_.front().robot_time_s < state.robot_time_s - window_s_) offsets_.pop_front();
}

std::optional<Eigen::Isometry3d> PoseHistory::pose_at(double t, double max_extrapolation_s) const {
  std::lock_guard lock(mu_);
  if (poses_.empty() || t < poses_.front().robot_time_s) return std::nullopt;
  if (t >= poses_.back().robot_time_s) {
    if (t - poses_.back().robot_time_s > max_extrapolation_s) return std::nullopt;
    return poses_.back().T_base_flange;
  }
  const auto after = std::upper_bound(poses_.begin(), poses_.end(), t,
                                      [](double v, const TimedPose& p) { return v < p.robot_time_s; });
  const TimedPose& b = *after;
  const TimedPose& a = *(after - 1);
  const double s = (t - a.robot_time_s) / (b.robot_time_s - a.robot_time_s);
  const Eigen::Quaterniond qa(a.T_base_flange.linear()), qb(b.T_base_flange.linear());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = qa.slerp(s, qb).toRotationMatrix();
  out.translation() = (1 - s) * a.T_base_flange.translation() + s * b.T_base_flange.translation();
  return out;
}

std::optional<double> PoseHistory::robot_time_of(std::chrono::steady_clock::time_point at) const {
  std::lock_guard lock(mu_);
  if (offsets_.empty()) return std::nullopt;
  double best = offsets_.front().offset_s;
  for (const auto& o : offsets_) best = std::max(best, o.offset_s);
  return steady_seconds(at) + best;
}

std::optional<TimedPose> PoseHistory::newest() const {
  std::lock_guard lock(mu_);
  if (poses_.empty()) return std::nullopt;
  return poses_.back();
}

std::size_t PoseHistory::size() const {
  std::lock_guard lock(mu_);
  return poses_.size();
}

PoseHistoryRecorder::PoseHistoryRecorder(const ArmStateReader& reader, PoseHistory& history)
    : reader_(reader), history_(history) {
  thread_ = std::thread([this] {
    while (!stop_.load()) {
      if (const auto s = reader_.wait_for_next_state(0.05)) history_.record(*s);
    }
  });
}

PoseHistoryRecorder::~PoseHistoryRecorder() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

}  // namespace softpick
