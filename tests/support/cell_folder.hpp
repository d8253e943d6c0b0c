#pragma once
// A cell folder in a temporary directory, laid out as the source tree: the
// shipped config/sim.yaml copied to config/, its scenes and the firmware linked,
// and a calib/ folder of its own (links to the shipped calibration files), so a
// command may write calibration (the colour model, the latency) beside them
// without touching the source tree.
#include <filesystem>
#include <fstream>
#include <string>

#include "support/temp_dir.hpp"

namespace softpick::testing {

/// Builds the folder under `tmp` and returns its config/sim.yaml; `edit` may change
/// the config's text first.
template <typename Edit>
std::filesystem::path make_cell_folder(const TempDir& tmp, Edit&& edit) {
  namespace fs = std::filesystem;
  const fs::path src = source_dir();
  fs::create_directories(tmp / "config");
  fs::create_directories(tmp / "calib");
  fs::create_directory_symlink(src / "firmware", tmp / "firmware");
  fs::create_directory_symlink(src / "config" / "scenes", tmp / "config" / "scenes");
  for (const auto& e : fs::directory_iterator(src / "calib"))
    if (e.is_regular_file()) fs::create_symlink(e.path(), tmp / "calib" / e.path().filename());
  std::ifstream in(src / "config" / "sim.yaml");
  std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  edit(yaml);
  return tmp.write("config/sim.yaml", yaml);
}

inline std::filesystem::path make_cell_folder(const TempDir& tmp) {
  return make_cell_folder(tmp, [](std::string&) {});
}

}  // namespace softpick::testing
