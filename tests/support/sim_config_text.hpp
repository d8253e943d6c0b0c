#pragma once
// The shipped config/sim.yaml as text, and edits of it, for the config tests
// that feed softpick a config with one thing wrong.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include "support/temp_dir.hpp"

namespace softpick::testing {

inline std::string sim_yaml() {
  std::ifstream in(source_dir() / "config" / "sim.yaml");
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// The shipped sim config with the first `from` replaced by `to`.
inline std::string sim_with(const std::string& from, const std::string& to) {
  std::string s = sim_yaml();
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << "fixture text not in config/sim.yaml: " << from;
  if (pos != std::string::npos) s.replace(pos, from.size(), to);
  return s;
}

/// The 1-based number of the first line of `text` holding `needle`, 0 when none does.
inline int line_containing(const std::string& text, const std::string& needle) {
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n)
    if (line.find(needle) != std::string::npos) return n;
  return 0;
}

}  // namespace softpick::testing
