#pragma once
// File names in natural order: digit runs compare as numbers, so image2.png comes
// before image10.png. Recorded frames and calibration images are matched to
// their poses and times in this order; a plain string sort puts image10 third and
// pairs every later image with the wrong line once a set reaches ten files.
#include <string_view>

namespace softpick {

/// Strict weak order: runs of digits compare by value (leading zeros ignored,
/// then fewer leading zeros first), everything else by character.
bool natural_less(std::string_view a, std::string_view b) noexcept;

}  // namespace softpick
