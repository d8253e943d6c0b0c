#pragma once
// Reading test outputs back: a file's lines, or its whole content.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace softpick::testing {

/// The file's lines without their line breaks (none when it cannot be read).
inline std::vector<std::string> read_lines(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

/// The file's bytes ("" when it cannot be read).
inline std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace softpick::testing
