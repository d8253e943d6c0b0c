#pragma once
// Lossless PNG writing tuned for frames that are written once and replayed many
// times (recorded sessions, dry-run's annotated frames). OpenCV's imwrite offers
// no way to turn PNG's row filters off, and with them a noisy camera frame costs
// 5–6 ms to decode and 10–25 ms to encode; written here through libpng, the
// encodings below are still ordinary PNG files that any reader (cv::imread
// included) opens.
//
//   stored   no filter, deflate "stored" blocks: the file is the raw pixels plus
//            a few hundred bytes (0.9 MB for 640×480 BGR); encode ≈ 1.3 ms,
//            decode ≈ 0.8 ms.
//   compact  the Sub filter with Huffman-only deflate: about half the size
//            (≈ 0.48 MB for a noisy 640×480 frame); encode ≈ 7 ms, decode ≈ 5 ms.
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>

namespace softpick {

enum class PngEncoding { Stored, Compact };

/// "stored" or "compact"; throws InputError naming `what` (the option) otherwise.
PngEncoding parse_png_encoding(std::string_view text, std::string_view what);
const char* to_string(PngEncoding encoding) noexcept;

/// Writes an 8-bit grey, BGR or BGRA image (continuous or not) as a PNG file.
/// The file appears under its name only when complete (written to a temporary
/// name in the same folder, then renamed), so a crash never leaves a truncated
/// frame behind; it is not fsynced (a frame is not worth a disk flush).
/// Throws InputError for an unsupported image, and Error naming the path and the
/// system's reason when the file cannot be written.
void write_png(const std::filesystem::path& path, const cv::Mat& image, PngEncoding encoding);

}  // namespace softpick
