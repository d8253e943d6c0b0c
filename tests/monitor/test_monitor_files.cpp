// The monitor's files, read back by small readers written here: PLY (ASCII and
// binary little-endian) and OBJ give the mesh's vertices and faces back, PFM gives
// the disparity back bit for bit (+inf included, bottom row first as Middlebury
// writes it, either endianness read), the PNGs open, the JSON line holds the
// measures, and a writer that cannot write names the file.
#include "softpick/monitor/mesh_io.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick::monitor {
namespace {

using ::testing::HasSubstr;

constexpr float kInf = std::numeric_limits<float>::infinity();

/// A small mesh: a tilted plane over a disc, in front of cameras at 0.25 m.
SurfaceMesh small_mesh() {
  const RectifiedStereo g = rectified_input(400, 0.06, {320, 240}).geometry;
  cv::Mat mask = cv::Mat::zeros(240, 320, CV_8U);
  cv::circle(mask, {160, 120}, 30, cv::Scalar(255), cv::FILLED);
  cv::Mat d(240, 320, CV_32F, cv::Scalar(kInf));
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x)
      if (mask.at<uchar>(y, x)) d.at<float>(y, x) = static_cast<float>(96 + 0.05 * (x - 160) + 0.02 * (y - 120));
  MeshOptions o;
  o.step_px = 8;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.01, -0.02, 0.03);
  return build_surface_mesh(d, mask, g, T, o);
}

struct Ply {
  std::string format;
  std::vector<std::string> vertex_properties;
  std::vector<std::array<float, 4>> vertices;  // x y z [displacement]
  std::vector<std::array<int, 3>> faces;
};

Ply read_ply(const std::filesystem::path& file) {
  const std::string data = softpick::testing::read_all(file);
  Ply ply;
  std::size_t pos = 0;
  std::size_t nv = 0, nf = 0;
  std::string element;
  while (true) {
    const std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) throw std::runtime_error("no end_header");
    const std::string line = data.substr(pos, end - pos);
    pos = end + 1;
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") ls >> ply.format;
    if (word == "element") {
      std::size_t n = 0;
      ls >> element >> n;
      (element == "vertex" ? nv : nf) = n;
    }
    if (word == "property" && element == "vertex") {
      std::string type, name;
      ls >> type >> name;
      EXPECT_EQ(type, "float");
      ply.vertex_properties.push_back(name);
    }
    if (word == "property" && element == "face") {
      EXPECT_EQ(line, "property list uchar int vertex_indices");
    }
    if (word == "end_header") break;
  }
  const std::size_t np = ply.vertex_properties.size();
  if (ply.format == "ascii") {
    std::istringstream body(data.substr(pos));
    for (std::size_t i = 0; i < nv; ++i) {
      std::array<float, 4> v{0, 0, 0, 0};
      for (std::size_t k = 0; k < np; ++k) body >> v[k];
      ply.vertices.push_back(v);
    }
    for (std::size_t i = 0; i < nf; ++i) {
      int count = 0;
      std::array<int, 3> f{};
      body >> count >> f[0] >> f[1] >> f[2];
      EXPECT_EQ(count, 3);
      ply.faces.push_back(f);
    }
    std::string rest;
    body >> rest;
    EXPECT_TRUE(rest.empty()) << "trailing data: " << rest;
  } else {
    EXPECT_EQ(ply.format, "binary_little_endian");
    EXPECT_EQ(data.size() - pos, nv * np * 4 + nf * 13);
    const char* p = data.data() + pos;
    for (std::size_t i = 0; i < nv; ++i) {
      std::array<float, 4> v{0, 0, 0, 0};
      for (std::size_t k = 0; k < np; ++k, p += 4) std::memcpy(&v[k], p, 4);  // the test host is little-endian
      ply.vertices.push_back(v);
    }
    for (std::size_t i = 0; i < nf; ++i) {
      EXPECT_EQ(static_cast<unsigned char>(*p), 3);
      ++p;
      std::array<int, 3> f{};
      for (int k = 0; k < 3; ++k, p += 4) std::memcpy(&f[static_cast<std::size_t>(k)], p, 4);
      ply.faces.push_back(f);
    }
  }
  return ply;
}

