// Chromaticity detector. Why chromaticity: (r, g) = (R, G)/(R+G+B) does not change
// when the illumination gets brighter or darker (and shading on a fruit's rim, which
// darkens all channels alike, leaves it unchanged too), so a fruit stays separated
// from the belt where a fixed grey threshold fails (bright or yellowish belt, dimmer
// lamp, shadows).
//
// Pipeline:
//   1. 2×2 average of the frame (halves the sensor noise, 4× fewer pixels to segment).
//   2. Belt chromaticity = mode of a 2-D (r, g) histogram of pixels sampled in the
//      central 60 % × 60 % of the frame (the camera looks down at the belt, so the
//      belt fills the centre; at the border the floor beside the belt or table can
//      take more of the frame than the belt — and, made uniform by JPEG, win the
//      mode), refined by the mean of the samples around the mode; their typical
//      intensity (the densest part of their histogram: a fruit's cast shadow shares
//      the belt's chromaticity and would drag a mean down) is the reference for
//      rejecting dark pixels.
//   3. Distance to the belt chromaticity per pixel (0 for dark pixels), saturated and
//      quantized to 8 bits; Otsu's threshold over the lit pixels, clamped below by
//      min_chroma_distance. With a colour model, P(fruit | r, g) instead, at 0.5.
//   4. Opening, 8-connected components of the lit and shadowed pixels above the
//      threshold; only components at least kMinLitShare lit are kept (hysteresis: a
//      fruit's shadowed side joins its lit side, a dark stain is dropped). Blobs of low
//      solidity are split by a watershed on their distance transform seeded with its
//      peaks.
//   5. Each fruit is re-measured at full resolution inside its box: the full-resolution
//      pixels above the threshold that belong to that fruit's (dilated) half-resolution
//      region give its moments, area, box and contour; where one side of it borders
//      darkness, an ellipse fitted to the rest of its outline completes it
//      (vision/shadow_completion.hpp).
//   6. Sorted by pick priority: the furthest along the belt direction first.
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>
#include <queue>

#include "softpick/core/errors.hpp"
#include "softpick/vision/colour_model.hpp"
#include "softpick/vision/detection.hpp"
#include "vision/detection_common.hpp"
#include "vision/shadow_completion.hpp"

