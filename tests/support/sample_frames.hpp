#pragma once
// A folder of copies of tests/data/sample_belt.png, for the tests that replay an
// image folder (dry-run): good frames to put bad ones between.
#include <filesystem>
#include <initializer_list>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

namespace softpick::testing {

inline cv::Mat sample_belt_frame() {
  cv::Mat img = cv::imread((source_dir() / "tests/data/sample_belt.png").string(), cv::IMREAD_COLOR);
  EXPECT_FALSE(img.empty()) << "tests/data/sample_belt.png is missing";
  return img;
}

/// tmp/frames/NAME.png for each name, all the sample belt image. Returns the folder.
inline std::filesystem::path sample_frames(const TempDir& tmp, std::initializer_list<const char*> names) {
  const auto dir = tmp / "frames";
  std::filesystem::create_directories(dir);
  const cv::Mat good = sample_belt_frame();
  for (const char* n : names) EXPECT_TRUE(cv::imwrite((dir / (std::string(n) + ".png")).string(), good)) << n;
  return dir;
}

}  // namespace softpick::testing
