// SessionRecorder → RecordedCamera round trips: what is recorded must replay
// bit for bit (pixels, robot times, poses), and damaged recordings must replay
// their good frames and name the bad ones.
#include "softpick/camera/session_recorder.hpp"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "camera/video_file.hpp"
#include "softpick/camera/recorded_camera.hpp"
#include "softpick/core/errors.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

cv::Mat random_image(int w, int h, std::uint64_t seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

struct Recorded {
  Frame frame;
  std::optional<UrPose> pose;
  std::optional<std::int64_t> encoder;
};

// Times and poses with all 17 digits in use (thirds, irrational-looking values).
std::vector<Recorded> make_frames(int n, int w, int h) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Recorded> out;
  for (int i = 0; i < n; ++i) {
    Recorded r;
    r.frame.bgr = random_image(w, h, 1000 + i);
    r.frame.robot_time_s = 12345.0 + i / 3.0 + u(rng) * 1e-7;
    r.frame.index = static_cast<std::uint64_t>(i * 2);  // camera indices with gaps, as after drops
    r.frame.camera_name = "eye";
    if (i % 4 != 3) r.pose = UrPose{u(rng), u(rng), 0.3 + u(rng) * 0.1, u(rng) * 3, u(rng), u(rng) * 1e-9};
    if (i % 2 == 0) r.encoder = -1000000000000LL + i * 7919;
    out.push_back(std::move(r));
  }
  return out;
}