namespace softpick {
namespace {

constexpr int kBins = 64;           // (r, g) histogram bins per axis: 1/64 ≈ 0.016 wide
constexpr int kMinIntensity = 30;   // R+G+B below this has no usable chromaticity on its own
// A shadowed side's pixels are judged four at a time (half resolution): the
// average keeps a fruit's hue above the sensor noise down to here.
constexpr int kMinShadowIntensity = 20;
// A fruit under a hard light is at least about half lit (its far side is the
// shadowed one); a dark stain joined through its soft, belt-blended rim is not.
constexpr double kMinLitShare = 0.35;

struct BeltEstimate {
  double r = 0, g = 0, intensity = 0;
  bool valid = false;
};

/// The belt's typical intensity from a histogram of its samples' R+G+B (0…765):
/// the mean of the samples within ±kWindow of the histogram's densest window. A
/// fruit's cast shadow shares the belt's chromaticity, so under a hard light the
/// samples are the lit belt plus a darker peak of shadow; a mean or a median
/// would fall between the two, the densest window stays on the lit belt (which
/// fills more of the view than the shadows). 0 when the histogram is empty.
double typical_intensity(const std::array<int, 766>& hist) {
  constexpr int kWindow = 12;  // a few percent of a belt's intensity: its texture's spread
  long best = -1;
  int mode = 0;
  long in_window = 0;
  for (int s = 0; s <= std::min(765, kWindow); ++s) in_window += hist[s];
  for (int s = 0; s < 766; ++s) {  // in_window = samples in [s − kWindow, s + kWindow]
    if (in_window > best) best = in_window, mode = s;
    if (s + kWindow + 1 < 766) in_window += hist[s + kWindow + 1];
    if (s - kWindow >= 0) in_window -= hist[s - kWindow];
  }
  if (best <= 0) return 0;
  double n = 0, sum = 0;
  for (int s = std::max(0, mode - kWindow); s <= std::min(765, mode + kWindow); ++s) {
    n += hist[s];
    sum += double(hist[s]) * s;
  }
  return sum / n;
}

BeltEstimate estimate_belt(const cv::Mat& half, const ChromaParams& p) {
  thread_local std::array<float, kBins * kBins> count, sum_r, sum_g;
  thread_local std::array<int, 766> belt_s, all_s;  // intensity histograms
  count.fill(0);
  sum_r.fill(0);
  sum_g.fill(0);
  belt_s.fill(0);
  all_s.fill(0);
  const bool given = p.belt_r >= 0 && p.belt_g >= 0;
  const double near2 = p.min_chroma_distance * p.min_chroma_distance;
  int all_n = 0;
  const int y0 = half.rows / 5, y1 = half.rows - half.rows / 5;
  const int x0 = half.cols / 5, x1 = half.cols - half.cols / 5;
  auto samples = [&](auto&& visit) {
    for (int y = y0; y < y1; y += 2) {
      const auto* row = half.ptr<cv::Vec3b>(y);
      for (int x = x0; x < x1; x += 2) {
        const int b = row[x][0], g = row[x][1], r = row[x][2];
        const int s = b + g + r;
        if (s < kMinIntensity) continue;
        const float inv = 1.0f / static_cast<float>(s);
        visit(static_cast<float>(r) * inv, static_cast<float>(g) * inv, s);
      }
    }
  };
  auto bin_of = [](float cr, float cg) {
    const int br = std::min(kBins - 1, static_cast<int>(cr * kBins));
    const int bg = std::min(kBins - 1, static_cast<int>(cg * kBins));
    return br * kBins + bg;
  };
  samples([&](float cr, float cg, int s) {
    ++all_s[s];
    ++all_n;
    if (given) {
      const double dr = cr - p.belt_r, dg = cg - p.belt_g;
      if (dr * dr + dg * dg < near2) ++belt_s[s];
      return;
    }
    const int i = bin_of(cr, cg);
    count[i] += 1;
    sum_r[i] += cr;
    sum_g[i] += cg;
  });
  BeltEstimate e;
  if (all_n == 0) return e;  // a black frame: nothing to compare against
  if (given) {
    e.r = p.belt_r;
    e.g = p.belt_g;
    // If the configured belt colour is nowhere in view, fall back to the whole sample.
    const double belt_typical = typical_intensity(belt_s);
    e.intensity = belt_typical > 0 ? belt_typical : typical_intensity(all_s);
    e.valid = true;
    return e;
  }
  const int mode = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
  const int mr = mode / kBins, mg = mode % kBins;
  double n = 0, sr = 0, sg = 0;
  auto near_mode = [&](int k) { return std::abs(k / kBins - mr) <= 1 && std::abs(k % kBins - mg) <= 1; };
  for (int i = std::max(0, mr - 1); i <= std::min(kBins - 1, mr + 1); ++i) {
    for (int j = std::max(0, mg - 1); j <= std::min(kBins - 1, mg + 1); ++j) {
      const int k = i * kBins + j;
      n += count[k];
      sr += sum_r[k];
      sg += sum_g[k];
    }
  }
  e.r = sr / n;
  e.g = sg / n;
  samples([&](float cr, float cg, int s) {
    if (near_mode(bin_of(cr, cg))) ++belt_s[s];
  });
  e.intensity = typical_intensity(belt_s);
  e.valid = true;
  return e;
}

/// One row of the 8-bit distance image: min(255, |(r, g) − belt| · k · to8), or 0
/// where R+G+B < dark_limit. k = 1 for lit pixels (R+G+B ≥ lit_limit); darker ones'
/// chromaticity is noisier, as the inverse of their intensity, so their offsets
/// (from the belt, and from neutral grey) are discounted by k = (R+G+B)/lit_limit:
/// a shadow on the belt or the floor does not look coloured for its noise alone.
/// `lit_out`, when not null, receives 255 where R+G+B ≥ lit_limit, else 0.
/// 16 pixels per step with OpenCV's universal intrinsics (the compiler's -O2 does
/// not vectorize the interleaved-uchar-to-float arithmetic).
/// Neutral pixels darker than this multiple of the belt's intensity are background.
constexpr double kGreyBrightFactor = 2.0;

void distance_row(const uchar* bgr, uchar* out, uchar* lit_out, int n, float belt_r, float belt_g, float to8,
                  int dark_limit, int lit_limit, float grey_limit, int grey_bright_limit) {
  int x = 0;
  constexpr float kThird = 1.0f / 3.0f;
  const float grey2 = grey_limit * grey_limit;
  const float inv_lit = 1.0f / static_cast<float>(std::max(lit_limit, 1));
#if CV_SIMD128
  const cv::v_float32x4 vr0 = cv::v_setall_f32(belt_r), vg0 = cv::v_setall_f32(belt_g);
  const cv::v_float32x4 vscale = cv::v_setall_f32(to8), vmax = cv::v_setall_f32(255.0f);
  const cv::v_float32x4 vone = cv::v_setall_f32(1.0f), vzero = cv::v_setall_f32(0.0f);
  const cv::v_float32x4 vdark = cv::v_setall_f32(static_cast<float>(dark_limit));
  const cv::v_float32x4 vlit = cv::v_setall_f32(static_cast<float>(lit_limit)), vinv_lit = cv::v_setall_f32(inv_lit);
  const cv::v_float32x4 vthird = cv::v_setall_f32(kThird), vgrey2 = cv::v_setall_f32(grey2);
  const cv::v_float32x4 vbright = cv::v_setall_f32(static_cast<float>(grey_bright_limit));
  const cv::v_float32x4 v255 = cv::v_setall_f32(255.0f);
  cv::v_int32x4 lit_q[4];  // per quarter of 16 pixels: 255 where lit
  auto quarter = [&](const cv::v_uint32x4& b, const cv::v_uint32x4& g, const cv::v_uint32x4& r, int q) {
    const cv::v_float32x4 fb = cv::v_cvt_f32(cv::v_reinterpret_as_s32(b));
    const cv::v_float32x4 fg = cv::v_cvt_f32(cv::v_reinterpret_as_s32(g));
    const cv::v_float32x4 fr = cv::v_cvt_f32(cv::v_reinterpret_as_s32(r));
    const cv::v_float32x4 sum = fb + fg + fr;
    const cv::v_float32x4 inv = vone / cv::v_max(sum, vone);
    const cv::v_float32x4 k = cv::v_select(sum < vlit, sum * vinv_lit, vone);
    lit_q[q] = cv::v_trunc(cv::v_select(sum < vlit, vzero, v255));
    const cv::v_float32x4 dr = fr * inv - vr0, dg = fg * inv - vg0;
    cv::v_float32x4 d = cv::v_min(cv::v_sqrt(dr * dr + dg * dg) * k * vscale, vmax);
    d = cv::v_select(sum < vdark, vzero, d);
    const cv::v_float32x4 nr = fr * inv - vthird, ng = fg * inv - vthird;
    d = cv::v_select(((nr * nr + ng * ng) * (k * k) < vgrey2) & (sum < vbright), vzero, d);
    return cv::v_trunc(d);
  };
  for (; x + 16 <= n; x += 16) {
    cv::v_uint8x16 b8, g8, r8;
    cv::v_load_deinterleave(bgr + 3 * x, b8, g8, r8);
    cv::v_uint16x8 b16[2], g16[2], r16[2];
    cv::v_expand(b8, b16[0], b16[1]);
    cv::v_expand(g8, g16[0], g16[1]);
    cv::v_expand(r8, r16[0], r16[1]);
    cv::v_int16x8 packed[2];
    for (int h = 0; h < 2; ++h) {
      cv::v_uint32x4 b32[2], g32[2], r32[2];
      cv::v_expand(b16[h], b32[0], b32[1]);
      cv::v_expand(g16[h], g32[0], g32[1]);
      cv::v_expand(r16[h], r32[0], r32[1]);
      packed[h] = cv::v_pack(quarter(b32[0], g32[0], r32[0], 2 * h), quarter(b32[1], g32[1], r32[1], 2 * h + 1));
    }
    cv::v_store(out + x, cv::v_pack_u(packed[0], packed[1]));
    if (lit_out != nullptr)
      cv::v_store(lit_out + x, cv::v_pack_u(cv::v_pack(lit_q[0], lit_q[1]), cv::v_pack(lit_q[2], lit_q[3])));
  }
#endif
  for (; x < n; ++x) {
    const uchar* px = bgr + 3 * x;
    const int s = px[0] + px[1] + px[2];
    const float inv = 1.0f / static_cast<float>(std::max(s, 1));
    const float fs = static_cast<float>(s);
    const float k = s < lit_limit ? fs * inv_lit : 1.0f;
    const float dr = static_cast<float>(px[2]) * inv - belt_r;
    const float dg = static_cast<float>(px[1]) * inv - belt_g;
    const float d = std::min(255.0f, std::sqrt(dr * dr + dg * dg) * k * to8);
    const float nr = static_cast<float>(px[2]) * inv - kThird, ng = static_cast<float>(px[1]) * inv - kThird;
    const bool grey = (nr * nr + ng * ng) * (k * k) < grey2 && s < grey_bright_limit;
    out[x] = (s < dark_limit || grey) ? uchar{0} : static_cast<uchar>(d);
    if (lit_out != nullptr) lit_out[x] = s >= lit_limit ? 255 : 0;
  }
}

/// Otsu's threshold of a 256-bin histogram, computed as cv::threshold's
/// THRESH_OTSU does (the bin maximising the between-class variance); 0 if empty.
double otsu_threshold(const std::array<int, 256>& hist) {
  double total = 0, mu = 0;
  for (int i = 0; i < 256; ++i) {
    total += hist[static_cast<std::size_t>(i)];
    mu += i * double(hist[static_cast<std::size_t>(i)]);
  }
  if (total <= 0) return 0;
  const double scale = 1.0 / total;
  mu *= scale;
  double mu1 = 0, q1 = 0, max_sigma = 0, max_val = 0;
  for (int i = 0; i < 256; ++i) {
    const double p_i = hist[static_cast<std::size_t>(i)] * scale;
    mu1 *= q1;
    q1 += p_i;
    const double q2 = 1.0 - q1;
    if (std::min(q1, q2) < FLT_EPSILON || std::max(q1, q2) > 1.0 - FLT_EPSILON) continue;
    mu1 = (mu1 + i * p_i) / q1;
    const double mu2 = (mu - q1 * mu1) / q2;
    const double sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2);
    if (sigma > max_sigma) max_sigma = sigma, max_val = i;
  }
  return max_val;
}

/// Splits one blob (8-bit mask, 0/255, with a 1-pixel empty border) by a watershed of
/// its distance transform. Seeds are the connected regions where the distance is at
/// least a ratio of its maximum: first `peak_ratio`, then lower ratios (down to 0.25)
/// if that gives a single seed, because a small fruit touching a large one peaks below
/// the large one's ratio. Every other blob pixel is flooded from the seeds in order of
/// decreasing distance, so the parts meet along the necks between fruit. A part that
/// still has low solidity (a chain of three, one seed short) is split again.
/// Returns the number of parts (labels 1..n in `parts`, CV_32S), or 0 if not split.
int split_blob(const cv::Mat& mask, double peak_ratio, double max_solidity, int depth, cv::Mat& parts) {
  cv::Mat dist, seeds;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  double max_dist = 0;
  cv::minMaxLoc(dist, nullptr, &max_dist);
  int n = 0;
  for (double ratio = peak_ratio; ratio >= 0.25 - 1e-9 && n < 2; ratio -= 0.1) {
    cv::compare(dist, ratio * max_dist, seeds, cv::CMP_GE);
    n = cv::connectedComponents(seeds, parts, 8, CV_32S) - 1;
  }
  if (n < 2) return 0;

  // Flooding from the seeds, highest distance first (ties first-in first-out). A pixel
  // takes the label of the first part to reach it, i.e. of its neighbour with the
  // highest distance, and is queued once; FIFO among equal distances keeps a part's
  // front from running along the low-distance rim of its neighbour.
  struct Item {
    float d;
    std::uint32_t seq;
    int x, y;
    bool operator<(const Item& o) const { return d < o.d || (d == o.d && seq > o.seq); }
  };
  std::priority_queue<Item> queue;
  std::uint32_t seq = 0;
  auto push_neighbours = [&](int x, int y) {
    const int label = parts.at<int>(y, x);
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int nx = x + dx, ny = y + dy;
        // The 1-pixel empty border keeps nx, ny inside for every blob pixel.
        if ((dx || dy) && mask.at<uchar>(ny, nx) && parts.at<int>(ny, nx) == 0) {
          parts.at<int>(ny, nx) = label;
          queue.push({dist.at<float>(ny, nx), seq++, nx, ny});
        }
      }
    }
  };
  for (int y = 1; y + 1 < mask.rows; ++y) {
    for (int x = 1; x + 1 < mask.cols; ++x) {
      if (parts.at<int>(y, x) != 0 && dist.at<float>(y, x) > 0) queue.push({dist.at<float>(y, x), seq++, x, y});
    }
  }
  while (!queue.empty()) {
    const Item it = queue.top();
    queue.pop();
    push_neighbours(it.x, it.y);
  }
  if (depth >= 3) return n;
  // Split parts that still look like several fruit; renumber as we go.
  int total = n;
  for (int k = 1; k <= n; ++k) {
    const cv::Mat part = parts == k;
    if (detail::solidity(detail::largest_contour(part, {})) >= max_solidity) continue;
    cv::Mat sub;
    const int m = split_blob(part, peak_ratio, max_solidity, depth + 1, sub);
    for (int y = 0; y < sub.rows && m >= 2; ++y) {
      for (int x = 0; x < sub.cols; ++x) {
        const int l = sub.at<int>(y, x);
        if (l >= 2) parts.at<int>(y, x) = total + l - 1;  // label 1 keeps k
      }
    }
    if (m >= 2) total += m - 1;
  }
  return total;
}

