#include "softpick/config/colour_model_file.hpp"

#include <fmt/format.h>

#include <cmath>

#include "softpick/config/yaml_reader.hpp"
#include "softpick/core/atomic_file.hpp"
#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

constexpr const char* kKind = "softpick_colour_model";
constexpr int kVersion = 1;
/// Smoothed counts below this are left out of the file (they decide nothing).
constexpr float kWrittenCount = 1e-3f;

/// A histogram given as rows [r bin, g bin, count] under `key` of `m`.
cv::Mat read_histogram(const YamlMap& m, const std::string& key, int bins) {
  cv::Mat counts(bins, bins, CV_32F, cv::Scalar(0));
  cv::Mat seen(bins, bins, CV_8U, cv::Scalar(0));
  const auto rows = m.number_rows(key, 3);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& row = rows[k];
    for (int c = 0; c < 2; ++c) {
      if (row[c] != std::floor(row[c]) || row[c] < 0 || row[c] >= bins)
        m.fail(key, fmt::format("row {}: expected [r bin, g bin, count] with integer bins in [0, {}], got {} {}", k,
                                bins - 1, c == 0 ? "r bin" : "g bin", row[c]));
    }
    if (row[2] < 0) m.fail(key, fmt::format("row {}: expected a count >= 0, got {}", k, row[2]));
    const int i = static_cast<int>(row[0]), j = static_cast<int>(row[1]);
    if (seen.at<uchar>(i, j)) m.fail(key, fmt::format("row {}: bin ({}, {}) is listed twice", k, i, j));
    seen.at<uchar>(i, j) = 1;
    counts.at<float>(i, j) = static_cast<float>(row[2]);
  }
  return counts;
}

std::string histogram_rows(const cv::Mat& counts) {
  std::string out = "[";
  bool any = false;
  for (int i = 0; i < counts.rows; ++i)
    for (int j = 0; j < counts.cols; ++j) {
      const float c = counts.at<float>(i, j);
      if (c < kWrittenCount) continue;
      out += fmt::format("{}[{}, {}, {:.5g}]", any ? ", " : "", i, j, c);
      any = true;
    }
  if (!any) out += "[0, 0, 0]";  // the reader wants at least one row: an empty histogram
  return out + "]";
}

}  // namespace

ColourModel load_colour_model(const std::filesystem::path& path) {
  const YamlMap root = YamlMap::load_file(path, YamlFileKind::calibration);
  const std::string kind = root.string("kind");
  if (kind != kKind)
    root.fail("kind", fmt::format("expected '{}' (a file softpick detect --learn writes), got '{}'", kKind, kind));
  const int version = root.integer("version");
  if (version != kVersion) root.fail("version", fmt::format("expected {}, got {}", kVersion, version));
  const int bins = root.integer("bins", 4, 256);
  const int min_intensity = root.integer("min_intensity", 0, 765);
  cv::Mat background = read_histogram(root, "background", bins);
  const YamlMap classes_map = root.map("classes");
  std::vector<ColourModel::ClassHistogram> classes;
  for (const std::string& name : classes_map.keys()) classes.push_back({name, read_histogram(classes_map, name, bins)});
  if (classes.empty()) root.fail("classes", "expected at least one fruit class, got none");
  classes_map.finish();
  root.finish();
  try {
    return ColourModel(bins, min_intensity, std::move(classes), std::move(background));
  } catch (const InputError& e) {  // what the reader above cannot see (it names the class)
    root.fail("classes", e.what());
  }
}

void save_colour_model(const std::filesystem::path& path, const ColourModel& model,
                       const std::vector<std::string>& learned_from) {
  std::string text = fmt::format(
      "# softpick colour model: normalized-chromaticity (r, g) = (R, G)/(R+G+B) histograms of the\n"
      "# fruit classes and of the background, written by `softpick detect --learn`. A pixel is fruit\n"
      "# when the classes' counts in its bin outweigh the background's. Rows: [r bin, g bin, count].\n");
  if (!learned_from.empty()) text += fmt::format("# Learned from: {}\n", fmt::join(learned_from, ", "));
  text += fmt::format("kind: {}\nversion: {}\nbins: {}\nmin_intensity: {}\n", kKind, kVersion, model.bins(),
                      model.min_intensity());
  text += fmt::format("background: {}\nclasses:\n", histogram_rows(model.background_counts()));
  for (const auto& c : model.classes()) text += fmt::format("  \"{}\": {}\n", c.name, histogram_rows(c.counts));
  write_file_atomically(path, text);
}

}  // namespace softpick
