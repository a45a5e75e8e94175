#include <gtest/gtest.h>

#include <algorithm>
#include <queue>
#include <set>

#include "fdml/cloud/voxel_cloud.hpp"
#include "fdml/geometry/scene_generator.hpp"

namespace fdml {
namespace {

VoxelCloud random_cloud(Rng& rng, int n, double density) {
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        if (rng.uniform() < density) keys.push_back(VoxelCloud::key_of(i, j, k));
  return VoxelCloud(n, keys);
}

bool adjacent(int n, VoxelIndex a, VoxelIndex b) {
  const int dk = std::abs(a.k - b.k);
  return std::abs(a.i - b.i) <= 1 && std::abs(a.j - b.j) <= 1 && (dk <= 1 || dk == n - 1) && !(a == b);
}

// Brute force: BFS over all pairs.
int brute_components(const VoxelCloud& c, std::vector<int>& label) {
  const auto& keys = c.keys();
  label.assign(keys.size(), -1);
  int count = 0;
  for (std::size_t s = 0; s < keys.size(); ++s) {
    if (label[s] >= 0) continue;
    std::queue<std::size_t> q;
    q.push(s);
    label[s] = count;
    while (!q.empty()) {
      const std::size_t a = q.front();
      q.pop();
      for (std::size_t b = 0; b < keys.size(); ++b)
        if (label[b] < 0 && adjacent(c.n(), VoxelCloud::index_of(keys[a]), VoxelCloud::index_of(keys[b]))) {
          label[b] = count;
          q.push(b);
        }
    }
    ++count;
  }
  return count;
}

TEST(VoxelCloud, KeysRoundTrip) {
  for (int i : {0, 1, 1000, (1 << 21) - 1})
    EXPECT_EQ(VoxelCloud::index_of(VoxelCloud::key_of(i, 7, i / 2)), (VoxelIndex{i, 7, i / 2}));
}

TEST(VoxelCloud, ComponentsMatchBruteForceWithThetaWrap) {
  Rng rng(1);
  for (int trial = 0; trial < 80; ++trial) {
    const int n = trial < 10 ? 1 + trial % 2 : 3 + trial % 8;
    const VoxelCloud c = random_cloud(rng, n, rng.uniform(0.01, 0.2));
    int count = 0;
    const std::vector<int> label = c.components(count);
    std::vector<int> ref;
    ASSERT_EQ(count, brute_components(c, ref)) << "n = " << n;
    // Same partition (labels may be numbered differently; ours are by smallest key, as are ref's).
    EXPECT_EQ(label, ref);
  }
}

// Clouds like localize's: thin random walks that touch, cross θ = ±π and end at the grid's sides.
TEST(VoxelCloud, ComponentsOfThinWalksMatchBruteForce) {
  Rng rng(3);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 16 + trial * 4;
    std::vector<std::uint64_t> keys;
    for (int w = 0; w < 1 + trial % 6; ++w) {
      int i = static_cast<int>(rng.uniform() * n), j = static_cast<int>(rng.uniform() * n), k = static_cast<int>(rng.uniform() * n);
      for (int step = 0; step < 150; ++step) {
        keys.push_back(VoxelCloud::key_of(i, j, k));
        auto move = [&] { return static_cast<int>(rng.uniform() * 3) - 1 + (rng.uniform() < 0.05 ? 2 : 0); };
        i = std::clamp(i + move(), 0, n - 1);
        j = std::clamp(j + move(), 0, n - 1);
        k = (k + move() + n) % n;
      }
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    const VoxelCloud c(n, keys);
    int count = 0;
    const std::vector<int> label = c.components(count);
    std::vector<int> ref;
    ASSERT_EQ(count, brute_components(c, ref)) << "n = " << n;
    EXPECT_EQ(label, ref);
  }
}

TEST(VoxelCloud, ThetaCellsZeroAndLastAreAdjacent) {
  const int n = 10;
  VoxelCloud c(n, {VoxelCloud::key_of(4, 4, 0), VoxelCloud::key_of(5, 5, 9)});
  int count = 0;
  c.components(count);
  EXPECT_EQ(count, 1);
  VoxelCloud d(n, {VoxelCloud::key_of(0, 4, 0), VoxelCloud::key_of(9, 4, 0)});  // x does not wrap
  d.components(count);
  EXPECT_EQ(count, 2);
}

TEST(VoxelCloud, LargeComponentDoesNotRecurse) {
  // A 200 × 200 × 25 slab: 10^6 voxels in one component (a recursive DFS would overflow).
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j)
      for (int k = 0; k < 25; ++k) keys.push_back(VoxelCloud::key_of(i, j, k));
  int count = 0;
  VoxelCloud(256, keys).components(count);
  EXPECT_EQ(count, 1);
}

TEST(VoxelCloud, DilateAndIntersectMatchBruteForce) {
  Rng rng(2);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 4 + trial % 5;
    const VoxelCloud a = random_cloud(rng, n, 0.05), b = random_cloud(rng, n, 0.3);
    const VoxelCloud d = a.dilate();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          bool want = a.contains(i, j, k);
          for (std::uint64_t key : a.keys()) want = want || adjacent(n, VoxelCloud::index_of(key), {i, j, k});
          ASSERT_EQ(d.contains(i, j, k), want);
          ASSERT_EQ(a.intersect(b).contains(i, j, k), a.contains(i, j, k) && b.contains(i, j, k));
        }
  }
}

}  // namespace
}  // namespace fdml
