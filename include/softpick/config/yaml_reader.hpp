#pragma once
// Strict reading of YAML maps into typed values. Every read names the file, the
// line and the dotted key in its error; keys that nobody read are reported as
// unknown by finish(), so a typo never silently falls back to a default.
#include <yaml-cpp/yaml.h>

#include <array>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace softpick {

/// The kind of file being read decides which exception is thrown.
enum class YamlFileKind { config, calibration };

class YamlMap {
 public:
  /// Loads `path` and returns its top-level map. Throws ConfigError/CalibrationError
  /// for a missing file, a syntax error (with its line) or a top level that is not a map.
  static YamlMap load_file(const std::filesystem::path& path, YamlFileKind kind = YamlFileKind::config);

  YamlMap(YAML::Node node, std::string file, std::string prefix, YamlFileKind kind);

  bool has(const std::string& key) const;
  /// The keys of this map in file order, for maps whose keys are data (file
  /// names, class names). Reading them marks none as read.
  std::vector<std::string> keys() const;

  double number(const std::string& key, double min = -std::numeric_limits<double>::infinity(),
                double max = std::numeric_limits<double>::infinity()) const;
  double number_or(const std::string& key, double fallback, double min = -std::numeric_limits<double>::infinity(),
                   double max = std::numeric_limits<double>::infinity()) const;
  int integer(const std::string& key, int min = std::numeric_limits<int>::min(),
              int max = std::numeric_limits<int>::max()) const;
  int integer_or(const std::string& key, int fallback, int min = std::numeric_limits<int>::min(),
                 int max = std::numeric_limits<int>::max()) const;
  bool boolean(const std::string& key) const;
  bool boolean_or(const std::string& key, bool fallback) const;
  std::string string(const std::string& key) const;
  std::string string_or(const std::string& key, const std::string& fallback) const;
  /// A string that must be one of `allowed`.
  std::string choice(const std::string& key, const std::vector<std::string>& allowed) const;
  std::string choice_or(const std::string& key, const std::string& fallback,
                        const std::vector<std::string>& allowed) const;
  /// A path; relative paths resolve against the folder of the file being read.
  std::filesystem::path path(const std::string& key) const;
  std::vector<double> numbers(const std::string& key, std::size_t count) const;
  /// A table: a non-empty list of rows, each a list of `columns` finite numbers.
  std::vector<std::vector<double>> number_rows(const std::string& key, std::size_t columns) const;
  template <std::size_t N>
  std::array<double, N> fixed_numbers(const std::string& key) const {
    const auto v = numbers(key, N);
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) out[i] = v[i];
    return out;
  }

  template <std::size_t N>
  std::array<double, N> fixed_numbers_or(const std::string& key, const std::array<double, N>& fallback) const {
    return has(key) ? fixed_numbers<N>(key) : (mark_read(key), fallback);
  }
  /// Records `key` as known without reading it (optional keys that are absent).
  void mark_read(const std::string& key) const { read_->insert(key); }

  YamlMap map(const std::string& key) const;
  /// An absent key gives an empty map (every *_or read returns its fallback).
  YamlMap map_or_empty(const std::string& key) const;

  /// Throws for the first key of this map that was never read.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& message) const;
  const std::string& file() const noexcept { return file_; }
  std::string dotted(const std::string& key) const;
  int line_of(const std::string& key) const;

 private:
  YAML::Node get(const std::string& key) const;  // throws when missing
  YAML::Node node_;
  std::string file_;
  std::string prefix_;
  YamlFileKind kind_;
  std::shared_ptr<std::set<std::string>> read_;
};

}  // namespace softpick