TEST(SessionRecorder, RoundTripIsBitIdentical) {
  testing::TempDir dir;
  const auto config = dir.write("cell.yaml", "arm:\n  link: sim\n");
  const auto intrinsics = dir.write("intrinsics.yaml", "%YAML:1.0\nfx: 600\n");
  const auto session = dir / "session";
  const auto frames = make_frames(20, 64, 48);
  {
    SessionRecorderOptions o;
    o.config_file = config;
    o.copy_files = {intrinsics};
    SessionRecorder rec(session, o);
    for (const auto& r : frames) ASSERT_TRUE(rec.submit(r.frame, r.pose, r.encoder));
    rec.flush();
    EXPECT_EQ(rec.frames_written(), 20u);
    EXPECT_EQ(rec.frames_dropped(), 0u);
    EXPECT_EQ(rec.error(), "");
  }
  RecordedCamera cam(session);
  EXPECT_EQ(cam.kind(), "session");
  EXPECT_EQ(cam.frame_count(), 20u);
  EXPECT_EQ(cam.width_px(), 64);
  EXPECT_EQ(cam.height_px(), 48);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto f = cam.grab(0);
    ASSERT_TRUE(f) << i;
    EXPECT_TRUE(same_pixels(f->bgr, frames[i].frame.bgr)) << i;
    EXPECT_EQ(f->robot_time_s, frames[i].frame.robot_time_s) << i;  // bit-identical, not near
    EXPECT_EQ(f->index, frames[i].frame.index);
    EXPECT_EQ(f->camera_name, "eye");
    const FrameRecord& r = cam.last_record();
    EXPECT_EQ(r.flange_pose, frames[i].pose) << i;
    EXPECT_EQ(r.encoder_count, frames[i].encoder) << i;
    EXPECT_EQ(r.image_file, fmt::format("frame_{:06d}.png", i));
  }
  EXPECT_FALSE(cam.grab(0));
  EXPECT_TRUE(cam.bad_frames().empty());
  ASSERT_EQ(cam.session_config(), session / "config.yaml");
  std::ifstream in(cam.session_config());
  const std::string copied((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(copied, "arm:\n  link: sim\n");
  EXPECT_TRUE(fs::exists(session / "intrinsics.yaml"));
}

TEST(SessionRecorder, DropsAreCountedWhenTheDiskCannotKeepUp) {
  testing::TempDir dir;
  const auto session = dir / "session";
  const cv::Mat big = random_image(1280, 960, 5);  // random pixels: slow to compress
  constexpr std::size_t kSubmitted = 30;
  std::size_t refused = 0;
  std::size_t written = 0;
  {
    SessionRecorderOptions o;
    o.queue_frames = 1;
    SessionRecorder rec(session, o);
    for (std::size_t i = 0; i < kSubmitted; ++i) {
      Frame f{big, 1.0 + static_cast<double>(i), i, "eye"};
      if (!rec.submit(f, std::nullopt)) ++refused;
    }
    rec.flush();
    written = rec.frames_written();
    // Whether any is dropped depends on the machine; the books must balance.
    EXPECT_EQ(rec.frames_written() + rec.frames_dropped(), kSubmitted);
    EXPECT_EQ(rec.frames_dropped(), refused);
    EXPECT_EQ(rec.error(), "");
  }
  RecordedCamera cam(session);
  EXPECT_EQ(cam.frame_count(), written);
}

TEST(SessionRecorder, DestructorWritesWhatIsQueued) {
  testing::TempDir dir;
  const auto session = dir / "session";
  const auto frames = make_frames(8, 32, 24);
  {
    SessionRecorder rec(session);
    for (const auto& r : frames) ASSERT_TRUE(rec.submit(r.frame, r.pose, r.encoder));
  }  // no flush()
  RecordedCamera cam(session);
  EXPECT_EQ(cam.frame_count(), 8u);
  int n = 0;
  while (cam.grab(0)) ++n;
  EXPECT_EQ(n, 8);
}

TEST(SessionRecorder, RefusesNonEmptyFolderAndBadFrames) {
  testing::TempDir dir;
  dir.write("busy/something.txt", "x");
  EXPECT_THROW(SessionRecorder(dir / "busy"), InputError);
  SessionRecorder rec(dir / "fresh");
  EXPECT_THROW(rec.submit(Frame{}, std::nullopt), InputError);
  Frame f{random_image(8, 8, 1), std::nan(""), 0, "eye"};
  EXPECT_THROW(rec.submit(f, std::nullopt), InputError);
}

TEST(SessionRecorder, MissingCopyFileIsAnInputErrorNamingIt) {
  testing::TempDir dir;
  SessionRecorderOptions o;
  o.copy_files = {dir / "no-such-hand-eye.yaml"};
  try {
    SessionRecorder rec(dir / "s", o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("no-such-hand-eye.yaml"));
  }
}

void truncate_file(const fs::path& p, std::uintmax_t size) { fs::resize_file(p, size); }

TEST(RecordedCamera, ImageFolderSkipsAndReportsBadFrames) {
  testing::TempDir dir;
  const auto folder = dir / "images";
  fs::create_directories(folder);
  std::vector<cv::Mat> images;
  for (int i = 0; i < 6; ++i) {
    images.push_back(random_image(40, 30, 70 + i));
    ASSERT_TRUE(cv::imwrite((folder / fmt::format("img_{:02d}.png", i)).string(), images.back()));
  }
  truncate_file(folder / "img_01.png", fs::file_size(folder / "img_01.png") / 2);  // corrupt
  truncate_file(folder / "img_03.png", 0);                                          // zero-byte
  ASSERT_TRUE(cv::imwrite((folder / "img_04.png").string(), random_image(20, 15, 9)));  // wrong size
  dir.write("images/notes.txt", "not an image, ignored");

  RecordedCamera cam(folder);
  EXPECT_EQ(cam.kind(), "images");
  EXPECT_EQ(cam.frame_count(), 6u);
  std::vector<int> got;
  while (const auto f = cam.grab(0)) {
    got.push_back(static_cast<int>(f->index));
    EXPECT_TRUE(same_pixels(f->bgr, images[f->index])) << f->index;
    EXPECT_EQ(f->robot_time_s, static_cast<double>(f->index) / 10.0);
    EXPECT_FALSE(cam.last_record().flange_pose);
  }
  EXPECT_EQ(got, (std::vector<int>{0, 2, 5}));
  ASSERT_EQ(cam.bad_frames().size(), 3u);
  EXPECT_EQ(cam.bad_frames()[0].name, "img_01.png");
  EXPECT_EQ(cam.bad_frames()[0].reason, "cannot be decoded");
  EXPECT_EQ(cam.bad_frames()[1].name, "img_03.png");
  EXPECT_EQ(cam.bad_frames()[1].reason, "empty file");
  EXPECT_EQ(cam.bad_frames()[2].name, "img_04.png");
  EXPECT_EQ(cam.bad_frames()[2].reason, "40x30 expected, got 20x15");
}

TEST(RecordedCamera, ExpectedSizeRejectsEveryOtherSize) {
  testing::TempDir dir;
  const auto folder = dir / "images";
  fs::create_directories(folder);
  ASSERT_TRUE(cv::imwrite((folder / "a.png").string(), random_image(40, 30, 1)));
  ASSERT_TRUE(cv::imwrite((folder / "b.png").string(), random_image(64, 48, 2)));
  RecordedCamera cam(folder, 64, 48);
  const auto f = cam.grab(0);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->index, 1u);
  ASSERT_EQ(cam.bad_frames().size(), 1u);
  EXPECT_EQ(cam.bad_frames()[0].reason, "64x48 expected, got 40x30");
}

