#pragma once
// Order statistics for reports (pick cycles, latencies, localisation errors).
#include <vector>

namespace softpick {

/// Nearest-rank percentile (q in [0, 1]) of the values; NaN when empty.
double percentile_nearest_rank(std::vector<double> values, double q);
/// Median (mean of the middle pair for an even count); NaN when empty.
double median(std::vector<double> values);

}  // namespace softpick
