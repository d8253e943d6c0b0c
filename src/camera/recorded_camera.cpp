#include "softpick/camera/recorded_camera.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "softpick/core/errors.hpp"
#include "softpick/core/natural_order.hpp"

namespace softpick {
namespace fs = std::filesystem;

namespace {

constexpr const char* kHeader = "index,robot_time_s,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad,encoder_count,camera,image";

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff" ||
         ext == ".ppm" || ext == ".pgm" || ext == ".webp";
}

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return fields;
    start = comma + 1;
  }
}

// Whole-field parses: "12x", " 1" or "" are errors, not 12, 1 or 0.
template <typename T>
std::optional<T> parse_whole(const std::string& s) {
  T value{};
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, value);
  if (s.empty() || ec != std::errc() || ptr != end) return std::nullopt;
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(value)) return std::nullopt;
  return value;
}

std::vector<FrameRecord> parse_frames_csv(const fs::path& csv_path) {
  std::ifstream in(csv_path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot be read", csv_path.string()));
  const std::string where = csv_path.string();
  std::vector<FrameRecord> records;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    auto fail = [&](const std::string& msg) {
      return InputError(fmt::format("{}:{}: {} (line: '{}')", where, line_no, msg, line));
    };
    if (line_no == 1) {
      if (line != kHeader) throw fail(fmt::format("header '{}' expected", kHeader));
      continue;
    }
    const auto f = split_commas(line);
    if (f.size() != 11) throw fail(fmt::format("11 comma-separated fields expected, found {}", f.size()));
    FrameRecord r;
    const auto index = parse_whole<std::uint64_t>(f[0]);
    if (!index) throw fail(fmt::format("index '{}' is not a non-negative integer", f[0]));
    r.index = *index;
    const auto t = parse_whole<double>(f[1]);
    if (!t) throw fail(fmt::format("robot_time_s '{}' is not a finite number", f[1]));
    r.robot_time_s = *t;
    const bool pose_empty = std::all_of(f.begin() + 2, f.begin() + 8, [](const std::string& s) { return s.empty(); });
    if (!pose_empty) {
      UrPose p{};
      static const char* names[] = {"x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad"};
      for (int i = 0; i < 6; ++i) {
        const auto v = parse_whole<double>(f[2 + i]);
        if (!v) throw fail(fmt::format("{} '{}' is not a finite number (pose fields are all numbers or all empty)",
                                       names[i], f[2 + i]));
        p[i] = *v;
      }
      r.flange_pose = p;
    }
    if (!f[8].empty()) {
      const auto e = parse_whole<std::int64_t>(f[8]);
      if (!e) throw fail(fmt::format("encoder_count '{}' is not an integer", f[8]));
      r.encoder_count = *e;
    }
    r.camera_name = f[9];
    const fs::path image(f[10]);
    if (f[10].empty() || image.is_absolute() || image.filename() != image || f[10] == "." || f[10] == "..")
      throw fail(fmt::format("image '{}' must be a file name inside the session folder", f[10]));
    r.image_file = f[10];
    records.push_back(std::move(r));
  }
  if (line_no == 0) throw InputError(fmt::format("{}: empty file (header line expected)", where));
  return records;
}

}  // namespace

struct RecordedCamera::Impl {
  fs::path source;
  std::string kind;
  int width_px = 0;
  int height_px = 0;
  std::vector<FrameRecord> records;  // session: from the csv; images: one per file
  cv::VideoCapture video;
  std::size_t video_frames = 0;
  std::size_t cursor = 0;  // next record (session, images) or video frame number
  std::vector<BadFrame> bad;
  std::optional<std::pair<Frame, FrameRecord>> pending;  // the next good frame, read ahead
  FrameRecord last;
  std::uint64_t images_index = 0;

  // True when the image has the expected size; the first good one sets it.
  bool size_ok(const cv::Mat& image, const std::string& name) {
    if (width_px == 0 && height_px == 0) {
      width_px = image.cols;
      height_px = image.rows;
      return true;
    }
    if (image.cols == width_px && image.rows == height_px) return true;
    bad.push_back({name, fmt::format("{}x{} expected, got {}x{}", width_px, height_px, image.cols, image.rows)});
    return false;
  }

  std::optional<cv::Mat> read_image(const fs::path& path, const std::string& name) {
    std::error_code ec;
    const auto bytes = fs::file_size(path, ec);
    if (ec) {
      bad.push_back({name, fmt::format("missing or unreadable ({})", ec.message())});
      return std::nullopt;
    }
    if (bytes == 0) {
      bad.push_back({name, "empty file"});
      return std::nullopt;
    }
    cv::Mat image;
    try {
      image = cv::imread(path.string(), cv::IMREAD_COLOR);
    } catch (const cv::Exception& e) {
      spdlog::debug("recorded camera: decoding '{}': {}", path.string(), e.what());
    }
    if (image.empty()) {
      bad.push_back({name, "cannot be decoded"});
      return std::nullopt;
    }
    if (!size_ok(image, name)) return std::nullopt;
    return image;
  }

