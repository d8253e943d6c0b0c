#pragma once
// How much the object has deformed since first contact: the current mesh against
// the reference mesh captured then, sample by sample on the same grid (the grid
// is fixed at the reference, so sample k is the same image location in both).
#include <optional>
#include <vector>

#include "softpick/monitor/surface_mesh.hpp"

namespace softpick::monitor {

struct DeformationMeasures {
  int frame = 0;
  double time_s = 0;
  int vertices = 0;            ///< of the current mesh
  int compared_vertices = 0;   ///< samples with a vertex in both meshes
  int hole_samples = 0;        ///< current mesh's holes (fingers, failed matches)
  /// Per compared sample, the displacement along the reference surface's inward
  /// normal (towards the object's inside) [mm]; positive = pushed in.
  std::vector<double> displacement_mm;
  std::vector<int> compared_samples;  ///< grid sample index of each displacement_mm
  /// The largest inward displacement, robust to wrong samples: the largest third-
  /// largest displacement of a compared sample's 3 × 3 grid neighbourhood (at
  /// least 4 compared samples in it), so one or two bad samples cannot make it. Not
  /// a percentile over the whole surface: a contact's dent covers a few percent of
  /// it, and the 95th percentile would miss it.
  double max_indentation_mm = 0;
  double mean_displacement_mm = 0;
  double area_change = 0;          ///< (A − A_ref) / A_ref of the compared triangles
  double volume_change = 0;        ///< relative change of the volume between the surface and the reference plane
};

/// Compares `current` with `reference` (built on the same grid). Throws
/// InputError when the grids differ. The reference's normal at a sample comes from
/// its grid neighbours; samples without a neighbour across and along the grid
/// have none and are not compared. The reference plane of volume_change: fitted to
/// the compared reference vertices, placed through the one furthest from the
/// cameras.
DeformationMeasures compare_to_reference(const SurfaceMesh& reference, const SurfaceMesh& current);

/// measures.displacement_mm laid out per vertex of `current` (NaN where the vertex
/// was not compared), for write_ply and write_mesh_png.
std::vector<double> displacement_per_vertex(const SurfaceMesh& current, const DeformationMeasures& measures);

}  // namespace softpick::monitor
