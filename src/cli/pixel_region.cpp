#include "cli/pixel_region.hpp"

#include <fmt/format.h>

#include <sstream>
#include <stdexcept>
#include <vector>

#include "softpick/core/errors.hpp"

namespace softpick::cli {

cv::Rect parse_pixel_region(const std::string& text, const std::string& option) {
  std::vector<int> v;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stoi(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError(fmt::format("{} '{}': expected x,y,width,height in pixels", option, text));
    }
  }
  if (v.size() != 4 || v[0] < 0 || v[1] < 0 || v[2] <= 0 || v[3] <= 0)
    throw InputError(fmt::format("{} '{}': expected x,y,width,height with x, y >= 0 and a positive size", option, text));
  return {v[0], v[1], v[2], v[3]};
}

}  // namespace softpick::cli
