#include "calib/opencv_storage.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cctype>

#include "calib/calibration_files_detail.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::calib_detail {
namespace {

bool starts_with_header(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return false;
  return text.compare(first, 5, "%YAML") == 0 || text.compare(first, 1, "<") == 0;
}

// OpenCV reports a parse error as "... in function '(LINE): REASON'"; pull both
// out so the user sees "file:LINE: REASON" instead of OpenCV's internals.
void throw_parse_error(const std::string& file, const cv::Exception& e, int line_offset) {
  const std::string what = e.what();
  for (std::size_t open = what.find('('); open != std::string::npos; open = what.find('(', open + 1)) {
    std::size_t p = open + 1;
    while (p < what.size() && std::isdigit(static_cast<unsigned char>(what[p]))) ++p;
    if (p == open + 1 || p - open > 10 || what.compare(p, 3, "): ") != 0) continue;
    const int line = std::max(0, std::stoi(what.substr(open + 1, p - open - 1)) - line_offset);
    const std::size_t start = p + 3, end = what.find_first_of("'\n", start);
    const std::string reason = what.substr(start, end == std::string::npos ? std::string::npos : end - start);
    throw CalibrationError(file, line, "", fmt::format("not valid OpenCV FileStorage YAML: {}", reason));
  }
  throw CalibrationError(file, 0, "", fmt::format("OpenCV cannot parse the file: {}", what));
}

bool is_number(const cv::FileNode& n) { return n.isInt() || n.isReal(); }
double number(const cv::FileNode& n) { return n.isInt() ? static_cast<double>(static_cast<int>(n)) : n.real(); }

}  // namespace

std::string describe(const cv::FileNode& n) {
  if (n.isInt()) return fmt::format("{}", static_cast<int>(n));
  if (n.isReal()) return number_text(n.real());
  if (n.isString()) return quoted_excerpt(n.string());
  if (n.isSeq()) return fmt::format("a sequence of {} items", n.size());
  if (n.isMap()) {
    const auto keys = n.keys();
    return keys.empty() ? "an empty map" : fmt::format("a map with keys {}", fmt::join(keys, ", "));
  }
  return "nothing";
}

OpenCvDocument::OpenCvDocument(const std::filesystem::path& path, const std::string& text)
    : file_(path.string()), text_(text) {
  // OpenCV parses text in memory only after a "%YAML" header (or as XML); a file
  // that has !!opencv-matrix tags but lost its header still deserves a reading.
  if (!starts_with_header(text_)) {
    text_ = "%YAML:1.0\n" + text_;
    line_offset_ = 1;
  }
  try {
    storage_.open(text_, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    throw_parse_error(file_, e, line_offset_);
  } catch (const std::exception& e) {
    // OpenCV's parser also fails with standard exceptions: 4.6 throws
    // std::length_error for an empty key ("   : x" inside a map).
    throw CalibrationError(file_, 0, "",
                           fmt::format("not valid OpenCV FileStorage YAML (OpenCV's parser failed: {}); look for an "
                                       "empty key (': value') or other malformed YAML",
                                       e.what()));
  }
  if (!storage_.isOpened()) throw CalibrationError(file_, 0, "", "OpenCV cannot open the file as FileStorage YAML");
  const cv::FileNode root = storage_.root();
  if (root.isNone() || (root.isMap() && root.size() == 0))
    throw CalibrationError(file_, 0, "", "the file holds no keys (an empty document)");
  if (!root.isMap())
    throw CalibrationError(file_, 0, "", fmt::format("expected a map of keys at top level, found {}", describe(root)));
  keys_ = root.keys();
}

std::string OpenCvDocument::find_key(std::initializer_list<const char*> spellings) const {
  for (const char* s : spellings)
    if (std::find(keys_.begin(), keys_.end(), s) != keys_.end()) return s;
  return {};
}

std::string OpenCvDocument::require_key(std::initializer_list<const char*> spellings, const std::string& what) const {
  std::string key = find_key(spellings);
  if (key.empty()) {
    std::vector<std::string> names(spellings.begin(), spellings.end());
    const std::string also =
        names.size() > 1 ? fmt::format(" (also accepted: {})", fmt::join(names.begin() + 1, names.end(), ", ")) : "";
    throw CalibrationError(file_, 0, names.front(), fmt::format("missing; expected {}{}", what, also));
  }
  return key;
}

int OpenCvDocument::line(const std::string& key) const {
  const int l = line_of_key(text_, {key});
  return l > line_offset_ ? l - line_offset_ : 0;
}

int OpenCvDocument::line(const std::string& key, const std::string& child) const {
  const int l = line_of_key(text_, {key, child});
  return l > line_offset_ ? l - line_offset_ : 0;
}

void OpenCvDocument::fail(const std::string& key, const std::string& message) const {
  throw CalibrationError(file_, line(key), key, message);
}

void OpenCvDocument::fail_at(int line, const std::string& key, const std::string& message) const {
  throw CalibrationError(file_, line, key, message);
}

int OpenCvDocument::read_int(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (n.isInt()) return static_cast<int>(n);
  // "640." is an integer too; OpenCV only writes it that way for reals.
  if (n.isReal()) {
    const double v = n.real();
    if (std::isfinite(v) && v == std::floor(v) && std::abs(v) <= std::numeric_limits<int>::max())
      return static_cast<int>(v);
  }
  fail(key, fmt::format("expected an integer, found {}", describe(n)));
}

double OpenCvDocument::read_real(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (!is_number(n)) fail(key, fmt::format("expected a number, found {}", describe(n)));
  const double v = number(n);
  if (!std::isfinite(v)) fail(key, fmt::format("expected a finite number, found {}", number_text(v)));
  return v;
}

std::string OpenCvDocument::read_string(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (!n.isString()) fail(key, fmt::format("expected a text, found {}", describe(n)));
  return n.string();
}

MatrixValues OpenCvDocument::read_matrix(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (!n.isMap())
    fail(key, fmt::format("expected a !!opencv-matrix (rows, cols, dt, data), found {}", describe(n)));
  const cv::FileNode rows = n["rows"], cols = n["cols"], dt = n["dt"], data = n["data"];
  const int rows_line = line(key, "rows"), cols_line = line(key, "cols"), data_line = line(key, "data");
  if (!rows.isInt() || static_cast<int>(rows) <= 0)
    fail_at(rows_line, key + ".rows", fmt::format("expected a positive number of rows, found {}", describe(rows)));
  if (!cols.isInt() || static_cast<int>(cols) <= 0)
    fail_at(cols_line, key + ".cols", fmt::format("expected a positive number of columns, found {}", describe(cols)));
  if (!dt.isNone()) {
    // dt is OpenCV's element type: "d", "f", "i"… for one channel, "2f", "3d"… for several.
    const std::string type = dt.isString() ? dt.string() : std::string();
    const bool one_channel = type.size() == 1 || (type.size() == 2 && type[0] == '1');
    if (!one_channel)
      fail_at(line(key, "dt"), key + ".dt",
              fmt::format("expected a one-channel element type (d, f, i…), found {}", describe(dt)));
  }
  MatrixValues m;
  m.rows = static_cast<int>(rows);
  m.cols = static_cast<int>(cols);
  const std::size_t count = static_cast<std::size_t>(m.rows) * static_cast<std::size_t>(m.cols);
  if (!data.isSeq())
    fail_at(data_line, key + ".data", fmt::format("expected a sequence of {} numbers, found {}", count, describe(data)));
  if (data.size() != count)
    fail_at(data_line, key + ".data",
            fmt::format("expected rows × cols = {} × {} = {} numbers, found {}", m.rows, m.cols, count, data.size()));
  m.data.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const cv::FileNode e = data[static_cast<int>(i)];
    const auto r = i / static_cast<std::size_t>(m.cols), c = i % static_cast<std::size_t>(m.cols);
    if (!is_number(e))
      fail_at(data_line, key + ".data",
              fmt::format("element {} (row {}, col {}) is {}; expected a number", i, r, c, describe(e)));
    const double v = number(e);
    if (!std::isfinite(v))
      fail_at(data_line, key + ".data",
              fmt::format("element {} (row {}, col {}) is {}; expected a finite number", i, r, c, number_text(v)));
    m.data.push_back(v);
  }
  return m;
}

