#include "softpick/camera/png_writer.hpp"

#include <fmt/format.h>
#include <png.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "softpick/core/errors.hpp"

namespace softpick {

namespace fs = std::filesystem;

PngEncoding parse_png_encoding(std::string_view text, std::string_view what) {
  if (text == "stored") return PngEncoding::Stored;
  if (text == "compact") return PngEncoding::Compact;
  throw InputError(fmt::format("{}: expected 'stored' or 'compact', got '{}'", what, text));
}

const char* to_string(PngEncoding encoding) noexcept {
  return encoding == PngEncoding::Stored ? "stored" : "compact";
}

namespace {

// libpng reports errors by longjmp: this function keeps only plain values across
// the setjmp (no C++ object with a destructor lives in its frame), and returns
// libpng's message, or "" on success.
struct PngErrorText {
  char text[256] = {};
};

void on_png_error(png_structp png, png_const_charp message) {
  auto* err = static_cast<PngErrorText*>(png_get_error_ptr(png));
  std::snprintf(err->text, sizeof err->text, "%s", message);
  png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

int png_color_type(int channels) {
  switch (channels) {
    case 1: return PNG_COLOR_TYPE_GRAY;
    case 3: return PNG_COLOR_TYPE_RGB;
    default: return PNG_COLOR_TYPE_RGB_ALPHA;
  }
}

bool encode_to_file(std::FILE* file, const cv::Mat& image, PngEncoding encoding, PngErrorText& err) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_png_error, on_png_warning);
  if (png == nullptr) {
    std::snprintf(err.text, sizeof err.text, "libpng: out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    if (err.text[0] == '\0') std::snprintf(err.text, sizeof err.text, "libpng: out of memory");
    return false;
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.cols), static_cast<png_uint_32>(image.rows), 8,
               png_color_type(image.channels()), PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (encoding == PngEncoding::Stored) {
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
    png_set_compression_level(png, Z_NO_COMPRESSION);
  } else {
    // Sub + Huffman-only: of the fast settings, the smallest on sensor noise and
    // the quickest to decode (measured on rendered frames; see the header).
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
    png_set_compression_level(png, Z_BEST_SPEED);
    png_set_compression_strategy(png, Z_HUFFMAN_ONLY);
  }
  png_write_info(png, info);
  if (image.channels() > 1) png_set_bgr(png);  // OpenCV's channel order
  for (int r = 0; r < image.rows; ++r) png_write_row(png, image.ptr<png_byte>(r));
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

void write_png(const fs::path& path, const cv::Mat& image, PngEncoding encoding) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3 && image.channels() != 4))
    throw InputError(fmt::format("write_png '{}': expected a non-empty 8-bit grey, BGR or BGRA image, got {}×{} "
                                 "type {}",
                                 path.string(), image.cols, image.rows, cv::typeToString(image.type())));
  // The temporary name is per process, so two writers of one folder do not collide.
  const fs::path temp = path.parent_path() / fmt::format(".{}.{}.tmp", path.filename().string(), ::getpid());
  std::FILE* file = std::fopen(temp.c_str(), "wb");
  if (file == nullptr) throw Error(fmt::format("cannot write '{}': {}", path.string(), std::strerror(errno)));
  PngErrorText err;
  const bool encoded = encode_to_file(file, image, encoding, err);
  const bool flushed = std::fflush(file) == 0 && !std::ferror(file);
  const int write_errno = errno;
  const bool closed = std::fclose(file) == 0;
  if (!encoded || !flushed || !closed) {
    std::error_code ec;
    fs::remove(temp, ec);
    throw Error(fmt::format("cannot write '{}': {}", path.string(),
                            encoded ? std::strerror(write_errno) : err.text));
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const int rename_errno = errno;
    std::error_code ec;
    fs::remove(temp, ec);
    throw Error(fmt::format("cannot rename '{}' to '{}': {}", temp.string(), path.string(),
                            std::strerror(rename_errno)));
  }
}

}  // namespace softpick
