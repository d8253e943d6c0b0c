#include "softpick/config/yaml_reader.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

[[noreturn]] void throw_error(YamlFileKind kind, const std::string& file, int line, const std::string& key,
                              const std::string& message) {
  if (kind == YamlFileKind::calibration) throw CalibrationError(file, line, key, message);
  throw ConfigError(file, line, key, message);
}

std::string describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsScalar()) return fmt::format("'{}'", n.Scalar());
  if (n.IsSequence()) return fmt::format("a list of {}", n.size());
  return "a map";
}

int line_of_node(const YAML::Node& n) {
  const auto mark = n.Mark();
  return mark.line >= 0 ? mark.line + 1 : 0;
}

bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  // YAML 1.2 spells the non-finite floats .nan/.inf; they parse, then fail the
  // finiteness check with a clear message instead of "not a number".
  for (const char* nan : {".nan", ".NaN", ".NAN"})
    if (s == nan) return out = std::numeric_limits<double>::quiet_NaN(), true;
  for (const char* inf : {".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF"})
    if (s == inf) return out = std::numeric_limits<double>::infinity(), true;
  for (const char* inf : {"-.inf", "-.Inf", "-.INF"})
    if (s == inf) return out = -std::numeric_limits<double>::infinity(), true;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0';
}

std::string range_text(double min, double max) {
  const bool lo = std::isfinite(min), hi = std::isfinite(max);
  if (lo && hi) return fmt::format(" in [{}, {}]", min, max);
  if (lo) return fmt::format(" ≥ {}", min);
  if (hi) return fmt::format(" ≤ {}", max);
  return "";
}

}  // namespace

YamlMap YamlMap::load_file(const std::filesystem::path& path, YamlFileKind kind) {
  const std::string file = path.string();
  // A folder opens as a stream on Linux and fails only when read, with the C++
  // library's text and no file name: say what it is instead.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw_error(kind, file, 0, "", "is a folder, not a YAML file");
  std::ifstream in(path);
  if (!in) throw_error(kind, file, 0, "", "cannot open file (does it exist and is it readable?)");
  YAML::Node root;
  try {
    root = YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw_error(kind, file, e.mark.line >= 0 ? e.mark.line + 1 : 0, "",
                fmt::format("YAML syntax error: {}", e.msg));
  }
  if (!root.IsDefined() || root.IsNull()) throw_error(kind, file, 0, "", "file is empty: expected a YAML map");
  if (!root.IsMap()) throw_error(kind, file, line_of_node(root), "", fmt::format("expected a YAML map at the top level, got {}", describe(root)));
  return YamlMap(root, file, "", kind);
}

YamlMap::YamlMap(YAML::Node node, std::string file, std::string prefix, YamlFileKind kind)
    : node_(std::move(node)),
      file_(std::move(file)),
      prefix_(std::move(prefix)),
      kind_(kind),
      read_(std::make_shared<std::set<std::string>>()) {}

std::vector<std::string> YamlMap::keys() const {
  std::vector<std::string> out;
  if (!node_.IsMap()) return out;
  for (const auto& kv : node_) out.push_back(kv.first.Scalar());
  return out;
}

std::string YamlMap::dotted(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }

int YamlMap::line_of(const std::string& key) const {
  if (node_.IsMap()) {
    for (const auto& kv : node_) {
      if (kv.first.Scalar() == key) return line_of_node(kv.first);
    }
  }
  return line_of_node(node_);
}

void YamlMap::fail(const std::string& key, const std::string& message) const {
  throw_error(kind_, file_, line_of(key), dotted(key), message);
}

bool YamlMap::has(const std::string& key) const {
  if (!node_.IsMap()) return false;
  const YAML::Node n = node_[key];
  return n.IsDefined() && !n.IsNull();
}

YAML::Node YamlMap::get(const std::string& key) const {
  read_->insert(key);
  if (!node_.IsMap()) fail(key, "missing required key");
  const YAML::Node n = node_[key];
  if (!n.IsDefined() || n.IsNull()) fail(key, "missing required key");
  return n;
}

double YamlMap::number(const std::string& key, double min, double max) const {
  const YAML::Node n = get(key);
  double v = 0;
  if (!n.IsScalar() || !parse_double(n.Scalar(), v))
    fail(key, fmt::format("expected a number{}, got {}", range_text(min, max), describe(n)));
  if (!std::isfinite(v)) fail(key, fmt::format("expected a finite number, got {}", describe(n)));
  if (v < min || v > max) fail(key, fmt::format("expected a number{}, got {}", range_text(min, max), v));
  return v;
}

double YamlMap::number_or(const std::string& key, double fallback, double min, double max) const {
  read_->insert(key);
  return has(key) ? number(key, min, max) : fallback;
}

