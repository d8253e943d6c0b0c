#pragma once
// What the cell made of one frame, as one JSON line — written by `softpick run
// --record` into the session (plans.jsonl) and by `softpick dry-run` (frames.jsonl),
// so a replay can be compared with the live run line by line. Numbers carry 17
// significant digits: equal lines mean bit-identical detections and plans.
//
// The planning context (the robot time at which the plan was made and the
// flange pose it started from) is not in the frame: the live run records it in
// plan_context.csv so the replay plans from exactly the same state.
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>

#include "softpick/cell/frame_pipeline.hpp"

namespace softpick {

/// One JSON object (no newline): frame index and time, detections (pixel, area,
/// diameter, track, base-frame estimate), the chosen plan and the rejections.
std::string frame_result_json(const FrameResult& result, std::uint64_t frame_index);

struct PlanContext {
  double now_s = 0;  ///< robot time the plan was made
  /// The flange pose it started from, as the link reported it (a UR pose vector:
  /// converting it to an isometry is then the same computation live and in replay).
  UrPose from{};
};

/// plan_context.csv: index,now_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad (header first).
std::string plan_context_csv_header();
std::string plan_context_csv_line(std::uint64_t frame_index, const PlanContext& context);
/// Reads a plan_context.csv. Throws InputError naming the file and line.
std::map<std::uint64_t, PlanContext> read_plan_contexts(const std::filesystem::path& path);

}  // namespace softpick
