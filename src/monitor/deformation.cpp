#include "softpick/monitor/deformation.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>

#include "softpick/core/errors.hpp"

namespace softpick::monitor {
namespace {

bool same_grid(const SurfaceMesh& a, const SurfaceMesh& b) {
  return a.grid_cols == b.grid_cols && a.grid_rows == b.grid_rows && a.step_px == b.step_px &&
         a.origin_px == b.origin_px &&
         a.vertex_of_sample.size() == static_cast<std::size_t>(a.grid_cols) * static_cast<std::size_t>(a.grid_rows) &&
         b.vertex_of_sample.size() == a.vertex_of_sample.size();
}

std::string grid_text(const SurfaceMesh& m) {
  return fmt::format("{}×{} samples every {} px from ({}, {})", m.grid_cols, m.grid_rows, m.step_px, m.origin_px.x,
                     m.origin_px.y);
}

/// The reference's inward unit normal at sample (r, c) from its grid neighbours
/// (central differences where both exist); false without a tangent along each axis.
bool inward_normal(const SurfaceMesh& m, int r, int c, Eigen::Vector3d& n) {
  auto vertex = [&](int rr, int cc) -> const Eigen::Vector3d* {
    if (rr < 0 || cc < 0 || rr >= m.grid_rows || cc >= m.grid_cols) return nullptr;
    const int v = m.vertex_of_sample[static_cast<std::size_t>(m.sample_index(rr, cc))];
    return v >= 0 ? &m.vertices_m[static_cast<std::size_t>(v)] : nullptr;
  };
  const Eigen::Vector3d* centre = vertex(r, c);
  auto tangent = [&](const Eigen::Vector3d* before, const Eigen::Vector3d* after, Eigen::Vector3d& t) {
    if (before != nullptr && after != nullptr) t = *after - *before;
    else if (after != nullptr) t = *after - *centre;
    else if (before != nullptr) t = *centre - *before;
    else return false;
    return true;
  };
  Eigen::Vector3d tu, tv;
  if (!tangent(vertex(r, c - 1), vertex(r, c + 1), tu) || !tangent(vertex(r - 1, c), vertex(r + 1, c), tv)) return false;
  // Image u and v (right, down) make a right-handed pair with the viewing
  // direction: u × v points away from the cameras, into the object.
  n = tu.cross(tv);
  const double norm = n.norm();
  if (!(norm > 0)) return false;
  n /= norm;
  return true;
}

double triangle_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

}  // namespace

DeformationMeasures compare_to_reference(const SurfaceMesh& reference, const SurfaceMesh& current) {
  if (!same_grid(reference, current))
    throw InputError(fmt::format("deformation: the current mesh's grid ({}) is not the reference's ({})",
                                 grid_text(current), grid_text(reference)));
  DeformationMeasures out;
  out.vertices = static_cast<int>(current.vertices_m.size());
  out.hole_samples = current.hole_samples;

  const std::size_t samples = reference.vertex_of_sample.size();
  // Per sample: its index into displacement_mm, −1 when not compared.
  std::vector<int> compared(samples, -1);
  std::vector<Eigen::Vector3d> normals;
  for (int r = 0; r < reference.grid_rows; ++r)
    for (int c = 0; c < reference.grid_cols; ++c) {
      const int k = reference.sample_index(r, c);
      const int vr = reference.vertex_of_sample[static_cast<std::size_t>(k)];
      const int vc = current.vertex_of_sample[static_cast<std::size_t>(k)];
      if (vr < 0 || vc < 0) continue;
      Eigen::Vector3d n;
      if (!inward_normal(reference, r, c, n)) continue;
      const Eigen::Vector3d d =
          current.vertices_m[static_cast<std::size_t>(vc)] - reference.vertices_m[static_cast<std::size_t>(vr)];
      compared[static_cast<std::size_t>(k)] = static_cast<int>(out.displacement_mm.size());
      out.displacement_mm.push_back(1e3 * d.dot(n));
      out.compared_samples.push_back(k);
      normals.push_back(n);
    }
  out.compared_vertices = static_cast<int>(out.displacement_mm.size());
  if (out.displacement_mm.empty()) return out;

  double sum = 0;
  for (double v : out.displacement_mm) sum += v;
  out.mean_displacement_mm = sum / static_cast<double>(out.displacement_mm.size());

  // Robust maximum: each sample's neighbourhood (3 × 3 on the grid) offers its
  // third largest displacement. A wrong sample, or two, cannot make it (each
  // sample is already the median of its window, so it takes a cluster of bad
  // windows); a dent's peak loses only the curvature over one grid step, which a
  // neighbourhood median (the fifth largest) would lose more of.
  double best = -std::numeric_limits<double>::infinity();
  std::array<double, 9> nb{};
  for (std::size_t i = 0; i < out.compared_samples.size(); ++i) {
    const int k = out.compared_samples[i];
    const int r = k / reference.grid_cols, c = k % reference.grid_cols;
    int count = 0;
    for (int rr = std::max(0, r - 1); rr <= std::min(reference.grid_rows - 1, r + 1); ++rr)
      for (int cc = std::max(0, c - 1); cc <= std::min(reference.grid_cols - 1, c + 1); ++cc) {
        const int j = compared[static_cast<std::size_t>(reference.sample_index(rr, cc))];
        if (j >= 0) nb[static_cast<std::size_t>(count++)] = out.displacement_mm[static_cast<std::size_t>(j)];
      }
    if (count < 4) continue;
    std::nth_element(nb.begin(), nb.begin() + 2, nb.begin() + count, std::greater<>());
    best = std::max(best, nb[2]);
  }
  out.max_indentation_mm = std::isfinite(best) ? best : 0.0;

  // Area and volume over the reference's triangles whose three samples were compared.
  std::vector<int> sample_of_vertex(reference.vertices_m.size(), -1);
  for (std::size_t k = 0; k < samples; ++k)
    if (reference.vertex_of_sample[k] >= 0) sample_of_vertex[static_cast<std::size_t>(reference.vertex_of_sample[k])] =
        static_cast<int>(k);

  // The reference plane: least-squares fit of the compared reference vertices,
  // normal pointing into the object, through the vertex furthest from the cameras.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), mean_normal = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < out.compared_samples.size(); ++i) {
    mean += reference.vertices_m[static_cast<std::size_t>(
        reference.vertex_of_sample[static_cast<std::size_t>(out.compared_samples[i])])];
    mean_normal += normals[i];
  }
  mean /= static_cast<double>(out.compared_samples.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int k : out.compared_samples) {
    const Eigen::Vector3d p =
        reference.vertices_m[static_cast<std::size_t>(reference.vertex_of_sample[static_cast<std::size_t>(k)])] - mean;
    cov += p * p.transpose();
  }
  Eigen::Vector3d plane_n = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
  if (plane_n.dot(mean_normal) < 0) plane_n = -plane_n;
  double deepest = -std::numeric_limits<double>::infinity();
  for (int k : out.compared_samples)
    deepest = std::max(deepest, plane_n.dot(reference.vertices_m[static_cast<std::size_t>(
                                    reference.vertex_of_sample[static_cast<std::size_t>(k)])]));
  auto height = [&](const Eigen::Vector3d& p) { return deepest - plane_n.dot(p); };