int YamlMap::integer(const std::string& key, int min, int max) const {
  const YAML::Node n = get(key);
  double v = 0;
  if (!n.IsScalar() || !parse_double(n.Scalar(), v) || std::floor(v) != v ||
      std::fabs(v) > 2147483647.0)
    fail(key, fmt::format("expected an integer{}, got {}", range_text(min, max), describe(n)));
  if (v < min || v > max) fail(key, fmt::format("expected an integer{}, got {}", range_text(min, max), v));
  return static_cast<int>(v);
}

int YamlMap::integer_or(const std::string& key, int fallback, int min, int max) const {
  read_->insert(key);
  return has(key) ? integer(key, min, max) : fallback;
}

bool YamlMap::boolean(const std::string& key) const {
  const YAML::Node n = get(key);
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v))
    fail(key, fmt::format("expected true or false, got {}", describe(n)));
  return v;
}

bool YamlMap::boolean_or(const std::string& key, bool fallback) const {
  read_->insert(key);
  return has(key) ? boolean(key) : fallback;
}

std::string YamlMap::string(const std::string& key) const {
  const YAML::Node n = get(key);
  if (!n.IsScalar()) fail(key, fmt::format("expected a string, got {}", describe(n)));
  return n.Scalar();
}

std::string YamlMap::string_or(const std::string& key, const std::string& fallback) const {
  read_->insert(key);
  return has(key) ? string(key) : fallback;
}

std::string YamlMap::choice(const std::string& key, const std::vector<std::string>& allowed) const {
  const std::string v = string(key);
  for (const auto& a : allowed)
    if (a == v) return v;
  fail(key, fmt::format("expected one of {}, got '{}'", fmt::join(allowed, ", "), v));
}

std::string YamlMap::choice_or(const std::string& key, const std::string& fallback,
                               const std::vector<std::string>& allowed) const {
  read_->insert(key);
  return has(key) ? choice(key, allowed) : fallback;
}

std::filesystem::path YamlMap::path(const std::string& key) const {
  std::filesystem::path p = string(key);
  if (p.empty()) fail(key, "expected a path, got an empty string");
  if (p.is_relative()) p = std::filesystem::path(file_).parent_path() / p;
  return p.lexically_normal();
}

std::vector<double> YamlMap::numbers(const std::string& key, std::size_t count) const {
  const YAML::Node n = get(key);
  if (!n.IsSequence() || n.size() != count)
    fail(key, fmt::format("expected a list of {} numbers, got {}", count, describe(n)));
  std::vector<double> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    double v = 0;
    if (!n[i].IsScalar() || !parse_double(n[i].Scalar(), v) || !std::isfinite(v))
      fail(key, fmt::format("element {} of the list: expected a finite number, got {}", i, describe(n[i])));
    out[i] = v;
  }
  return out;
}

std::vector<std::vector<double>> YamlMap::number_rows(const std::string& key, std::size_t columns) const {
  const YAML::Node n = get(key);
  if (!n.IsSequence() || n.size() == 0)
    fail(key, fmt::format("expected a non-empty list of rows of {} numbers, got {}", columns, describe(n)));
  std::vector<std::vector<double>> rows;
  for (std::size_t r = 0; r < n.size(); ++r) {
    const YAML::Node row = n[r];
    if (!row.IsSequence() || row.size() != columns)
      fail(key, fmt::format("row {}: expected a list of {} numbers, got {}", r, columns, describe(row)));
    std::vector<double> out(columns);
    for (std::size_t i = 0; i < columns; ++i) {
      double v = 0;
      if (!row[i].IsScalar() || !parse_double(row[i].Scalar(), v) || !std::isfinite(v))
        fail(key, fmt::format("row {}, element {}: expected a finite number, got {}", r, i, describe(row[i])));
      out[i] = v;
    }
    rows.push_back(std::move(out));
  }
  return rows;
}

YamlMap YamlMap::map(const std::string& key) const {
  const YAML::Node n = get(key);
  if (!n.IsMap()) fail(key, fmt::format("expected a map, got {}", describe(n)));
  return YamlMap(n, file_, dotted(key), kind_);
}

YamlMap YamlMap::map_or_empty(const std::string& key) const {
  read_->insert(key);
  if (!has(key)) return YamlMap(YAML::Node(YAML::NodeType::Map), file_, dotted(key), kind_);
  return map(key);
}

void YamlMap::finish() const {
  if (!node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string k = kv.first.Scalar();
    if (!read_->count(k)) {
      throw_error(kind_, file_, line_of_node(kv.first), dotted(k),
                  "unknown key (misspelt, or not valid in this section)");
    }
  }
}

}  // namespace softpick
