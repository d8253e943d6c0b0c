#include "softpick/monitor/masked_disparity.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "softpick/core/errors.hpp"

namespace softpick::monitor {

void validate(const DisparityOptions& o) {
  if (o.num_disparities_px <= 0 || o.num_disparities_px % 16 != 0)
    throw InputError(
        fmt::format("disparity: num_disparities_px must be a positive multiple of 16, got {}", o.num_disparities_px));
  if (o.min_disparity_px < 0)
    throw InputError(fmt::format("disparity: min_disparity_px must be ≥ 0 (the right camera is right of the left "
                                 "one), got {}",
                                 o.min_disparity_px));
  if (o.block_size_px < 5 || o.block_size_px > 255 || o.block_size_px % 2 == 0)
    throw InputError(fmt::format("disparity: block_size_px must be odd, 5 to 255, got {}", o.block_size_px));
  if (o.uniqueness_ratio < 0 || o.uniqueness_ratio > 100)
    throw InputError(fmt::format("disparity: uniqueness_ratio must be 0 to 100 [%], got {}", o.uniqueness_ratio));
  if (!std::isfinite(o.lr_tolerance_px))
    throw InputError(fmt::format("disparity: lr_tolerance_px must be finite (< 0: no check), got {}", o.lr_tolerance_px));
  if (o.edge_margin_px > 64)
    throw InputError(fmt::format("disparity: edge_margin_px must be at most 64 (< 0: half the block), got {}",
                                 o.edge_margin_px));
  if (o.speckle_range_px < 0)
    throw InputError(fmt::format("disparity: speckle_range_px must be ≥ 0, got {}", o.speckle_range_px));
  if (o.search_px < 0 || o.search_px % 16 != 0)
    throw InputError(fmt::format("disparity: search_px must be 0 (the whole range) or a positive multiple of 16, got {}",
                                 o.search_px));
  if (o.texture_threshold < 0)
    throw InputError(fmt::format("disparity: texture_threshold must be ≥ 0, got {}", o.texture_threshold));
}

namespace {

constexpr float kUnknown = std::numeric_limits<float>::infinity();

void check_inputs(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask, const cv::Mat& right_mask) {
  auto image = [](const cv::Mat& m, const char* name) {
    if (m.empty() || (m.type() != CV_8UC3 && m.type() != CV_8UC1))
      throw InputError(fmt::format("disparity: the {} image must be 8-bit BGR or grey, got {}×{} of type {}", name,
                                   m.cols, m.rows, cv::typeToString(m.type())));
  };
  image(left, "left");
  image(right, "right");
  if (left.size() != right.size() || left.type() != right.type())
    throw InputError(fmt::format("disparity: the left image is {}×{} {} but the right one {}×{} {}", left.cols,
                                 left.rows, cv::typeToString(left.type()), right.cols, right.rows,
                                 cv::typeToString(right.type())));
  auto mask = [&](const cv::Mat& m, const char* name) {
    if (m.type() != CV_8UC1 || m.size() != left.size())
      throw InputError(fmt::format("disparity: the {} mask must be 8-bit, {}×{} like the images, got {}×{} of type {}",
                                   name, left.cols, left.rows, m.cols, m.rows, cv::typeToString(m.type())));
  };
  mask(left_mask, "left");
  mask(right_mask, "right");
}

}  // namespace

struct MaskedMatcher::Impl {
  DisparityOptions options;
  cv::Ptr<cv::StereoMatcher> matcher, narrow;  // the whole range; search_px of it
  cv::Mat grey_part, crop_left, crop_right, eroded, kernel;  // grey crops (borders repeated outside the image)
  cv::Mat flip_left, flip_right;          // the right-to-left pass's inputs
  cv::Mat disp_left, disp_right;          // CV_16S, 4 fractional bits, per crop
  cv::Mat speckle_buffer;
  int speckle_px = 0;

  explicit Impl(const DisparityOptions& o) : options(o) {
    validate(o);
    matcher = make(o.num_disparities_px);
    speckle_px = o.speckle_size_px < 0 ? o.block_size_px * o.block_size_px : o.speckle_size_px;
    if (o.search_px > 0 && o.search_px < o.num_disparities_px) narrow = make(o.search_px);
  }

