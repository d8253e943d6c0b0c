#include "softpick/monitor/mesh_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/core/json_writer.hpp"

namespace softpick::monitor {
namespace {

static_assert(std::endian::native == std::endian::little || std::endian::native == std::endian::big);

void append_le(std::string& out, const void* value, std::size_t bytes) {
  const auto* p = static_cast<const char*>(value);
  if constexpr (std::endian::native == std::endian::little) {
    out.append(p, bytes);
  } else {
    for (std::size_t i = bytes; i-- > 0;) out.push_back(p[i]);
  }
}

void append_float(std::string& out, double v) {
  const float f = static_cast<float>(v);
  append_le(out, &f, sizeof f);
}

void check_displacement(const std::filesystem::path& file, const SurfaceMesh& mesh, const std::vector<double>* d) {
  if (d != nullptr && d->size() != mesh.vertices_m.size())
    throw InputError(fmt::format("{}: {} displacement values for {} vertices", file.string(), d->size(),
                                 mesh.vertices_m.size()));
}

void write_image(const std::filesystem::path& file, const cv::Mat& image) {
  replace_file_atomically(file, [&](const std::filesystem::path& temp) {
    bool ok = false;
    try {
      ok = cv::imwrite(temp.string(), image);
    } catch (const cv::Exception& e) {
      throw Error(fmt::format("{}: cannot write the image: {}", file.string(), e.what()));
    }
    if (!ok) throw Error(fmt::format("{}: cannot write the image", file.string()));
  });
}

}  // namespace

void write_ply(const std::filesystem::path& file, const SurfaceMesh& mesh, PlyEncoding encoding,
               const std::vector<double>* per_vertex_displacement_mm) {
  check_displacement(file, mesh, per_vertex_displacement_mm);
  const bool binary = encoding == PlyEncoding::binary_little_endian;
  std::string out;
  out += fmt::format(
      "ply\nformat {} 1.0\ncomment softpick deformation monitor: vertices in the gripper frame [m]\n"
      "element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
      binary ? "binary_little_endian" : "ascii", mesh.vertices_m.size());
  if (per_vertex_displacement_mm != nullptr) out += "property float displacement_mm\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n", mesh.faces.size());
  out.reserve(out.size() + mesh.vertices_m.size() * (binary ? 16 : 48) + mesh.faces.size() * (binary ? 13 : 24));
  for (std::size_t i = 0; i < mesh.vertices_m.size(); ++i) {
    const Eigen::Vector3d& v = mesh.vertices_m[i];
    if (binary) {
      append_float(out, v.x());
      append_float(out, v.y());
      append_float(out, v.z());
      if (per_vertex_displacement_mm != nullptr) append_float(out, (*per_vertex_displacement_mm)[i]);
    } else {
      // %.9g: a float read back is the float written.
      out += fmt::format("{:.9g} {:.9g} {:.9g}", static_cast<float>(v.x()), static_cast<float>(v.y()),
                         static_cast<float>(v.z()));
      if (per_vertex_displacement_mm != nullptr)
        out += fmt::format(" {:.9g}", static_cast<float>((*per_vertex_displacement_mm)[i]));
      out += '\n';
    }
  }
  for (const Eigen::Vector3i& f : mesh.faces) {
    if (binary) {
      out.push_back(static_cast<char>(3));
      for (int j = 0; j < 3; ++j) {
        const std::int32_t index = f[j];
        append_le(out, &index, sizeof index);
      }
    } else {
      out += fmt::format("3 {} {} {}\n", f[0], f[1], f[2]);
    }
  }
  write_file_atomically(file, out);
}

