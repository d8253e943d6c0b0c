#include "softpick/calib/pose_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"

namespace softpick {
namespace {

constexpr double kPi = 3.14159265358979323846;
// No UR arm reaches 5 m; a larger translation is a file in millimetres.
constexpr double kMaxTranslationM = 5.0;
// Text files carry ~6–9 significant digits; orthonormality is checked to that.
constexpr double kOrthonormalTolerance = 1e-4;
constexpr double kRotationNormTolerance = 1e-6;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// Numbers of a data line; throws for a token that is not a finite number.
std::vector<double> numbers(std::string text, const std::string& file, int line) {
  for (char& c : text)
    if (c == ',' || c == '[' || c == ']' || c == ';') c = ' ';
  std::istringstream in(text);
  std::vector<double> out;
  std::string token;
  while (in >> token) {
    if (token == "p") continue;  // UR's p[...] prefix, split off by the '[' replacement
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size() || !std::isfinite(v))
      throw CalibrationError(file, line, "", fmt::format("'{}' is not a finite number", token));
    out.push_back(v);
  }
  return out;
}

Eigen::Isometry3d pose_from_matrix(const std::vector<double>& m, const std::string& file, int line) {
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = m[static_cast<std::size_t>(4 * r + c)];
  const Eigen::Vector4d bottom = T.row(3).transpose();
  const Eigen::Vector4d right = T.col(3);
  const bool bottom_ok = (bottom - Eigen::Vector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-6;
  if (!bottom_ok) {
    if ((right - Eigen::Vector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-6)
      throw CalibrationError(file, line, "",
                             fmt::format("the translation ({}, {}, {}) is in the bottom row: this is the transpose "
                                         "(column-major layout) of a pose; write T_base_flange row-major with the "
                                         "translation in the last column and 0 0 0 1 as the last row",
                                         bottom(0), bottom(1), bottom(2)));
    throw CalibrationError(file, line, "",
                           fmt::format("the last row of a 4×4 pose must be 0 0 0 1, found {} {} {} {}", bottom(0),
                                       bottom(1), bottom(2), bottom(3)));
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (orth > kOrthonormalTolerance || det < 0)
    throw CalibrationError(file, line, "",
                           fmt::format("the rotation part is not a rotation (max |RᵀR − I| = {:.3g}, det = {:.6g}); "
                                       "expected an orthonormal matrix with det +1",
                                       orth, det));
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  // Re-orthonormalise away the text round-off so downstream code sees an exact rotation.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  out.linear() = svd.matrixU() * svd.matrixV().transpose();
  out.translation() = T.topRightCorner<3, 1>();
  return out;
}

void check_translation(const Eigen::Vector3d& t, const std::string& file, int line) {
  if (t.norm() > kMaxTranslationM)
    throw CalibrationError(
        file, line, "",
        fmt::format("translation ({}, {}, {}) is {:.1f} m from the base: this looks like millimetres; the file "
                    "declares '# units: m', convert the poses to metres",
                    t.x(), t.y(), t.z(), t.norm()));
}

}  // namespace

PoseFile parse_pose_file(const std::string& text, const std::string& file) {
  PoseFile out;
  bool have_units = false, have_rotation = false;
  int header_line = 0;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  std::vector<double> pending;  // matrix rows gathered over 4 lines
  int pending_line = 0;
  const auto require_header = [&](int line) {
    if (!have_units)
      throw CalibrationError(file, line, "",
                             "the pose file must declare its units before the first pose: add '# units: m'");
    if (!have_rotation)
      throw CalibrationError(file, line, "",
                             "the pose file must declare its rotation convention before the first pose: add "
                             "'# rotation: axis-angle' (x y z rx ry rz) or '# format: matrix4x4'");
  };
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty()) continue;
    if (line[0] == '#') {
      const std::string body = trim(line.substr(1));
      const auto colon = body.find(':');
      if (colon == std::string::npos) continue;  // a plain comment
      const std::string key = lower(trim(body.substr(0, colon)));
      const std::string value = lower(trim(body.substr(colon + 1)));
      if (key == "units" || key == "unit") {
        if (value == "mm" || value == "millimetre" || value == "millimeter" || value == "millimetres" ||
            value == "millimeters")
          throw CalibrationError(file, line_no, "",
                                 "the pose file declares millimetres; softpick reads poses in metres (UR's pose "
                                 "vector form): convert the translations to metres and declare '# units: m'");
        if (value != "m" && value != "metre" && value != "meter" && value != "metres" && value != "meters")
          throw CalibrationError(file, line_no, "",
                                 fmt::format("unknown units '{}': expected '# units: m'", value));
        have_units = true;
        header_line = line_no;
      } else if (key == "rotation" || key == "format") {
        if (value.find("quat") != std::string::npos)
          throw CalibrationError(file, line_no, "",
                                 fmt::format("quaternion poses ('{}') are not accepted: wxyz and xyzw orders are "
                                             "easily confused; convert them to axis-angle (x y z rx ry rz, radians) "
                                             "and declare '# rotation: axis-angle'",
                                             value));
        if (value.find("deg") != std::string::npos)
          throw CalibrationError(file, line_no, "",
                                 fmt::format("rotation in degrees ('{}') is not accepted: write the rotation vector "
                                             "in radians and declare '# rotation: axis-angle'",
                                             value));
        if (value == "axis-angle" || value == "axis_angle" || value == "rotation-vector" || value == "rotvec") {
          out.format = PoseFileFormat::axis_angle;
        } else if (value == "matrix4x4" || value == "matrix") {
          out.format = PoseFileFormat::matrix4x4;
        } else if (key == "rotation" && (value == "rpy" || value == "euler" || value.find("euler") != std::string::npos ||
                                         value.find("rpy") != std::string::npos)) {
          throw CalibrationError(file, line_no, "",
                                 fmt::format("rotation '{}' is not accepted: convert to axis-angle (UR's rotation "
                                             "vector, radians) and declare '# rotation: axis-angle'",
                                             value));
        } else {
          throw CalibrationError(file, line_no, "",
                                 fmt::format("unknown {} '{}': expected 'axis-angle' or 'matrix4x4'", key, value));
        }
        if (have_rotation && header_line > 0 && !out.T_base_flange.empty())
          throw CalibrationError(file, line_no, "", "the rotation convention changes after the first pose");
        have_rotation = true;
      } else if (key == "angles" || key == "angle_units" || key == "angle units") {
        if (value.find("deg") != std::string::npos)
          throw CalibrationError(file, line_no, "",
                                 "the pose file declares degrees; softpick reads rotation vectors in radians");
        if (value != "rad" && value != "radian" && value != "radians")
          throw CalibrationError(file, line_no, "", fmt::format("unknown angle units '{}': expected rad", value));
      }
      continue;
    }
    require_header(line_no);
    const std::vector<double> v = numbers(line, file, line_no);
    if (out.format == PoseFileFormat::axis_angle) {
      if (v.size() != 6)
        throw CalibrationError(file, line_no, "",
                               fmt::format("expected 6 numbers (x y z rx ry rz: metres, radians), found {}", v.size()));
      const Eigen::Vector3d t(v[0], v[1], v[2]), r(v[3], v[4], v[5]);
      check_translation(t, file, line_no);
      if (r.norm() > kPi + kRotationNormTolerance)
        throw CalibrationError(file, line_no, "",
                               fmt::format("rotation vector ({}, {}, {}) has norm {:.4f} > π: this looks like degrees; "
                                           "axis-angle rotations are in radians",
                                           r.x(), r.y(), r.z(), r.norm()));
      out.T_base_flange.push_back(isometry_from_ur_pose({v[0], v[1], v[2], v[3], v[4], v[5]}));
      out.lines.push_back(line_no);
    } else {
      if (v.size() == 16 && pending.empty()) {
        pending = v;
        pending_line = line_no;
      } else if (v.size() == 4) {
        if (pending.empty()) pending_line = line_no;
        pending.insert(pending.end(), v.begin(), v.end());
        if (pending.size() < 16) continue;
      } else {
        throw CalibrationError(file, line_no, "",
                               fmt::format("expected a 4×4 pose as 16 numbers on one line or 4 lines of 4 numbers, "
                                           "found {} numbers{}",
                                           v.size(), pending.empty() ? "" : " in the middle of a 4-line matrix"));
      }
      const Eigen::Isometry3d T = pose_from_matrix(pending, file, pending_line);
      check_translation(T.translation(), file, pending_line);
      out.T_base_flange.push_back(T);
      out.lines.push_back(pending_line);
      pending.clear();
    }
  }
  if (!pending.empty())
    throw CalibrationError(file, pending_line, "",
                           fmt::format("the 4×4 pose starting here is incomplete: {} of 16 numbers", pending.size()));
  if (out.T_base_flange.empty()) {
    require_header(line_no);
    throw CalibrationError(file, 0, "", "the pose file holds no pose");
  }
  return out;
}

PoseFile load_pose_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw CalibrationError(path.string(), 0, "", "is a folder, not a pose file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CalibrationError(path.string(), 0, "", "cannot open the pose file");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_pose_file(s.str(), path.string());
}

}  // namespace softpick