  /// The crops are shifted by the range's start (see compute), so every matcher
  /// searches 0 … n − 1.
  cv::Ptr<cv::StereoMatcher> make(int n) const {
    const DisparityOptions& o = options;
    if (o.matcher == Matcher::block_matching) {
      auto bm = cv::StereoBM::create(n, o.block_size_px);
      bm->setMinDisparity(0);
      bm->setUniquenessRatio(o.uniqueness_ratio);
      bm->setTextureThreshold(o.texture_threshold);
      // The speckle filter runs on the left pass only (compute): the right-to-left
      // pass needs none.
      bm->setSpeckleWindowSize(0);
      bm->setDisp12MaxDiff(-1);
      return bm;
    }
    const int b2 = o.block_size_px * o.block_size_px;
    // SGBM checks left–right consistency itself (disp12MaxDiff, whole pixels).
    const int lr = o.lr_tolerance_px < 0 ? -1 : std::max(1, static_cast<int>(std::ceil(o.lr_tolerance_px)));
    return cv::StereoSGBM::create(0, n, o.block_size_px, 8 * b2, 32 * b2, lr, 31, o.uniqueness_ratio, 0, 0,
                                  cv::StereoSGBM::MODE_SGBM);
  }

  /// The grey pixels of `image` over `rect`, which may reach outside the image:
  /// those columns and rows repeat the border (the matcher needs its whole search
  /// range beside every object pixel, and the object may sit near an image edge,
  /// as it does in the right image when the disparity is a third of the width).
  void grey_crop(const cv::Mat& image, const cv::Rect& rect, cv::Mat& dst) {
    const cv::Rect inside = rect & cv::Rect(0, 0, image.cols, image.rows);
    if (inside.area() == 0) {
      dst.create(rect.size(), CV_8UC1);
      dst.setTo(0);
      return;
    }
    // `grey_part` and `dst` stay owned buffers: a view of a grey input there would
    // be written into by the next BGR frame's conversion.
    cv::Mat grey = image(inside);
    if (image.type() == CV_8UC3) {
      cv::cvtColor(grey, grey_part, cv::COLOR_BGR2GRAY);
      grey = grey_part;
    }
    if (inside == rect) {
      grey.copyTo(dst);
      return;
    }
    cv::copyMakeBorder(grey, dst, inside.y - rect.y, rect.br().y - inside.br().y, inside.x - rect.x,
                       rect.br().x - inside.br().x, cv::BORDER_REPLICATE);
  }

  void compute(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask, const cv::Mat& right_mask,
               cv::Mat& out) {
    check_inputs(left, right, left_mask, right_mask);
    // Reuse the caller's buffer unless someone else still holds it (a previous
    // frame kept by the caller must not change under them).
    if (out.size() != left.size() || out.type() != CV_32F || (out.u != nullptr && out.u->refcount > 1) ||
        !out.isContinuous())
      out = cv::Mat(left.size(), CV_32F);
    out.setTo(kUnknown);

    const cv::Rect L = cv::boundingRect(left_mask), R = cv::boundingRect(right_mask);
    if (L.area() == 0 || R.area() == 0) return;
    const int W = left.cols, H = left.rows;
    const int hb = options.block_size_px / 2;

    // The object pixels that may get a disparity: the left mask less its outline's
    // margin. Only their box is matched.
    const int margin = options.edge_margin_px < 0 ? hb : options.edge_margin_px;
    cv::Mat usable = left_mask;
    cv::Rect E = L;
    if (margin > 0) {
      const cv::Rect around = cv::Rect(L.x - 1, L.y - 1, L.width + 2, L.height + 2) & cv::Rect(0, 0, W, H);
      eroded.create(left_mask.size(), CV_8U);
      if (kernel.cols != 2 * margin + 1) kernel = cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1});
      cv::Mat dst = eroded(around);
      cv::erode(left_mask(around), dst, kernel, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
      usable = eroded;
      E = cv::boundingRect(dst) + around.tl();
      if (E.area() == 0) return;
    }

    // The disparities searched: the configured range, or search_px of it placed by
    // the masks. The outline's disparity is about the two boxes' offset (each
    // camera's outline of a round fruit lies near its widest depth), the visible
    // surface is nearer: the window starts a sixth below the offset.
    int dmin = options.min_disparity_px, n = options.num_disparities_px;
    cv::StereoMatcher* m = matcher.get();
    if (narrow) {
      const int offset = std::min(L.x - R.x, L.br().x - R.br().x);
      const int lo = std::clamp(offset - options.search_px / 6, dmin, dmin + n - options.search_px);
      dmin = lo;
      n = options.search_px;
      m = narrow.get();
    }
    const int dmax = dmin + n - 1;

