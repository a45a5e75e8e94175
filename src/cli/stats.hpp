#pragma once
/// \file
/// Summary statistics of the bench tables.
#include <algorithm>
#include <cmath>
#include <vector>

namespace fdml::cli {

/// The p-quantile (p in [0, 1]) by linear interpolation between order statistics, numpy's
/// default: the median of an even count is the mean of the two middle values. NaN when empty.
inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double at = p * static_cast<double>(v.size() - 1);
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(at));
  return i + 1 < v.size() ? v[i] + (at - static_cast<double>(i)) * (v[i + 1] - v[i]) : v[i];
}

/// Arithmetic mean; NaN when empty.
inline double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? std::nan("") : s / static_cast<double>(v.size());
}

}  // namespace fdml::cli
