#pragma once
// Reading OpenCV FileStorage text with errors that name the file, key, line and
// the value found (src/calib only). cv::FileStorage does the parsing; every value
// is checked by hand here because cv::FileNode's conversions turn a wrong type
// into 0 or an empty matrix without a word.
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace softpick::calib_detail {

struct MatrixValues {
  int rows = 0;
  int cols = 0;
  std::vector<double> data;  ///< row-major, all finite
};

class OpenCvDocument {
 public:
  /// Parses `text` read from `path`. Throws CalibrationError for a syntax error
  /// (with the line OpenCV reports) or a document that is not a map of keys.
  OpenCvDocument(const std::filesystem::path& path, const std::string& text);

  const std::string& file() const noexcept { return file_; }

  /// The first of `spellings` present at top level, or "" when none is.
  std::string find_key(std::initializer_list<const char*> spellings) const;
  /// Like find_key, but throws CalibrationError "missing key …, expected `what`".
  std::string require_key(std::initializer_list<const char*> spellings, const std::string& what) const;

  /// Best-effort 1-based line of a top-level key (and a child inside it); 0 if unknown.
  int line(const std::string& key) const;
  int line(const std::string& key, const std::string& child) const;

  [[noreturn]] void fail(const std::string& key, const std::string& message) const;
  [[noreturn]] void fail_at(int line, const std::string& key, const std::string& message) const;

  int read_int(const std::string& key) const;
  double read_real(const std::string& key) const;  ///< finite
  std::string read_string(const std::string& key) const;
  /// A !!opencv-matrix (rows, cols, optional dt of one channel, data).
  MatrixValues read_matrix(const std::string& key) const;
  /// A sequence of numbers, or a 1×N / N×1 matrix (what OpenCV writes for a vector).
  std::vector<double> read_real_list(const std::string& key) const;
  std::vector<std::string> read_string_list(const std::string& key) const;

 private:
  cv::FileNode node(const std::string& key) const { return storage_[key]; }

  std::string file_;
  std::string text_;  // as parsed (maybe with a header added)
  int line_offset_ = 0;  // lines added in front of the file's own text
  cv::FileStorage storage_;
  std::vector<std::string> keys_;
};

/// "610", "'abc'", "a sequence of 3 items", "a map with keys rows, cols", "nothing".
std::string describe(const cv::FileNode& n);

/// A calibration file just written to a temporary, read back before it may replace
/// the previous calibration (see verify_written).
struct WrittenFile {
  std::filesystem::path temp;  ///< what was written
  std::filesystem::path path;  ///< what it is meant to replace
  std::string text;            ///< temp's content
  /// Throw Error naming `path` and `key` when the value read back is not the one written.
  void same(const std::string& key, double written, double read) const;
  void same(const std::string& key, const std::string& written, const std::string& read) const;
  void same_count(const std::string& key, std::size_t written, std::size_t read) const;
  /// Throw Error naming `path` and the first of `keys` missing: the readers take
  /// some keys as optional, so a file cut after them would otherwise read back as
  /// a calibration without them.
  void has_keys(std::initializer_list<const char*> keys) const;
};

/// cv::FileStorage::release() reports nothing: a full disk leaves a truncated
/// file without a word. So a calibration is read back from its temporary and
/// `check` parses and compares it; a file that does not parse, misses a key or
/// holds another value throws Error naming `path` (and what did not read back),
/// and replace_file_atomically then keeps the previous calibration.
void verify_written(const std::filesystem::path& temp, const std::filesystem::path& path,
                    const std::function<void(const WrittenFile&)>& check);

}  // namespace softpick::calib_detail