    // Left-to-right pass. The right crop is the left one moved left by dmin, so the
    // matcher searches 0 … n − 1 and a found d' means d = d' + dmin. The left crop
    // starts n − 1 + hb columns before the pixels (the matcher leaves those columns
    // without disparity) and ends hb after them.
    const int y0 = std::max(0, E.y - hb), y1 = std::min(H, E.y + E.height + hb);
    const int a = E.x - (n - 1) - hb, b = E.x + E.width + hb;
    const cv::Rect left_crop(a, y0, b - a, y1 - y0), right_crop(a - dmin, y0, b - a, y1 - y0);

    // Right-to-left pass on mirrored crops (mirroring turns the right image into a
    // "left" one the matcher understands), only over the right pixels a left match
    // can land on.
    const bool own_lr = options.matcher == Matcher::block_matching && options.lr_tolerance_px >= 0;
    const int r0 = std::max(R.x, E.x - dmax), r1 = std::min(R.x + R.width, E.x + E.width - dmin);
    const int c = r0 - hb, e = r1 + n + hb;
    const bool lr_pass = own_lr && r1 > r0;
    const cv::Rect rl_right(c, y0, std::max(0, e - c), y1 - y0), rl_left(c + dmin, y0, std::max(0, e - c), y1 - y0);

    auto too_small = [&](const cv::Rect& r) { return options.block_size_px >= std::min(r.width, r.height); };
    if (too_small(left_crop)) return;
    if (own_lr && (!lr_pass || too_small(rl_right))) return;  // nothing can pass the check

    grey_crop(left, left_crop, crop_left);
    grey_crop(right, right_crop, crop_right);
    m->compute(crop_left, crop_right, disp_left);
    if (speckle_px > 0) {
      // Small islands of one disparity inside another are wrong matches that agreed
      // with each other (the 5 × 5 median of a mesh sample would take them for the
      // surface): the matcher's speckle filter removes islands smaller than a block.
      cv::filterSpeckles(disp_left, -16, speckle_px, 16 * options.speckle_range_px, speckle_buffer);
    }
    if (lr_pass) {
      grey_crop(right, rl_right, crop_left);
      grey_crop(left, rl_left, crop_right);
      cv::flip(crop_left, flip_left, 1);
      cv::flip(crop_right, flip_right, 1);
      m->compute(flip_left, flip_right, disp_right);
    }

    const float tol = static_cast<float>(options.lr_tolerance_px);
    for (int y = E.y; y < E.y + E.height; ++y) {
      const uchar* lm = usable.ptr<uchar>(y);
      const uchar* rm = right_mask.ptr<uchar>(y);
      const short* dl = disp_left.ptr<short>(y - y0);
      const short* dr = lr_pass ? disp_right.ptr<short>(y - y0) : nullptr;
      float* o = out.ptr<float>(y);
      for (int x = E.x; x < E.x + E.width; ++x) {
        if (lm[x] == 0) continue;
        const short raw = dl[x - a];
        if (raw < 0) continue;  // the matcher's "no disparity" is −16
        const float d = raw * (1.0f / 16) + static_cast<float>(dmin);
        const int xr = cvRound(static_cast<float>(x) - d);
        if (xr < 0 || xr >= W || rm[xr] == 0) continue;  // lands off the object in the right image
        if (dr != nullptr) {
          if (xr < c || xr >= e) continue;
          const short back = dr[e - 1 - xr];
          if (back < 0 || std::abs(back * (1.0f / 16) + static_cast<float>(dmin) - d) > tol) continue;
        }
        o[x] = d;
      }
    }
  }
};

MaskedMatcher::MaskedMatcher(const DisparityOptions& options) : impl_(std::make_unique<Impl>(options)) {}
MaskedMatcher::~MaskedMatcher() = default;
MaskedMatcher::MaskedMatcher(MaskedMatcher&&) noexcept = default;
MaskedMatcher& MaskedMatcher::operator=(MaskedMatcher&&) noexcept = default;

void MaskedMatcher::compute(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask,
                            const cv::Mat& right_mask, cv::Mat& disparity) {
  impl_->compute(left, right, left_mask, right_mask, disparity);
}

const DisparityOptions& MaskedMatcher::options() const noexcept { return impl_->options; }

cv::Mat masked_disparity(const cv::Mat& left, const cv::Mat& right, const cv::Mat& left_mask,
                         const cv::Mat& right_mask, const DisparityOptions& options) {
  MaskedMatcher m(options);
  cv::Mat out;
  m.compute(left, right, left_mask, right_mask, out);
  return out;
}

}  // namespace softpick::monitor