void validate(const ChromaParams& p) {
  constexpr const char* who = "detect_chroma";
  detail::require_odd_kernel(p.open_kernel_px, who, "open_kernel_px");
  auto fail = [&](const std::string& what) { throw InputError(fmt::format("{}: {}", who, what)); };
  if (p.min_area_px < 1 || p.max_area_px < p.min_area_px) {
    fail(fmt::format("need 1 <= min_area_px <= max_area_px, got min_area_px={} max_area_px={}",
                     p.min_area_px, p.max_area_px));
  }
  if (!(p.split_min_peak_ratio > 0 && p.split_min_peak_ratio < 1)) {
    fail(fmt::format("split_min_peak_ratio must be in (0, 1), got {}", p.split_min_peak_ratio));
  }
  if (!(p.split_max_solidity > 0 && p.split_max_solidity <= 1)) {
    fail(fmt::format("split_max_solidity must be in (0, 1], got {}", p.split_max_solidity));
  }
  if (!(p.min_chroma_distance > 0 && p.min_chroma_distance < p.saturation_distance &&
        p.saturation_distance <= 1.5)) {
    fail(fmt::format("need 0 < min_chroma_distance < saturation_distance <= 1.5, got {} and {}",
                     p.min_chroma_distance, p.saturation_distance));
  }
  if (!(p.min_score >= 0 && p.min_score <= 1)) fail(fmt::format("min_score must be in [0, 1], got {}", p.min_score));
  if (!(p.min_relative_intensity >= 0 && p.min_relative_intensity < 1)) {
    fail(fmt::format("min_relative_intensity must be in [0, 1), got {}", p.min_relative_intensity));
  }
  if (!(p.shadow_relative_intensity >= 0 && p.shadow_relative_intensity < 1)) {
    fail(fmt::format("shadow_relative_intensity must be in [0, 1), got {}", p.shadow_relative_intensity));
  }
  if (!(p.completion_min_dark_fraction > 0 && p.completion_min_dark_fraction <= 1)) {
    fail(fmt::format("completion_min_dark_fraction must be in (0, 1], got {}", p.completion_min_dark_fraction));
  }
  const bool given_r = p.belt_r >= 0, given_g = p.belt_g >= 0;
  if (given_r != given_g || (given_r && !(p.belt_r + p.belt_g <= 1.0)) || !std::isfinite(p.belt_r) ||
      !std::isfinite(p.belt_g)) {
    fail(fmt::format("belt_r, belt_g must both be negative (estimate) or both >= 0 with sum <= 1, "
                     "got {} and {}", p.belt_r, p.belt_g));
  }
  const double dir = std::hypot(p.belt_dir_u, p.belt_dir_v);
  if (!(dir > 1e-9) || !std::isfinite(dir)) {
    fail(fmt::format("belt direction must be a finite non-zero vector, got ({}, {})", p.belt_dir_u,
                     p.belt_dir_v));
  }
}

}  // namespace