void write_obj(const std::filesystem::path& file, const SurfaceMesh& mesh) {
  std::string out = "# softpick deformation monitor: vertices in the gripper frame [m]\n";
  out.reserve(out.size() + mesh.vertices_m.size() * 40 + mesh.faces.size() * 20);
  for (const Eigen::Vector3d& v : mesh.vertices_m) out += fmt::format("v {:.9g} {:.9g} {:.9g}\n", v.x(), v.y(), v.z());
  for (const Eigen::Vector3i& f : mesh.faces) out += fmt::format("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
  write_file_atomically(file, out);
}

void write_pfm(const std::filesystem::path& file, const cv::Mat& image) {
  if (image.empty() || image.type() != CV_32FC1)
    throw InputError(fmt::format("{}: a PFM holds a one-channel CV_32F image, got {}×{} of type {}", file.string(),
                                 image.cols, image.rows, cv::typeToString(image.type())));
  std::string out = fmt::format("Pf\n{} {}\n-1\n", image.cols, image.rows);
  out.reserve(out.size() + static_cast<std::size_t>(image.total()) * 4);
  // Bottom row first, little-endian (the negative scale says so).
  for (int y = image.rows - 1; y >= 0; --y) {
    const float* row = image.ptr<float>(y);
    if constexpr (std::endian::native == std::endian::little) {
      out.append(reinterpret_cast<const char*>(row), static_cast<std::size_t>(image.cols) * sizeof(float));
    } else {
      for (int x = 0; x < image.cols; ++x) append_le(out, row + x, sizeof(float));
    }
  }
  write_file_atomically(file, out);
}

cv::Mat read_pfm(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the PFM file", name));
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string data = ss.str();
  // Header: three whitespace-separated tokens (type, "width height", scale), then
  // exactly one whitespace byte before the pixels.
  std::size_t pos = 0;
  auto token = [&](const char* what) {
    while (pos < data.size() && std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
    const std::size_t start = pos;
    while (pos < data.size() && !std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
    if (start == pos) throw InputError(fmt::format("{}: PFM header ends before its {}", name, what));
    return data.substr(start, pos - start);
  };
  const std::string type = token("type");
  if (type == "PF")
    throw InputError(fmt::format("{}: a colour PFM (PF); expected a one-channel one (Pf)", name));
  if (type != "Pf") throw InputError(fmt::format("{}: not a PFM file (starts with '{}', expected Pf)", name, type.substr(0, 8)));
  auto integer = [&](const char* what) {
    const std::string t = token(what);
    std::size_t used = 0;
    long v = 0;
    try {
      v = std::stol(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != t.size() || v <= 0 || v > 1 << 20)
      throw InputError(fmt::format("{}: PFM {} '{}' is not a positive integer", name, what, t.substr(0, 16)));
    return static_cast<int>(v);
  };
  const int width = integer("width"), height = integer("height");
  const std::string scale_text = token("scale");
  double scale = 0;
  try {
    scale = std::stod(scale_text);
  } catch (const std::exception&) {
    scale = 0;
  }
  if (!(scale != 0) || !std::isfinite(scale))
    throw InputError(fmt::format("{}: PFM scale '{}' is not a non-zero number", name, scale_text.substr(0, 16)));
  ++pos;  // the single whitespace byte after the scale
  const std::size_t bytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4;
  if (pos > data.size() || data.size() - pos < bytes)
    throw InputError(fmt::format("{}: PFM of {}×{} needs {} bytes of pixels, the file holds {}", name, width, height,
                                 bytes, pos > data.size() ? 0 : data.size() - pos));
  const bool little = scale < 0;
  const bool swap = little != (std::endian::native == std::endian::little);
  cv::Mat out(height, width, CV_32F);
  const char* src = data.data() + pos;
  for (int y = height - 1; y >= 0; --y) {
    float* row = out.ptr<float>(y);
    for (int x = 0; x < width; ++x, src += 4) {
      char b[4];
      std::memcpy(b, src, 4);
      if (swap) {
        std::swap(b[0], b[3]);
        std::swap(b[1], b[2]);
      }
      std::memcpy(row + x, b, 4);
    }
  }
  return out;
}

void write_disparity_png(const std::filesystem::path& file, const cv::Mat& disparity) {
  if (disparity.empty() || disparity.type() != CV_32FC1)
    throw InputError(fmt::format("{}: expected a CV_32F disparity, got type {}", file.string(),
                                 cv::typeToString(disparity.type())));
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int y = 0; y < disparity.rows; ++y) {
    const float* row = disparity.ptr<float>(y);
    for (int x = 0; x < disparity.cols; ++x)
      if (std::isfinite(row[x])) {
        lo = std::min(lo, row[x]);
        hi = std::max(hi, row[x]);
      }
  }
  cv::Mat grey(disparity.size(), CV_8U, cv::Scalar(0)), known(disparity.size(), CV_8U, cv::Scalar(0));
  const float span = hi > lo ? hi - lo : 1.0f;
  for (int y = 0; y < disparity.rows; ++y) {
    const float* row = disparity.ptr<float>(y);
    uchar* g = grey.ptr<uchar>(y);
    uchar* k = known.ptr<uchar>(y);
    for (int x = 0; x < disparity.cols; ++x)
      if (std::isfinite(row[x])) {
        g[x] = cv::saturate_cast<uchar>(255.0f * (row[x] - lo) / span);
        k[x] = 255;
      }
  }
  cv::Mat colour;
  cv::applyColorMap(grey, colour, cv::COLORMAP_TURBO);
  cv::Mat out(disparity.size(), CV_8UC3, cv::Scalar::all(0));
  colour.copyTo(out, known);
  write_image(file, out);
}

void write_mesh_png(const std::filesystem::path& file, const SurfaceMesh& mesh, cv::Size image_size,
                    const std::vector<double>* per_vertex_displacement_mm, double full_scale_mm) {
  check_displacement(file, mesh, per_vertex_displacement_mm);
  if (image_size.width <= 0 || image_size.height <= 0)
    throw InputError(fmt::format("{}: empty image size {}×{}", file.string(), image_size.width, image_size.height));
  if (!(full_scale_mm > 0))
    throw InputError(fmt::format("{}: full_scale_mm must be positive, got {}", file.string(), full_scale_mm));
  cv::Mat lut_in(1, 256, CV_8U), lut;
  for (int i = 0; i < 256; ++i) lut_in.at<uchar>(i) = static_cast<uchar>(i);
  cv::applyColorMap(lut_in, lut, cv::COLORMAP_JET);  // 0 blue … 255 red
  cv::Mat out(image_size, CV_8UC3, cv::Scalar::all(0));
  for (const Eigen::Vector3i& f : mesh.faces) {
    std::array<cv::Point, 3> pts;
    double sum = 0;
    int known = 0;
    for (int j = 0; j < 3; ++j) {
      const cv::Point2f& p = mesh.vertex_pixels[static_cast<std::size_t>(f[j])];
      pts[static_cast<std::size_t>(j)] = cv::Point(cvRound(p.x), cvRound(p.y));
      if (per_vertex_displacement_mm != nullptr) {
        const double d = (*per_vertex_displacement_mm)[static_cast<std::size_t>(f[j])];
        if (std::isfinite(d)) {
          sum += d;
          ++known;
        }
      }
    }
    cv::Scalar colour(160, 160, 160);  // no displacement known
    if (known > 0) {
      const int i = std::clamp(static_cast<int>(std::lround(255.0 * sum / known / full_scale_mm)), 0, 255);
      const cv::Vec3b c = lut.at<cv::Vec3b>(i);
      colour = cv::Scalar(c[0], c[1], c[2]);
    }
    cv::fillConvexPoly(out, pts.data(), 3, colour, cv::LINE_8);
  }
  // The grid's edges, so the sampling shows (as the paper's Figure 3).
  for (const Eigen::Vector3i& f : mesh.faces)
    for (int j = 0; j < 3; ++j) {
      const cv::Point2f& p = mesh.vertex_pixels[static_cast<std::size_t>(f[j])];
      const cv::Point2f& q = mesh.vertex_pixels[static_cast<std::size_t>(f[(j + 1) % 3])];
      cv::line(out, cv::Point(cvRound(p.x), cvRound(p.y)), cv::Point(cvRound(q.x), cvRound(q.y)),
               cv::Scalar(40, 40, 40), 1, cv::LINE_8);
    }
  write_image(file, out);
}

std::string measures_json(const DeformationMeasures& m) {
  JsonWriter w;
  w.begin_object();
  w.field("frame", m.frame);
  w.field("time_s", m.time_s);
  w.field("vertices", m.vertices);
  w.field("compared_vertices", m.compared_vertices);
  w.field("hole_samples", m.hole_samples);
  w.field("max_indentation_mm", m.max_indentation_mm);
  w.field("mean_displacement_mm", m.mean_displacement_mm);
  w.field("area_change", m.area_change);
  w.field("volume_change", m.volume_change);
  w.end_object();
  return w.str();
}

}  // namespace softpick::monitor
