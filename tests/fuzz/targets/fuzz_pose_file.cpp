// Robot pose files (calib/pose_file.cpp): arbitrary text to parse_pose_file,
// the function load_pose_file reads a file into. Checks: only softpick::Error
// escapes; a file that parses has at least one pose, all finite, and one line number per pose.
#include <cmath>
#include <string>

#include "fuzz_support.hpp"
#include "softpick/calib/pose_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  softpick::fuzz::guard([&] {
    const softpick::PoseFile f = softpick::parse_pose_file(text, "poses.txt");
    FUZZ_CHECK(!f.T_base_flange.empty());
    FUZZ_CHECK(f.lines.size() == f.T_base_flange.size());
    for (const auto& T : f.T_base_flange) FUZZ_CHECK(T.matrix().allFinite());
  });
  return 0;
}