  // Reads ahead to the next good frame (or the end).
  void load_next() {
    pending.reset();
    if (kind == "video") {
      for (;;) {
        cv::Mat image;
        if (!video.read(image) || image.empty()) return;
        const std::size_t number = cursor++;
        const std::string name = fmt::format("video frame {}", number);
        if (!size_ok(image, name)) continue;
        FrameRecord r;
        r.index = number;
        r.robot_time_s = video.get(cv::CAP_PROP_POS_MSEC) / 1000.0;
        r.camera_name = source.filename().string();
        pending.emplace(Frame{image, r.robot_time_s, r.index, r.camera_name}, r);
        return;
      }
    }
    while (cursor < records.size()) {
      const FrameRecord& r = records[cursor++];
      const auto image = read_image(source / r.image_file, r.image_file);
      if (!image) continue;
      pending.emplace(Frame{*image, r.robot_time_s, r.index, r.camera_name}, r);
      return;
    }
  }
};

RecordedCamera::RecordedCamera(const fs::path& source, int expected_width_px, int expected_height_px)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.source = source;
  if (expected_width_px < 0 || expected_height_px < 0 || (expected_width_px == 0) != (expected_height_px == 0))
    throw InputError(fmt::format("recorded camera: expected size {}x{} must be both positive or both 0 (any)",
                                 expected_width_px, expected_height_px));
  m.width_px = expected_width_px;
  m.height_px = expected_height_px;
  std::error_code ec;
  if (!fs::exists(source, ec)) throw InputError(fmt::format("recorded camera: '{}' does not exist", source.string()));

  if (fs::is_directory(source, ec)) {
    if (fs::exists(source / "frames.csv", ec)) {
      m.kind = "session";
      m.records = parse_frames_csv(source / "frames.csv");
      if (m.records.empty())
        throw InputError(fmt::format("recorded camera: session '{}' has no frames in frames.csv", source.string()));
    } else {
      m.kind = "images";
      std::vector<std::string> names;
      for (const auto& e : fs::directory_iterator(source, ec))
        if (e.is_regular_file() && is_image_file(e.path())) names.push_back(e.path().filename().string());
      if (ec) throw InputError(fmt::format("recorded camera: cannot list '{}': {}", source.string(), ec.message()));
      if (names.empty())
        throw InputError(fmt::format("recorded camera: '{}' holds no images (.png, .jpg, …) and no frames.csv",
                                     source.string()));
      std::sort(names.begin(), names.end(), [](const std::string& a, const std::string& b) { return natural_less(a, b); });
      for (std::size_t i = 0; i < names.size(); ++i) {
        FrameRecord r;
        r.index = i;
        r.robot_time_s = static_cast<double>(i) / 10.0;
        r.camera_name = source.filename().string();
        r.image_file = names[i];
        m.records.push_back(std::move(r));
      }
    }
  } else {
    m.kind = "video";
    bool opened = false;
    try {
      opened = m.video.open(source.string(), cv::CAP_ANY);
    } catch (const cv::Exception& e) {
      spdlog::debug("recorded camera: opening '{}': {}", source.string(), e.what());
    }
    if (!opened || !m.video.isOpened())
      throw InputError(fmt::format("recorded camera: '{}' cannot be opened as a video", source.string()));
    const double n = m.video.get(cv::CAP_PROP_FRAME_COUNT);
    m.video_frames = n > 0 ? static_cast<std::size_t>(n) : 0;
  }
  m.load_next();
  if (!m.pending)
    throw InputError(fmt::format("recorded camera: '{}' has no readable frame{}", source.string(),
                                 m.bad.empty() ? std::string()
                                               : fmt::format(" ({} bad, first: {}: {})", m.bad.size(),
                                                             m.bad.front().name, m.bad.front().reason)));
}

RecordedCamera::~RecordedCamera() = default;

std::optional<Frame> RecordedCamera::grab(double /*timeout_s*/) {
  Impl& m = *impl_;
  if (!m.pending) return std::nullopt;
  auto [frame, record] = std::move(*m.pending);
  m.last = record;
  m.load_next();
  return frame;
}

std::string RecordedCamera::describe() const {
  const Impl& m = *impl_;
  return fmt::format("recorded {} '{}' ({}x{} px, {} frames)", m.kind, m.source.string(), m.width_px, m.height_px,
                     frame_count());
}

int RecordedCamera::width_px() const { return impl_->width_px; }
int RecordedCamera::height_px() const { return impl_->height_px; }
const std::string& RecordedCamera::kind() const noexcept { return impl_->kind; }
const FrameRecord& RecordedCamera::last_record() const { return impl_->last; }
const std::vector<BadFrame>& RecordedCamera::bad_frames() const noexcept { return impl_->bad; }

std::size_t RecordedCamera::frame_count() const noexcept {
  return impl_->kind == "video" ? impl_->video_frames : impl_->records.size();
}

fs::path RecordedCamera::session_config() const {
  if (impl_->kind != "session") return {};
  std::error_code ec;
  const fs::path p = impl_->source / "config.yaml";
  return fs::exists(p, ec) ? p : fs::path();
}

}  // namespace softpick
