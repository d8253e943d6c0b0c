#include "support/tabb_dataset.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

namespace softpick::test {
namespace {

std::string data_dir() { return std::string(SOFTPICK_SOURCE_DIR) + "/tests/data/tabb_rwhe_dataset1/"; }

// Data lines of a file: '#' comments and blank lines skipped; each line's leading
// name (when `named`) and exactly `count` numbers.
struct Row {
  std::string name;
  std::vector<double> v;
};
std::vector<Row> read_rows(const std::string& file, bool named, std::size_t count) {
  std::ifstream in(data_dir() + file);
  if (!in) throw std::runtime_error(file + ": cannot open");
  std::vector<Row> rows;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    Row r;
    if (named) s >> r.name;
    double x = 0;
    while (s >> x) r.v.push_back(x);
    if (r.v.size() != count)
      throw std::runtime_error(file + ":" + std::to_string(n) + ": expected " + std::to_string(count) + " numbers");
    rows.push_back(std::move(r));
  }
  return rows;
}

// R (row-major 9) then t [mm] → isometry in metres, R re-orthonormalised (the
// files carry 6 significant digits).
Eigen::Isometry3d pose_mm(const std::vector<double>& v) {
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = v[static_cast<std::size_t>(3 * r + c)];
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = Eigen::Vector3d(v[9], v[10], v[11]) * 1e-3;
  return T;
}

}  // namespace

TabbDataset load_tabb_dataset() {
  TabbDataset d;
  d.intrinsics.image_width_px = 640;
  d.intrinsics.image_height_px = 480;
  d.intrinsics.fx_px = 1081.59;
  d.intrinsics.fy_px = 1083.49;
  d.intrinsics.cx_px = 317.249;
  d.intrinsics.cy_px = 245.791;
  d.intrinsics.distortion = {-0.223875, 0.164635, 0.000135341, 0.000967829, -0.0108216};
  d.board.cols = 7;
  d.board.rows = 5;
  d.board.square_mm = 28.5;
  for (const Row& r : read_rows("camera_poses.txt", true, 12)) {
    d.names.push_back(r.name);
    d.T_camera_target.push_back(pose_mm(r.v));
  }
  for (const Row& r : read_rows("robot_poses.txt", false, 12)) d.T_base_flange.push_back(pose_mm(r.v).inverse());
  if (d.T_base_flange.size() != d.T_camera_target.size())
    throw std::runtime_error("tabb dataset: robot and camera pose counts differ");
  const auto z = read_rows("published.txt", false, 4);
  if (z.size() != 4) throw std::runtime_error("published.txt: expected 4 rows");
  std::vector<double> v;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v.push_back(z[static_cast<std::size_t>(r)].v[static_cast<std::size_t>(c)]);
  for (int r = 0; r < 3; ++r) v.push_back(z[static_cast<std::size_t>(r)].v[3]);
  d.published_T_flange_camera = pose_mm(v).inverse();
  return d;
}

std::vector<HandEyeView> tabb_views(const TabbDataset& data, const std::vector<std::size_t>& indices) {
  std::vector<std::size_t> idx = indices;
  if (idx.empty())
    for (std::size_t i = 0; i < data.names.size(); ++i) idx.push_back(i);
  const PinholeCamera camera(data.intrinsics);
  std::vector<HandEyeView> views;
  for (std::size_t i : idx)
    views.push_back({data.names[i], data.T_base_flange[i], project_checkerboard(data.board, camera, data.T_camera_target[i])});
  return views;
}

}  // namespace softpick::test
