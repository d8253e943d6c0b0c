// The stereo camera role: recorded pairs (two folders in natural order, or one
// pair of files) and two cameras paired by capture time.
#include "softpick/camera/stereo_camera.hpp"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <deque>
#include <opencv2/imgcodecs.hpp>

#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using ::testing::HasSubstr;

// An image that says which frame it is: every pixel = (index, side, 7).
cv::Mat labelled(int index, int side) { return cv::Mat(24, 32, CV_8UC3, cv::Scalar(index, side, 7)); }

TEST(StereoCamera, TwoFoldersArePairedInNaturalOrder) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "left");
  std::filesystem::create_directories(dir / "right");
  for (int i = 0; i < 12; ++i) {
    ASSERT_TRUE(cv::imwrite((dir / "left" / fmt::format("l{}.png", i)).string(), labelled(i, 1)));
    ASSERT_TRUE(cv::imwrite((dir / "right" / fmt::format("r{}.png", i)).string(), labelled(i, 2)));
  }
  auto cam = open_recorded_stereo((dir / "left").string(), (dir / "right").string());
  for (int i = 0; i < 12; ++i) {
    const auto f = cam->grab(1.0);
    ASSERT_TRUE(f) << i;
    EXPECT_EQ(f->left_bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(static_cast<uchar>(i), 1, 7)) << "left " << i;
    EXPECT_EQ(f->right_bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(static_cast<uchar>(i), 2, 7)) << "right " << i;
    EXPECT_EQ(f->index, static_cast<std::uint64_t>(i));
  }
  EXPECT_FALSE(cam->grab(0.1));
}

TEST(StereoCamera, OnePairOfFilesIsReturnedOnce) {
  testing::TempDir dir;
  ASSERT_TRUE(cv::imwrite((dir / "a.png").string(), labelled(3, 1)));
  ASSERT_TRUE(cv::imwrite((dir / "b.png").string(), labelled(3, 2)));
  auto cam = open_recorded_stereo((dir / "a.png").string(), (dir / "b.png").string());
  const auto f = cam->grab(1.0);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->right_bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 7));
  EXPECT_FALSE(cam->grab(1.0));
}

TEST(StereoCamera, BadSourcesNameThePath) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "left");
  std::filesystem::create_directories(dir / "right");
  ASSERT_TRUE(cv::imwrite((dir / "left" / "1.png").string(), labelled(1, 1)));
  ASSERT_TRUE(cv::imwrite((dir / "left" / "2.png").string(), labelled(2, 1)));
  ASSERT_TRUE(cv::imwrite((dir / "right" / "1.png").string(), labelled(1, 2)));
  try {
    open_recorded_stereo((dir / "left").string(), (dir / "right").string());
    FAIL() << "mismatched counts accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("holds 2 images"));
  }
  try {
    open_recorded_stereo((dir / "nope").string(), (dir / "right").string());
    FAIL() << "missing folder accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("nope"));
  }
  dir.write("not_an_image.png", "garbage");
  EXPECT_THROW(open_recorded_stereo((dir / "not_an_image.png").string(), (dir / "left" / "1.png").string()),
               InputError);
}

// A camera that plays a list of (time, value) frames.
class ScriptedCamera final : public Camera {
 public:
  explicit ScriptedCamera(std::deque<std::pair<double, int>> frames) : frames_(std::move(frames)) {}
  std::optional<Frame> grab(double) override {
    if (frames_.empty()) return std::nullopt;
    Frame f;
    f.robot_time_s = frames_.front().first;
    f.bgr = labelled(frames_.front().second, 0);
    frames_.pop_front();
    return f;
  }
  std::string describe() const override { return "scripted"; }
  int width_px() const override { return 32; }
  int height_px() const override { return 24; }

 private:
  std::deque<std::pair<double, int>> frames_;
};

TEST(StereoCamera, PairsCapturedTooFarApartAreDroppedAndTheLaterTimeReported) {
  PairedCameras pair(std::make_unique<ScriptedCamera>(std::deque<std::pair<double, int>>{{1.00, 1}, {1.10, 2}}),
                     std::make_unique<ScriptedCamera>(std::deque<std::pair<double, int>>{{1.05, 1}, {1.105, 2}}),
                     0.02);
  const auto f = pair.grab(1.0);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->left_bgr.at<cv::Vec3b>(0, 0)[0], 2) << "the first pair is 50 ms apart and must be dropped";
  EXPECT_DOUBLE_EQ(f->robot_time_s, 1.105);
  EXPECT_FALSE(pair.grab(0.1));
}

}  // namespace
}  // namespace softpick