void expect_same_mesh(const Ply& ply, const SurfaceMesh& m, const std::vector<double>* disp) {
  ASSERT_EQ(ply.vertices.size(), m.vertices_m.size());
  ASSERT_EQ(ply.faces.size(), m.faces.size());
  for (std::size_t i = 0; i < m.vertices_m.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(ply.vertices[i][static_cast<std::size_t>(k)], static_cast<float>(m.vertices_m[i][k])) << "vertex " << i;
    if (disp != nullptr) {
      EXPECT_EQ(ply.vertices[i][3], static_cast<float>((*disp)[i]));
    }
  }
  for (std::size_t i = 0; i < m.faces.size(); ++i)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(ply.faces[i][static_cast<std::size_t>(k)], m.faces[i][k]);
}

TEST(MonitorFiles, PlyInBothEncodingsGivesTheMeshBack) {
  const SurfaceMesh m = small_mesh();
  ASSERT_GT(m.faces.size(), 20u);
  std::vector<double> disp(m.vertices_m.size());
  for (std::size_t i = 0; i < disp.size(); ++i) disp[i] = 0.1 * static_cast<double>(i) - 1.0;
  const softpick::testing::TempDir dir;
  for (PlyEncoding e : {PlyEncoding::ascii, PlyEncoding::binary_little_endian}) {
    const auto file = dir / (e == PlyEncoding::ascii ? "a.ply" : "b.ply");
    write_ply(file, m, e);
    const Ply plain = read_ply(file);
    EXPECT_EQ(plain.vertex_properties, (std::vector<std::string>{"x", "y", "z"}));
    expect_same_mesh(plain, m, nullptr);
    write_ply(file, m, e, &disp);
    const Ply with = read_ply(file);
    EXPECT_EQ(with.vertex_properties, (std::vector<std::string>{"x", "y", "z", "displacement_mm"}));
    expect_same_mesh(with, m, &disp);
  }
  const std::vector<double> wrong(3, 0.0);
  EXPECT_THROW(write_ply(dir / "c.ply", m, PlyEncoding::ascii, &wrong), InputError);
}

TEST(MonitorFiles, ObjGivesTheMeshBack) {
  const SurfaceMesh m = small_mesh();
  const softpick::testing::TempDir dir;
  write_obj(dir / "m.obj", m);
  std::size_t v = 0, f = 0;
  for (const std::string& line : softpick::testing::read_lines(dir / "m.obj")) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      double x, y, z;
      ls >> x >> y >> z;
      ASSERT_LT(v, m.vertices_m.size());
      EXPECT_LT((Eigen::Vector3d(x, y, z) - m.vertices_m[v]).norm(), 1e-9);
      ++v;
    } else if (tag == "f") {
      int a, b, c;
      ls >> a >> b >> c;
      ASSERT_LT(f, m.faces.size());
      EXPECT_EQ(Eigen::Vector3i(a, b, c), (m.faces[f] + Eigen::Vector3i::Ones()).eval()) << "1-based";
      ++f;
    } else {
      EXPECT_EQ(tag, "#");
    }
  }
  EXPECT_EQ(v, m.vertices_m.size());
  EXPECT_EQ(f, m.faces.size());
}

cv::Mat test_disparity() {
  cv::Mat d(37, 53, CV_32F);
  cv::randu(d, 0, 200);
  d.at<float>(0, 0) = kInf;
  d.at<float>(36, 52) = kInf;
  d(cv::Rect(10, 10, 5, 5)).setTo(kInf);
  d.at<float>(5, 7) = -0.0f;
  d.at<float>(36, 0) = 1.5f;  // bottom-left: the file's first pixel
  return d;
}

TEST(MonitorFiles, PfmRoundTripIsExactIncludingInfinity) {
  const cv::Mat d = test_disparity();
  const softpick::testing::TempDir dir;
  write_pfm(dir / "d.pfm", d);
  const std::string bytes = softpick::testing::read_all(dir / "d.pfm");
  const std::string header = "Pf\n53 37\n-1\n";
  ASSERT_EQ(bytes.substr(0, header.size()), header);
  ASSERT_EQ(bytes.size(), header.size() + 53 * 37 * 4);
  float first = 0;
  std::memcpy(&first, bytes.data() + header.size(), 4);
  EXPECT_EQ(first, 1.5f) << "bottom row first";
  const cv::Mat back = read_pfm(dir / "d.pfm");
  ASSERT_EQ(back.size(), d.size());
  ASSERT_EQ(back.type(), CV_32F);
  EXPECT_EQ(std::memcmp(back.data, d.data, d.total() * 4), 0) << "bit for bit";
  EXPECT_TRUE(std::isinf(back.at<float>(12, 12)));
  EXPECT_TRUE(std::signbit(back.at<float>(5, 7)));
}

