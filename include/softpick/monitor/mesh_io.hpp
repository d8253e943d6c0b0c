#pragma once
// Files of the monitor, readable by MeshLab, Blender, Open3D and the stereo
// benchmarks' tools. Every writer writes atomically (temp file + rename) and
// throws std::runtime_error naming the file on failure.
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "softpick/monitor/deformation.hpp"
#include "softpick/monitor/surface_mesh.hpp"

namespace softpick::monitor {

enum class PlyEncoding { ascii, binary_little_endian };

/// PLY with vertex x y z (float, metres) and an optional per-vertex
/// `displacement_mm` property (float), and faces (vertex_indices, int).
void write_ply(const std::filesystem::path& file, const SurfaceMesh& mesh, PlyEncoding encoding,
               const std::vector<double>* per_vertex_displacement_mm = nullptr);
/// Wavefront OBJ (v x y z, f i j k, 1-based).
void write_obj(const std::filesystem::path& file, const SurfaceMesh& mesh);

/// Portable float map ("Pf", little-endian scale −1, bottom row first) of a CV_32F
/// image; +infinity for unknown, as Middlebury writes it.
void write_pfm(const std::filesystem::path& file, const cv::Mat& image);
/// Reads a one-channel PFM (either endianness) into CV_32F, top row first.
cv::Mat read_pfm(const std::filesystem::path& file);

/// A colour PNG of a disparity (unknown black).
void write_disparity_png(const std::filesystem::path& file, const cv::Mat& disparity);
/// A PNG of the mesh seen from the cameras, its triangles coloured by displacement
/// (blue 0 → red at `full_scale_mm`), holes left black.
void write_mesh_png(const std::filesystem::path& file, const SurfaceMesh& mesh, cv::Size image_size,
                    const std::vector<double>* per_vertex_displacement_mm, double full_scale_mm = 5.0);

/// One JSON line of the measures (no per-vertex arrays).
std::string measures_json(const DeformationMeasures& m);

}  // namespace softpick::monitor