TEST(RecordedCamera, SessionWithDamagedFramesReplaysTheRest) {
  testing::TempDir dir;
  const auto session = dir / "session";
  const auto frames = make_frames(5, 32, 24);
  {
    SessionRecorder rec(session);
    for (const auto& r : frames) ASSERT_TRUE(rec.submit(r.frame, r.pose, r.encoder));
  }
  fs::remove(session / "frame_000002.png");
  RecordedCamera cam(session);
  std::vector<double> times;
  while (const auto f = cam.grab(0)) times.push_back(f->robot_time_s);
  EXPECT_EQ(times, (std::vector<double>{frames[0].frame.robot_time_s, frames[1].frame.robot_time_s,
                                        frames[3].frame.robot_time_s, frames[4].frame.robot_time_s}));
  ASSERT_EQ(cam.bad_frames().size(), 1u);
  EXPECT_EQ(cam.bad_frames()[0].name, "frame_000002.png");
}

constexpr const char* kHeader = "index,robot_time_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad,encoder_count,camera,image\n";

void expect_csv_error(const std::string& csv, const std::string& where) {
  testing::TempDir dir;
  dir.write("s/frames.csv", csv);
  ASSERT_TRUE(cv::imwrite((dir / "s/frame_000000.png").string(), random_image(8, 8, 3)));
  try {
    RecordedCamera cam(dir / "s");
    FAIL() << "expected InputError for:\n" << csv;
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(where)) << csv;
  }
}

TEST(RecordedCamera, MalformedFramesCsvNamesTheLine) {
  const std::string good = "0,1.5,0.1,0.2,0.3,0,0,0,42,eye,frame_000000.png\n";
  expect_csv_error(std::string(kHeader) + good + "1,abc,0.1,0.2,0.3,0,0,0,,eye,frame_000000.png\n",
                   "frames.csv:3: robot_time_s 'abc'");
  expect_csv_error(std::string(kHeader) + "0,1.5,0.1,0.2,0.3,0,0,0,eye,frame_000000.png\n",
                   "frames.csv:2: 11 comma-separated fields expected, found 10");
  expect_csv_error(std::string(kHeader) + good + good + "2,1.5,0.1,,0.3,0,0,0,,eye,frame_000000.png\n",
                   "frames.csv:4: y_m ''");
  expect_csv_error(std::string(kHeader) + "-1,1.5,,,,,,,,eye,frame_000000.png\n", "frames.csv:2: index '-1'");
  expect_csv_error(std::string(kHeader) + "0,1.5,,,,,,,7.5,eye,frame_000000.png\n", "frames.csv:2: encoder_count");
  expect_csv_error(std::string(kHeader) + "0,inf,,,,,,,,eye,frame_000000.png\n", "frames.csv:2: robot_time_s");
  expect_csv_error(std::string(kHeader) + "0,1.5,,,,,,,,eye,../frame_000000.png\n", "frames.csv:2: image");
  expect_csv_error(std::string(kHeader) + good + "\n", "frames.csv:3:");
  expect_csv_error("index,time\n" + good, "frames.csv:1: header");
  expect_csv_error(kHeader, "no frames");
}

TEST(RecordedCamera, MissingOrEmptySourceIsAnInputError) {
  testing::TempDir dir;
  EXPECT_THROW(RecordedCamera(dir / "nothing-here"), InputError);
  fs::create_directories(dir / "empty");
  EXPECT_THROW(RecordedCamera(dir / "empty"), InputError);
  dir.write("junk.avi", "not a video");
  EXPECT_THROW(RecordedCamera(dir / "junk.avi"), InputError);
}

TEST(RecordedCamera, VideoFileFramesWithTheirPositionAsTime) {
  testing::TempDir dir;
  const auto video = dir / "clip.avi";
  const std::string why = testing::write_test_video(video, 12, 25.0);
  ASSERT_TRUE(why.empty()) << "cannot make a test video: " << why;
  RecordedCamera cam(video);
  EXPECT_EQ(cam.kind(), "video");
  EXPECT_EQ(cam.frame_count(), 12u);
  EXPECT_EQ(cam.width_px(), testing::kVideoWidthPx);
  int n = 0;
  while (const auto f = cam.grab(0)) {
    EXPECT_EQ(f->index, static_cast<std::uint64_t>(n));
    EXPECT_EQ(testing::video_frame_number(f->bgr), n);
    EXPECT_NEAR(f->robot_time_s, n / 25.0, 1e-6);
    ++n;
  }
  EXPECT_EQ(n, 12);
  EXPECT_TRUE(cam.session_config().empty());
}

}  // namespace
}  // namespace softpick