TEST(MonitorFiles, PfmReadsBigEndianAndRefusesWhatItCannotRead) {
  const cv::Mat d = test_disparity();
  std::string big = "Pf\n53 37\n1.0\n";
  for (int y = d.rows - 1; y >= 0; --y)
    for (int x = 0; x < d.cols; ++x) {
      char b[4];
      std::memcpy(b, &d.at<float>(y, x), 4);
      big.append({b[3], b[2], b[1], b[0]});
    }
  const softpick::testing::TempDir dir;
  const cv::Mat back = read_pfm(dir.write("big.pfm", big));
  EXPECT_EQ(std::memcmp(back.data, d.data, d.total() * 4), 0);

  auto message = [&](const std::string& name, const std::string& content) {
    try {
      read_pfm(dir.write(name, content));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_THAT(message("colour.pfm", "PF\n2 2\n-1\n"), HasSubstr("colour"));
  EXPECT_THAT(message("short.pfm", "Pf\n4 4\n-1\n" + std::string(20, '\0')), HasSubstr("needs 64 bytes"));
  EXPECT_THAT(message("png.pfm", "\x89PNG..."), HasSubstr("png.pfm"));
  EXPECT_THAT(message("scale.pfm", "Pf\n2 2\n0\n"), HasSubstr("scale"));
  EXPECT_THROW(write_pfm(dir / "x.pfm", cv::Mat(3, 3, CV_8U)), InputError);
}

TEST(MonitorFiles, PngsOpenAndUnknownIsBlack) {
  const softpick::testing::TempDir dir;
  const cv::Mat d = test_disparity();
  write_disparity_png(dir / "d.png", d);
  const cv::Mat png = cv::imread((dir / "d.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(png.size(), d.size());
  EXPECT_EQ(png.at<cv::Vec3b>(12, 12), cv::Vec3b(0, 0, 0));
  EXPECT_NE(png.at<cv::Vec3b>(20, 30), cv::Vec3b(0, 0, 0));

  const SurfaceMesh m = small_mesh();
  std::vector<double> disp(m.vertices_m.size(), 5.0);  // full scale: red
  write_mesh_png(dir / "m.png", m, {320, 240}, &disp);
  const cv::Mat mesh = cv::imread((dir / "m.png").string(), cv::IMREAD_COLOR);
  ASSERT_EQ(mesh.size(), cv::Size(320, 240));
  EXPECT_EQ(mesh.at<cv::Vec3b>(10, 10), cv::Vec3b(0, 0, 0)) << "no mesh there";
  const cv::Vec3b centre = mesh.at<cv::Vec3b>(121, 161);
  EXPECT_GT(centre[2], 100);
  EXPECT_LT(centre[0], 60) << "red, not blue";
  std::vector<double> none(m.vertices_m.size(), 0.0);
  write_mesh_png(dir / "m0.png", m, {320, 240}, &none);
  const cv::Vec3b cold = cv::imread((dir / "m0.png").string(), cv::IMREAD_COLOR).at<cv::Vec3b>(121, 161);
  EXPECT_GT(cold[0], 100);
  EXPECT_LT(cold[2], 60) << "blue at zero";
}

TEST(MonitorFiles, MeasuresAreOneJsonLine) {
  DeformationMeasures m;
  m.frame = 7;
  m.time_s = 1.25;
  m.vertices = 300;
  m.compared_vertices = 280;
  m.hole_samples = 12;
  m.max_indentation_mm = 3.5;
  m.mean_displacement_mm = 0.4;
  m.area_change = 0.02;
  m.volume_change = -0.05;
  m.displacement_mm.assign(280, 1.0);
  const std::string line = measures_json(m);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  EXPECT_EQ(line,
            "{\"frame\":7,\"time_s\":1.25,\"vertices\":300,\"compared_vertices\":280,\"hole_samples\":12,"
            "\"max_indentation_mm\":3.5,\"mean_displacement_mm\":0.4,\"area_change\":0.02,\"volume_change\":-0.05}");
}

TEST(MonitorFiles, AWriterThatCannotWriteNamesTheFile) {
  const softpick::testing::TempDir dir;
  dir.write("blocker", "a file where a folder should be");
  const auto file = dir / "blocker" / "mesh.ply";
  try {
    write_ply(file, small_mesh(), PlyEncoding::ascii);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("blocker"));
  }
  EXPECT_THROW(write_disparity_png(dir / "blocker" / "d.png", test_disparity()), std::runtime_error);
}

}  // namespace
}  // namespace softpick::monitor