std::vector<double> OpenCvDocument::read_real_list(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (n.isMap()) {
    MatrixValues m = read_matrix(key);
    if (m.rows != 1 && m.cols != 1)
      fail(key, fmt::format("expected a 1×N or N×1 matrix, found {}×{}", m.rows, m.cols));
    return std::move(m.data);
  }
  if (!n.isSeq()) fail(key, fmt::format("expected a sequence of numbers, found {}", describe(n)));
  std::vector<double> values;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const cv::FileNode e = n[static_cast<int>(i)];
    if (!is_number(e) || !std::isfinite(number(e)))
      fail(key, fmt::format("item {} is {}; expected a finite number", i, describe(e)));
    values.push_back(number(e));
  }
  return values;
}

std::vector<std::string> OpenCvDocument::read_string_list(const std::string& key) const {
  const cv::FileNode n = node(key);
  if (!n.isSeq()) fail(key, fmt::format("expected a sequence of texts, found {}", describe(n)));
  std::vector<std::string> values;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const cv::FileNode e = n[static_cast<int>(i)];
    if (!e.isString()) fail(key, fmt::format("item {} is {}; expected a text", i, describe(e)));
    values.push_back(e.string());
  }
  return values;
}

namespace {

[[noreturn]] void fail_read_back(const WrittenFile& f, const std::string& what) {
  throw Error(fmt::format("cannot write '{}': the file written does not read back ({}); the previous file is kept",
                          f.path.string(), what));
}

}  // namespace

void WrittenFile::same(const std::string& key, double written, double read) const {
  // OpenCV writes doubles with 17 significant digits, which read back exactly;
  // the margin only absorbs a libc that rounds the last digit differently.
  const double tolerance = 1e-12 * std::max(1.0, std::abs(written));
  if (!(std::abs(written - read) <= tolerance))
    fail_read_back(*this, fmt::format("key '{}' reads {}, {} was written", key, number_text(read), number_text(written)));
}

void WrittenFile::same(const std::string& key, const std::string& written, const std::string& read) const {
  if (written != read)
    fail_read_back(*this, fmt::format("key '{}' reads {}, {} was written", key, quoted_excerpt(read),
                                      quoted_excerpt(written)));
}

void WrittenFile::same_count(const std::string& key, std::size_t written, std::size_t read) const {
  if (written != read) fail_read_back(*this, fmt::format("key '{}' holds {} items, {} were written", key, read, written));
}

void WrittenFile::has_keys(std::initializer_list<const char*> keys) const {
  const OpenCvDocument doc(temp, text);
  for (const char* key : keys)
    if (doc.find_key({key}).empty()) fail_read_back(*this, fmt::format("key '{}' is missing", key));
}

void verify_written(const std::filesystem::path& temp, const std::filesystem::path& path,
                    const std::function<void(const WrittenFile&)>& check) {
  WrittenFile f{temp, path, {}};
  try {
    f.text = read_calibration_text(temp);
    check(f);
  } catch (const FileKeyError& e) {
    fail_read_back(f, e.what());
  } catch (const cv::Exception& e) {
    fail_read_back(f, fmt::format("OpenCV cannot read it: {}", e.what()));
  }
}

}  // namespace softpick::calib_detail
