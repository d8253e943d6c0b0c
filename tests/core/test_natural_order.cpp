#include "softpick/core/natural_order.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

namespace softpick {
namespace {

TEST(NaturalOrder, DigitRunsCompareAsNumbers) {
  std::vector<std::string> names{"view10.png", "view2.png", "view1.png", "view0.png", "view11.png", "view9.png"};
  std::sort(names.begin(), names.end(), [](const std::string& a, const std::string& b) { return natural_less(a, b); });
  EXPECT_EQ(names, (std::vector<std::string>{"view0.png", "view1.png", "view2.png", "view9.png", "view10.png",
                                             "view11.png"}));
}

TEST(NaturalOrder, PaddedNamesKeepTheirOrderAndTextStillCompares) {
  EXPECT_TRUE(natural_less("view_01.png", "view_02.png"));
  EXPECT_TRUE(natural_less("view_09.png", "view_10.png"));
  EXPECT_TRUE(natural_less("a2", "b1"));
  EXPECT_TRUE(natural_less("img", "img1"));
  EXPECT_FALSE(natural_less("img1", "img"));
  EXPECT_FALSE(natural_less("x5", "x5"));
  // Equal values: fewer leading zeros first, so the order stays strict.
  EXPECT_TRUE(natural_less("x5", "x05"));
  EXPECT_FALSE(natural_less("x05", "x5"));
  // Longer than any integer type: compared digit by digit, no overflow.
  EXPECT_TRUE(natural_less("f99999999999999999999999", "f100000000000000000000000"));
}

}  // namespace
}  // namespace softpick
