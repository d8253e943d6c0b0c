// write_png: both encodings are lossless, standard PNG files (read back by
// OpenCV's decoder), appear only when complete, and fail with the path named.
#include "softpick/camera/png_writer.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

/// A smooth gradient with sensor-like noise: compressible, but not trivially.
cv::Mat noisy_frame(int channels, std::uint64_t seed) {
  cv::Mat m(48, 64, CV_8UC(channels));
  cv::RNG rng(seed);
  for (int v = 0; v < m.rows; ++v)
    for (int u = 0; u < m.cols; ++u)
      for (int c = 0; c < channels; ++c)
        m.ptr<std::uint8_t>(v)[u * channels + c] =
            cv::saturate_cast<std::uint8_t>(60 + 2 * u + v + 40 * c + rng.gaussian(3.0));
  return m;
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

class PngWriterTest : public ::testing::TestWithParam<PngEncoding> {};

TEST_P(PngWriterTest, RoundTripsGreyBgrAndBgraBitForBit) {
  testing::TempDir dir;
  for (int channels : {1, 3, 4}) {
    const cv::Mat image = noisy_frame(channels, 7 + channels);
    const fs::path file = dir.path() / ("frame_" + std::to_string(channels) + ".png");
    write_png(file, image, GetParam());
    const cv::Mat back = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
    EXPECT_TRUE(same_pixels(back, image)) << channels << " channels, " << to_string(GetParam());
  }
}

TEST_P(PngWriterTest, WritesNonContinuousRoisAsTheirOwnPixels) {
  testing::TempDir dir;
  const cv::Mat big = noisy_frame(3, 3);
  const cv::Mat roi = big(cv::Rect(5, 7, 31, 17));
  ASSERT_FALSE(roi.isContinuous());
  write_png(dir.path() / "roi.png", roi, GetParam());
  EXPECT_TRUE(same_pixels(cv::imread((dir.path() / "roi.png").string(), cv::IMREAD_COLOR), roi));
}

TEST_P(PngWriterTest, LeavesNoTemporaryFileAndReplacesAnOldFrame) {
  testing::TempDir dir;
  const fs::path file = dir.path() / "frame.png";
  write_png(file, noisy_frame(3, 1), GetParam());
  const cv::Mat second = noisy_frame(3, 2);
  write_png(file, second, GetParam());
  EXPECT_TRUE(same_pixels(cv::imread(file.string(), cv::IMREAD_COLOR), second));
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1) << "a temporary file was left in " << dir.path();
}

INSTANTIATE_TEST_SUITE_P(Encodings, PngWriterTest, ::testing::Values(PngEncoding::Stored, PngEncoding::Compact),
                         [](const auto& info) { return std::string(to_string(info.param)); });

TEST(PngWriter, StoredIsTheRawPixelsAndCompactIsSmaller) {
  testing::TempDir dir;
  const cv::Mat image = noisy_frame(3, 5);
  write_png(dir.path() / "stored.png", image, PngEncoding::Stored);
  write_png(dir.path() / "compact.png", image, PngEncoding::Compact);
  const auto raw = image.total() * image.elemSize();
  const auto stored = fs::file_size(dir.path() / "stored.png");
  const auto compact = fs::file_size(dir.path() / "compact.png");
  // Stored: pixels + one filter byte per row + chunk and block headers.
  EXPECT_GE(stored, raw + static_cast<std::size_t>(image.rows));
  EXPECT_LE(stored, raw + static_cast<std::size_t>(image.rows) + 1024);
  EXPECT_LT(compact, stored * 3 / 4) << "compact " << compact << " B, stored " << stored << " B";
}

TEST(PngWriter, RefusesImagesItCannotWriteLosslessly) {
  testing::TempDir dir;
  const fs::path file = dir.path() / "deep.png";
  try {
    write_png(file, cv::Mat(4, 4, CV_16UC3, cv::Scalar::all(1000)), PngEncoding::Stored);
    FAIL() << "a 16-bit image was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("deep.png"));
    EXPECT_THAT(e.what(), HasSubstr("8-bit"));
    EXPECT_THAT(e.what(), HasSubstr("CV_16UC3"));
  }
  EXPECT_THROW(write_png(file, cv::Mat(), PngEncoding::Stored), InputError);
  EXPECT_THROW(write_png(file, cv::Mat(4, 4, CV_8UC2), PngEncoding::Stored), InputError);
  EXPECT_FALSE(fs::exists(file));
}

TEST(PngWriter, NamesThePathAndTheReasonWhenTheFolderIsMissing) {
  testing::TempDir dir;
  const fs::path file = dir.path() / "no-such-folder" / "frame.png";
  try {
    write_png(file, noisy_frame(3, 1), PngEncoding::Compact);
    FAIL() << "writing into a missing folder succeeded";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
    EXPECT_THAT(e.what(), HasSubstr("No such file or directory"));
  }
}

TEST(PngWriter, ParsesEncodingNamesAndNamesTheOptionOnABadOne) {
  EXPECT_EQ(parse_png_encoding("stored", "--x"), PngEncoding::Stored);
  EXPECT_EQ(parse_png_encoding("compact", "--x"), PngEncoding::Compact);
  try {
    parse_png_encoding("zip", "--record-png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--record-png"));
    EXPECT_THAT(e.what(), HasSubstr("'zip'"));
    EXPECT_THAT(e.what(), HasSubstr("'stored' or 'compact'"));
  }
}

}  // namespace
}  // namespace softpick
