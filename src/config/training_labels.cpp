#include "softpick/config/training_labels.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

#include "softpick/config/yaml_reader.hpp"

namespace softpick {
namespace {

bool valid_class_name(const std::string& name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '_' || c == '-';
  });
}

}  // namespace

std::vector<LabelledImage> load_training_labels(const std::filesystem::path& labels_file) {
  const YamlMap root = YamlMap::load_file(labels_file, YamlFileKind::config);
  const YamlMap images = root.map("images");
  std::vector<LabelledImage> out;
  for (const std::string& image : images.keys()) {
    const YamlMap fruit_by_class = images.map(image);
    LabelledImage li;
    li.image = labels_file.parent_path() / image;
    for (const std::string& fruit_class : fruit_by_class.keys()) {
      if (!valid_class_name(fruit_class))
        fruit_by_class.fail(fruit_class, "expected a class name of letters, digits, '_' and '-'");
      const auto rows = fruit_by_class.number_rows(fruit_class, 3);
      for (std::size_t k = 0; k < rows.size(); ++k) {
        if (!(rows[k][2] > 0))
          fruit_by_class.fail(fruit_class, fmt::format("row {}: expected [u_px, v_px, radius_px] with radius_px > 0, "
                                                       "got radius_px {}", k, rows[k][2]));
        li.fruits.push_back({fruit_class, cv::Point2d(rows[k][0], rows[k][1]), rows[k][2]});
      }
    }
    fruit_by_class.finish();
    out.push_back(std::move(li));
  }
  if (out.empty()) root.fail("images", "expected at least one image, got none");
  images.finish();
  root.finish();
  return out;
}

}  // namespace softpick
