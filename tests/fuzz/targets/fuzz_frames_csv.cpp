// A recording's frames.csv (camera/recorded_camera.cpp): the parser is private to
// the file, so the bytes go through its public entry point, RecordedCamera on a
// session folder (frames.csv + one tiny valid PNG, "a.png", so that rows naming it
// reach the image reading and replay). Every frame is then replayed with grab().
// Expected outcome for bad input: InputError naming the file and line.
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_support.hpp"
#include "softpick/camera/recorded_camera.hpp"

namespace fz = softpick::fuzz;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool ready = [] {
    const cv::Mat image(4, 6, CV_8UC3, cv::Scalar(10, 200, 30));
    return cv::imwrite((fz::scratch_dir() / "a.png").string(), image);
  }();
  FUZZ_CHECK(ready);
  fz::write_file("frames.csv", data, size);
  fz::guard([&] {
    softpick::RecordedCamera camera(fz::scratch_dir());
    (void)camera.describe();
    int frames = 0;
    while (auto f = camera.grab(0.0)) {
      FUZZ_CHECK(!f->bgr.empty());
      if (++frames > 64) break;
    }
  });
  return 0;
}