std::vector<DetectedFruit> detect_chroma(const cv::Mat& bgr, const ChromaParams& params) {
  ChromaStats stats;
  return detect_chroma(bgr, params, &stats);
}

std::vector<DetectedFruit> detect_chroma(const cv::Mat& bgr, const ChromaParams& params,
                                         ChromaStats* stats_out) {
  detail::require_bgr8(bgr, "detect_chroma");
  validate(params);
  if (stats_out == nullptr) throw InputError("detect_chroma: stats must not be null");
  ChromaStats& st = *stats_out;
  st = ChromaStats{};
  if (bgr.cols < 4 || bgr.rows < 4) {
    throw InputError(fmt::format("detect_chroma: image too small ({}x{}), need at least 4x4", bgr.cols, bgr.rows));
  }

  // 1. Exact 2×2 averages (even-sized crop; an odd last row/column only enters step 5).
  thread_local cv::Mat half, dist8, lit8, binary, opened, labels, owner, owner_dil;
  thread_local std::vector<detail::LabelStats> cc_stats;
  thread_local cv::Mat kernel, blob, parts, fruit_mask, completed_mask;
  thread_local int kernel_size = -1;
  const cv::Mat even = bgr(cv::Rect(0, 0, bgr.cols & ~1, bgr.rows & ~1));
  cv::resize(even, half, {even.cols / 2, even.rows / 2}, 0, 0, cv::INTER_AREA);

  // 2. Belt.
  const BeltEstimate belt = estimate_belt(half, params);
  if (!belt.valid) return {};
  st.belt_r = belt.r;
  st.belt_g = belt.g;
  st.belt_intensity = belt.intensity;
  const int dark_limit =
      std::max(kMinIntensity, static_cast<int>(std::lround(params.min_relative_intensity * belt.intensity)));
  // Between shadow_limit and dark_limit: a fruit's shadowed side, when it joins a
  // lit part of the fruit (step 4). Equal limits: no shadowed sides.
  const int shadow_limit = std::min(
      dark_limit, std::max(kMinShadowIntensity,
                           static_cast<int>(std::lround(params.shadow_relative_intensity * belt.intensity))));
  const bool shadows = shadow_limit < dark_limit;
  const ColourModel* model = params.colour_model.get();

  // Neutral grey that is not bright (belt rails, the floor beside the belt, grey
  // stains) is background: no fruit is grey, and a fruit overhanging the belt's
  // edge must not merge with the floor into one oversized blob. Bright neutral
  // pixels (specular highlights on a fruit) stay, so fruit masks keep no holes.
  const int grey_bright_limit = static_cast<int>(std::lround(kGreyBrightFactor * belt.intensity));
  // 3. Evidence image, 8 bits: the distance to the belt's chromaticity (0 …
  // saturation_distance → 0 … 255), or with a colour model 255·P(fruit | r, g).
  // `binary` holds the lit and shadowed pixels above the threshold, `lit8` the lit pixels.
  const float br = static_cast<float>(belt.r), bgc = static_cast<float>(belt.g);
  const float to8 = static_cast<float>(255.0 / params.saturation_distance);
  dist8.create(half.size(), CV_8U);
  if (shadows) lit8.create(half.size(), CV_8U);
  double t = 0;
  int t8 = 0;  // evidence above this is fruit
  // A colour model knows chromaticity, not brightness: a specular highlight is
  // near-white and would fall to the background's neutral rails and floor. As
  // for the distance (the grey rule above), near-neutral pixels brighter than
  // twice the belt are highlights on a fruit.
  const float highlight_limit2 = static_cast<float>(4.0 * params.grey_chroma_limit * params.grey_chroma_limit);
  auto model_evidence = [&](int b, int g, int r) -> uchar {
    const int s = b + g + r;
    if (s >= grey_bright_limit) {
      const float inv = 1.0f / static_cast<float>(s), third = 1.0f / 3.0f;
      const float nr = static_cast<float>(r) * inv - third, ng = static_cast<float>(g) * inv - third;
      if (nr * nr + ng * ng < highlight_limit2) return 255;
    }
    return model->fruit_probability8(b, g, r);
  };
  if (model != nullptr) {
    for (int y = 0; y < half.rows; ++y) {
      const auto* in = half.ptr<cv::Vec3b>(y);
      auto* out = dist8.ptr<uchar>(y);
      for (int x = 0; x < half.cols; ++x) {
        const int b = in[x][0], g = in[x][1], r = in[x][2];
        out[x] = b + g + r < shadow_limit ? uchar{0} : model_evidence(b, g, r);
      }
    }
    t8 = 127;  // P ≥ 0.5
    st.threshold = 0.5;
  } else {
    for (int y = 0; y < half.rows; ++y) {
      distance_row(half.ptr<uchar>(y), dist8.ptr<uchar>(y), shadows ? lit8.ptr<uchar>(y) : nullptr, half.cols, br,
                   bgc, to8, shadow_limit, dark_limit, static_cast<float>(params.grey_chroma_limit),
                   grey_bright_limit);
    }
    double otsu8 = 0;
    if (shadows) {
      // The automatic threshold separates lit fruit from lit belt: shadowed pixels'
      // noisier chromaticity stays out of its histogram.
      std::array<int, 256> hist{};
      for (int y = 0; y < half.rows; ++y) {
        const uchar* d = dist8.ptr<uchar>(y);
        const uchar* lit = lit8.ptr<uchar>(y);
        for (int x = 0; x < half.cols; ++x) hist[d[x]] += lit[x] & 1;
      }
      otsu8 = otsu_threshold(hist);
    } else {
      otsu8 = cv::threshold(dist8, binary, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    }
    st.otsu_threshold = otsu8 / to8;
    t = std::max(params.min_chroma_distance, st.otsu_threshold);
    st.threshold = t;
    t8 = static_cast<int>(std::floor(t * to8));
  }
  cv::threshold(dist8, binary, t8, 255, cv::THRESH_BINARY);
  if (shadows && model != nullptr) {  // the model's evidence loop above left the lit mask to here
    for (int y = 0; y < half.rows; ++y) {
      const auto* in = half.ptr<cv::Vec3b>(y);
      uchar* lit = lit8.ptr<uchar>(y);
      for (int x = 0; x < half.cols; ++x) lit[x] = in[x][0] + in[x][1] + in[x][2] >= dark_limit ? 255 : 0;
    }
  }

  // 4. Opening (kernel scaled to half resolution), blobs, splits.
  const int k_half = (params.open_kernel_px / 2) | 1;
  if (k_half > 1) {
    if (kernel_size != k_half) {
      kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, {k_half, k_half});
      kernel_size = k_half;
    }
    cv::morphologyEx(binary, opened, cv::MORPH_OPEN, kernel);
  } else {
    binary.copyTo(opened);
  }
  const int n = cv::connectedComponents(opened, labels, 8, CV_32S);
  detail::label_stats(labels, opened, n, cc_stats);
  // Hysteresis: a blob is kept only if enough of it is lit.
  std::vector<char> lit_blob(static_cast<std::size_t>(std::max(n, 1)), shadows ? 0 : 1);
  if (shadows) {
    std::vector<int> lit_px(lit_blob.size(), 0);
    for (int y = 0; y < labels.rows; ++y) {
      const int* l = labels.ptr<int>(y);
      const uchar* lit = lit8.ptr<uchar>(y);
      const uchar* fg = opened.ptr<uchar>(y);
      for (int x = 0; x < labels.cols; ++x)
        if (fg[x] & lit[x]) ++lit_px[static_cast<std::size_t>(l[x])];
    }
    for (int i = 1; i < n; ++i) {
      lit_blob[static_cast<std::size_t>(i)] = lit_px[static_cast<std::size_t>(i)] >= kMinLitShare * cc_stats[i].area;
    }
  }
  owner.create(half.size(), CV_16U);
  owner.setTo(0);
  std::vector<cv::Rect> boxes_half;  // per fruit id - 1
  for (int i = 1; i < n; ++i) {
    if (!lit_blob[static_cast<std::size_t>(i)]) continue;
    ++st.blobs;
    const int area4 = 4 * cc_stats[i].area;
    // Loose pre-filter; the exact area filter runs on the full-resolution mask.
    if (area4 * 2 < params.min_area_px) continue;
    const cv::Rect box = cc_stats[i].box;
    blob.create(box.height + 2, box.width + 2, CV_8U);
    blob.setTo(0);
    cv::Mat inner = blob(cv::Rect(1, 1, box.width, box.height));
    cv::compare(labels(box), i, inner, cv::CMP_EQ);
    int n_parts = 0;
    if (params.split_touching && detail::solidity(detail::largest_contour(blob, {})) < params.split_max_solidity) {
      n_parts = split_blob(blob, params.split_min_peak_ratio, params.split_max_solidity, 0, parts);
    }
    if (n_parts >= 2) ++st.splits;
    if (boxes_half.size() + std::max(n_parts, 1) >= 65535) break;  // ids are 16-bit
    const int first_id = static_cast<int>(boxes_half.size()) + 1;
    std::vector<cv::Rect> part_boxes(std::max(n_parts, 1));
    std::vector<bool> seen(part_boxes.size(), false);
    for (int y = 0; y < box.height; ++y) {
      for (int x = 0; x < box.width; ++x) {
        if (!inner.at<uchar>(y, x)) continue;
        const int part = n_parts >= 2 ? parts.at<int>(y + 1, x + 1) - 1 : 0;
        if (part < 0) continue;
        owner.at<uint16_t>(box.y + y, box.x + x) = static_cast<uint16_t>(first_id + part);
        const cv::Rect px(box.x + x, box.y + y, 1, 1);
        part_boxes[part] = seen[part] ? (part_boxes[part] | px) : px;
        seen[part] = true;
      }
    }
    for (const auto& b : part_boxes) boxes_half.push_back(b);
  }
  if (boxes_half.empty()) return {};
  // A full-resolution edge pixel may sit in a half-resolution pixel that fell just
  // below the threshold: let every region claim one more half-resolution pixel.
  cv::dilate(owner, owner_dil, cv::Mat());

  // 5. Full-resolution measurement.
  std::vector<DetectedFruit> fruits;
  const float t2 = static_cast<float>(t * t);
  const cv::Rect frame(0, 0, bgr.cols, bgr.rows);
  for (std::size_t id0 = 0; id0 < boxes_half.size(); ++id0) {
    const auto id = static_cast<uint16_t>(id0 + 1);
    const cv::Rect& bh = boxes_half[id0];
    const cv::Rect roi = cv::Rect(2 * bh.x - 2, 2 * bh.y - 2, 2 * bh.width + 4, 2 * bh.height + 4) & frame;
    fruit_mask.create(roi.size(), CV_8U);
    fruit_mask.setTo(0);
    double m00 = 0, m10 = 0, m01 = 0, sum_evidence = 0;
    for (int y = roi.y; y < roi.br().y; ++y) {
      const auto* in = bgr.ptr<cv::Vec3b>(y);
      const int yh = std::min(y / 2, half.rows - 1);
      const auto* own = owner.ptr<uint16_t>(yh);
      const auto* own_dil = owner_dil.ptr<uint16_t>(yh);
      auto* out = fruit_mask.ptr<uchar>(y - roi.y);
      for (int x = roi.x; x < roi.br().x; ++x) {
        const int xh = std::min(x / 2, half.cols - 1);
        const uint16_t o = own[xh] ? own[xh] : own_dil[xh];
        if (o != id) continue;
        const int s = in[x][0] + in[x][1] + in[x][2];
        if (s < shadow_limit) continue;
        // A lit pixel must itself pass the threshold. A shadowed one's chromaticity
        // is too noisy at full resolution: it belongs where its half-resolution
        // pixel (four averaged) did, and not in the dilated rim.
        const bool lit = s >= dark_limit;
        if (!lit && own[xh] != id) continue;
        double evidence = 0;
        if (model != nullptr) {
          const int p8 = model_evidence(in[x][0], in[x][1], in[x][2]);
          if (lit && p8 <= t8) continue;
          evidence = p8 / 255.0;
        } else {
          const float inv = 1.0f / static_cast<float>(s);
          const float dr = static_cast<float>(in[x][2]) * inv - br;
          const float dg = static_cast<float>(in[x][1]) * inv - bgc;
          const float d2 = dr * dr + dg * dg;
          if (lit && d2 < t2) continue;
          evidence = std::sqrt(d2);
        }
        out[x - roi.x] = 255;
        m00 += 1;
        m10 += x;
        m01 += y;
        sum_evidence += evidence;
      }
    }
    if (m00 < params.min_area_px) continue;
    const double measured_px = m00;
    cv::Rect mask_box = roi;
    const cv::Mat* mask = &fruit_mask;
    // Every outline pixel: the completion below looks outside each of them. The
    // polygon (area, length, hull: the score) is the one the corners alone give.
    std::vector<cv::Point> contour = detail::largest_contour(fruit_mask, roi.tl(), cv::CHAIN_APPROX_NONE);
    if (params.complete_shadowed) {
      const detail::ShadowCompletionParams cp{dark_limit, params.completion_min_dark_fraction,
                                              [&](const cv::Vec3b& px) {
                                                if (model != nullptr) return model_evidence(px[0], px[1], px[2]) > t8;
                                                const int s = px[0] + px[1] + px[2];
                                                if (s < kMinShadowIntensity) return false;
                                                const float inv = 1.0f / static_cast<float>(s);
                                                const float dr = static_cast<float>(px[2]) * inv - br;
                                                const float dg = static_cast<float>(px[1]) * inv - bgc;
                                                return dr * dr + dg * dg >= t2;
                                              }};
      const cv::Point2d centroid(m10 / m00, m01 / m00);
      if (const auto e = detail::complete_shadowed_outline(bgr, fruit_mask, roi.tl(), centroid, contour, cp)) {
        mask_box = (e->boundingRect() | roi) & frame;
        completed_mask.create(mask_box.size(), CV_8U);
        completed_mask.setTo(0);
        fruit_mask.copyTo(completed_mask(cv::Rect(roi.tl() - mask_box.tl(), roi.size())));
        detail::paint_ellipse(completed_mask, mask_box.tl(), *e);
        const cv::Moments cm = cv::moments(completed_mask, true);
        m00 = cm.m00;
        m10 = cm.m10 + mask_box.x * cm.m00;
        m01 = cm.m01 + mask_box.y * cm.m00;
        mask = &completed_mask;
        contour = detail::largest_contour(completed_mask, mask_box.tl(), cv::CHAIN_APPROX_NONE);
        ++st.completed;
      }
    }
    if (m00 > params.max_area_px) continue;
    DetectedFruit f;
    f.u_px = m10 / m00;
    f.v_px = m01 / m00;
    f.area_px = static_cast<int>(m00);
    f.bbox = cv::boundingRect(*mask) + mask_box.tl();
    f.diameter_px = detail::equivalent_diameter_px(m00);
    f.contour = std::move(contour);
    // Score (see the header): round, filled, clearly coloured → 1.
    const double sol = std::clamp((detail::solidity(f.contour) - 0.75) / 0.2, 0.0, 1.0);
    // The polygon through boundary pixel centres misses about half a pixel along its
    // perimeter; add it back so a filled disc has fill ≈ 1.
    const double outline_area =
        std::abs(cv::contourArea(f.contour)) + 0.5 * cv::arcLength(f.contour, true) + 1.0;
    const double fill = std::clamp((m00 / outline_area - 0.6) / 0.3, 0.0, 1.0);
    // Contrast: mean distance t → 0, 2t → 1; with a colour model, mean P 0.5 → 0, 0.8 → 1.
    const double mean_evidence = sum_evidence / measured_px;
    const double contrast = model != nullptr ? std::clamp((mean_evidence - 0.5) / 0.3, 0.0, 1.0)
                                             : std::clamp((mean_evidence - t) / t, 0.0, 1.0);
    f.score = sol * fill * contrast;
    if (f.score < params.min_score) continue;
    fruits.push_back(std::move(f));
  }

  // 6. Pick priority: most downstream first.
  const double du = params.belt_dir_u, dv = params.belt_dir_v;
  std::stable_sort(fruits.begin(), fruits.end(), [&](const DetectedFruit& a, const DetectedFruit& b) {
    return a.u_px * du + a.v_px * dv > b.u_px * du + b.v_px * dv;
  });
  return fruits;
}

}  // namespace softpick
