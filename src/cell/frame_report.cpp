#include "softpick/cell/frame_report.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "softpick/core/errors.hpp"
#include "softpick/core/json_writer.hpp"

namespace softpick {
namespace {

// The JSON writer's own number format may round; a replay comparison needs every bit.
std::string exact(double v) { return fmt::format("{:.17g}", v); }

void exact_array(std::string& out, std::initializer_list<double> values) {
  out += '[';
  bool first = true;
  for (double v : values) {
    if (!first) out += ',';
    first = false;
    out += std::isfinite(v) ? exact(v) : "null";
  }
  out += ']';
}

void pose_array(std::string& out, const Eigen::Isometry3d& T) {
  const UrPose p = ur_pose_from_isometry(T);
  exact_array(out, {p[0], p[1], p[2], p[3], p[4], p[5]});
}

std::string quoted(const std::string& s) {
  JsonWriter w;
  w.value(s);
  return w.str();
}

}  // namespace

std::string frame_result_json(const FrameResult& r, std::uint64_t frame_index) {
  std::string out = fmt::format("{{\"frame\":{},\"robot_time_s\":{},\"flange_pose\":", frame_index, exact(r.robot_time_s));
  pose_array(out, r.T_base_flange);
  out += ",\"detections\":[";
  for (std::size_t i = 0; i < r.detections.size(); ++i) {
    const DetectedFruit& d = r.detections[i];
    if (i) out += ',';
    out += "{\"pixel\":";
    exact_array(out, {d.u_px, d.v_px});
    out += fmt::format(",\"area_px\":{},\"diameter_px\":{},\"score\":{},\"track\":{}", d.area_px, exact(d.diameter_px),
                       exact(d.score), r.track_ids[i]);
    if (r.observations[i]) {
      const auto& o = *r.observations[i];
      out += ",\"base_m\":";
      exact_array(out, {o.position_m.x(), o.position_m.y(), o.position_m.z()});
      out += fmt::format(",\"diameter_mm\":{}", exact(o.diameter_mm));
    }
    out += '}';
  }
  out += "],\"plan\":";
  if (r.plan) {
    const GraspPlan& p = *r.plan;
    out += fmt::format("{{\"fruit\":{},\"plan_time_s\":{},\"diameter_mm\":{},\"inflate_s\":{},\"moving\":{},",
                       p.track_id, exact(p.plan_time_s), exact(p.diameter_mm), exact(p.inflate_s),
                       p.moving ? "true" : "false");
    out += "\"belt_velocity_m_s\":";
    exact_array(out, {p.belt_velocity_m_s.x(), p.belt_velocity_m_s.y()});
    out += fmt::format(",\"intercept_time_s\":{},\"valve_on_time_s\":{},\"lift_time_s\":{},\"grasp_point_m\":",
                       exact(p.intercept_time_s), exact(p.valve_on_time_s), exact(p.lift_time_s));
    exact_array(out, {p.grasp_point_m.x(), p.grasp_point_m.y(), p.grasp_point_m.z()});
    out += ",\"approach_flange\":";
    pose_array(out, p.approach_flange);
    out += ",\"grasp_flange\":";
    pose_array(out, p.grasp_flange);
    out += fmt::format(",\"ideal_cycle_s\":{}}}", exact(p.ideal_cycle_s));
  } else {
    out += "null";
  }
  out += ",\"rejected\":[";
  for (std::size_t i = 0; i < r.rejections.size(); ++i) {
    if (i) out += ',';
    out += fmt::format("{{\"fruit\":{},\"reason\":{}}}", r.rejections[i].track_id, quoted(r.rejections[i].reason));
  }
  out += "]";
  if (r.entering > 0) out += fmt::format(",\"entering\":{}", r.entering);
  if (!r.hold.empty()) out += fmt::format(",\"hold\":{}", quoted(r.hold));
  out += "}";
  return out;
}

std::string plan_context_csv_header() { return "index,now_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad"; }

std::string plan_context_csv_line(std::uint64_t frame_index, const PlanContext& c) {
  const UrPose& p = c.from;
  return fmt::format("{},{},{},{},{},{},{},{}", frame_index, exact(c.now_s), exact(p[0]), exact(p[1]), exact(p[2]),
                     exact(p[3]), exact(p[4]), exact(p[5]));
}

std::map<std::uint64_t, PlanContext> read_plan_contexts(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot be read", path.string()));
  std::map<std::uint64_t, PlanContext> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1) {
      if (line != plan_context_csv_header())
        throw InputError(fmt::format("{}:1: expected the header '{}', got '{}'", path.string(),
                                     plan_context_csv_header(), line));
      continue;
    }
    if (line.empty()) continue;
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    std::uint64_t index = 0;
    for (int i = 0; std::getline(ss, cell, ','); ++i) {
      try {
        std::size_t used = 0;
        if (i == 0) index = std::stoull(cell, &used);
        else v.push_back(std::stod(cell, &used));
        if (used != cell.size()) throw std::invalid_argument(cell);
      } catch (const std::exception&) {
        throw InputError(fmt::format("{}:{}: field {}: expected a number, got '{}'", path.string(), line_no, i + 1, cell));
      }
    }
    if (v.size() != 7)
      throw InputError(fmt::format("{}:{}: expected 8 fields, got {}", path.string(), line_no, v.size() + 1));
    PlanContext c;
    c.now_s = v[0];
    c.from = {v[1], v[2], v[3], v[4], v[5], v[6]};
    out[index] = c;
  }
  return out;
}

}  // namespace softpick