  double area_ref = 0, area_cur = 0, volume_ref = 0, volume_cur = 0;
  for (const Eigen::Vector3i& f : reference.faces) {
    std::array<int, 3> cur{};
    bool all = true;
    for (int j = 0; j < 3; ++j) {
      const int k = sample_of_vertex[static_cast<std::size_t>(f[j])];
      if (k < 0 || compared[static_cast<std::size_t>(k)] < 0) {
        all = false;
        break;
      }
      cur[static_cast<std::size_t>(j)] = current.vertex_of_sample[static_cast<std::size_t>(k)];
    }
    if (!all) continue;
    const auto& ra = reference.vertices_m[static_cast<std::size_t>(f[0])];
    const auto& rb = reference.vertices_m[static_cast<std::size_t>(f[1])];
    const auto& rc = reference.vertices_m[static_cast<std::size_t>(f[2])];
    const auto& ca = current.vertices_m[static_cast<std::size_t>(cur[0])];
    const auto& cb = current.vertices_m[static_cast<std::size_t>(cur[1])];
    const auto& cc = current.vertices_m[static_cast<std::size_t>(cur[2])];
    area_ref += triangle_area(ra, rb, rc);
    area_cur += triangle_area(ca, cb, cc);
    // A prism from the triangle down to the plane: its area projected on the plane
    // times its vertices' mean height above it.
    auto prism = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
      const double projected = 0.5 * std::abs((b - a).cross(c - a).dot(plane_n));
      return projected * (height(a) + height(b) + height(c)) / 3.0;
    };
    volume_ref += prism(ra, rb, rc);
    volume_cur += prism(ca, cb, cc);
  }
  if (area_ref > 0) out.area_change = (area_cur - area_ref) / area_ref;
  if (volume_ref > 0) out.volume_change = (volume_cur - volume_ref) / volume_ref;
  return out;
}

std::vector<double> displacement_per_vertex(const SurfaceMesh& current, const DeformationMeasures& measures) {
  std::vector<double> out(current.vertices_m.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < measures.compared_samples.size() && i < measures.displacement_mm.size(); ++i) {
    const auto k = static_cast<std::size_t>(measures.compared_samples[i]);
    if (k >= current.vertex_of_sample.size()) continue;
    const int v = current.vertex_of_sample[k];
    if (v >= 0) out[static_cast<std::size_t>(v)] = measures.displacement_mm[i];
  }
  return out;
}

}  // namespace softpick::monitor
