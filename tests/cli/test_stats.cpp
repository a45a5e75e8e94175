// The bench tables' statistics: the median of an even count is the mean of the two middle values
// (a median of readings such as 4.5 must not be reported as 5).
#include <gtest/gtest.h>

#include <random>

#include "cli/stats.hpp"

namespace fdml::cli {
namespace {

TEST(Stats, MedianOfAnEvenCountIsTheMeanOfTheMiddleTwo) {
  EXPECT_EQ(percentile({5, 2, 4, 3}, 0.5), 3.5);
  EXPECT_EQ(percentile({4, 5}, 0.5), 4.5);
  EXPECT_EQ(percentile({7, 1, 3}, 0.5), 3);
  EXPECT_EQ(percentile({7}, 0.5), 7);
  EXPECT_EQ(percentile({0, 10}, 0.25), 2.5);
  EXPECT_EQ(percentile({3, 9, 1}, 0.0), 1);
  EXPECT_EQ(percentile({3, 9, 1}, 1.0), 9);
  EXPECT_TRUE(std::isnan(percentile({}, 0.5)));
  EXPECT_TRUE(std::isnan(mean({})));
  EXPECT_EQ(mean({1, 2, 6}), 3);
}

TEST(Stats, QuantilesInterpolateOrderStatisticsAndGrowWithP) {
  std::mt19937_64 rng(12);
  std::uniform_int_distribution<int> size(1, 40), value(2, 9);  // readings-like values, many ties
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<double> v(size(rng));
    for (double& x : v) x = value(rng);
    std::vector<double> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    const std::size_t n = v.size();
    for (std::size_t k = 0; k < n; ++k)
      if (n > 1) EXPECT_NEAR(percentile(v, static_cast<double>(k) / static_cast<double>(n - 1)), sorted[k], 1e-12);
    const double median = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    EXPECT_EQ(percentile(v, 0.5), median);
    double last = -INFINITY;
    for (int i = 0; i <= 100; ++i) {
      const double q = percentile(v, i / 100.0);
      EXPECT_GE(q, last);
      EXPECT_GE(q, sorted.front());
      EXPECT_LE(q, sorted.back());
      last = q;
    }
  }
}

}  // namespace
}  // namespace fdml::cli
