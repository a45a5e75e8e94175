#include "fdml/cloud/voxel_cloud.hpp"

#include <algorithm>
#include <numeric>
#include <utility>

namespace fdml {

VoxelCloud::VoxelCloud(int n, std::vector<std::uint64_t> keys) : n_(n), keys_(std::move(keys)) {}

bool VoxelCloud::contains(int i, int j, int k) const {
  return std::binary_search(keys_.begin(), keys_.end(), key_of(i, j, k));
}

VoxelCloud VoxelCloud::intersect(const VoxelCloud& o) const {
  std::vector<std::uint64_t> out;
  std::set_intersection(keys_.begin(), keys_.end(), o.keys_.begin(), o.keys_.end(), std::back_inserter(out));
  return VoxelCloud(n_, std::move(out));
}

namespace {

template <class F>
void for_each_neighbour(int n, VoxelIndex v, F&& f) {
  for (int di = -1; di <= 1; ++di)
    for (int dj = -1; dj <= 1; ++dj)
      for (int dk = -1; dk <= 1; ++dk) {
        if (!di && !dj && !dk) continue;
        const int i = v.i + di, j = v.j + dj;
        if (i < 0 || i >= n || j < 0 || j >= n) continue;
        const int k = (v.k + dk + n) % n;
        f(i, j, k);
      }
}

}  // namespace

VoxelCloud VoxelCloud::dilate() const {
  std::vector<std::uint64_t> out = keys_;
  for (std::uint64_t key : keys_)
    for_each_neighbour(n_, index_of(key), [&](int i, int j, int k) { out.push_back(key_of(i, j, k)); });
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return VoxelCloud(n_, std::move(out));
}

std::vector<int> VoxelCloud::components(int& count) const {
  const std::size_t m = keys_.size();
  std::vector<std::size_t> parent(m);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::size_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  auto unite = [&](std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  // The keys of one (i, j) column are contiguous and sorted by k. Two columns are joined by a
  // merge of their k lists, so each pair of neighbouring columns costs the sum of their lengths.
  std::vector<std::uint64_t> column;  // i·2^21 + j per column
  std::vector<std::size_t> start;     // first key of each column, then m
  for (std::size_t a = 0; a < m; ++a)
    if (column.empty() || (keys_[a] >> 21) != column.back()) {
      column.push_back(keys_[a] >> 21);
      start.push_back(a);
    }
  start.push_back(m);
  auto k_of = [&](std::size_t a) { return static_cast<int>(keys_[a] & 0x1FFFFF); };
  auto join = [&](std::size_t c, std::size_t d) {  // every pair of cyclically adjacent k
    std::size_t q = start[d];
    for (std::size_t a = start[c]; a < start[c + 1]; ++a) {
      const int k = k_of(a);
      while (q < start[d + 1] && k_of(q) < k - 1) ++q;
      for (std::size_t b = q; b < start[d + 1] && k_of(b) <= k + 1; ++b) unite(a, b);
    }
    const std::size_t first_c = start[c], last_c = start[c + 1] - 1, first_d = start[d], last_d = start[d + 1] - 1;
    if (k_of(first_c) == 0 && k_of(last_d) == n_ - 1) unite(first_c, last_d);
    if (k_of(last_c) == n_ - 1 && k_of(first_d) == 0) unite(last_c, first_d);
  };
  for (std::size_t c = 0; c < column.size(); ++c) {
    const int i = static_cast<int>(column[c] >> 21), j = static_cast<int>(column[c] & 0x1FFFFF);
    for (std::size_t a = start[c] + 1; a < start[c + 1]; ++a)
      if (k_of(a) == k_of(a - 1) + 1) unite(a - 1, a);
    if (k_of(start[c]) == 0 && k_of(start[c + 1] - 1) == n_ - 1) unite(start[c], start[c + 1] - 1);
    // The neighbouring columns after this one.
    constexpr std::pair<int, int> kLater[] = {{0, 1}, {1, -1}, {1, 0}, {1, 1}};
    for (const auto& [di, dj] : kLater) {
      const int ni = i + di, nj = j + dj;
      if (ni >= n_ || nj < 0 || nj >= n_) continue;
      const std::uint64_t want = (static_cast<std::uint64_t>(ni) << 21) | static_cast<std::uint64_t>(nj);
      const auto it = std::lower_bound(column.begin() + static_cast<std::ptrdiff_t>(c) + 1, column.end(), want);
      if (it != column.end() && *it == want) join(c, static_cast<std::size_t>(it - column.begin()));
    }
  }
  std::vector<int> label(m, -1), root_label(m, -1);
  count = 0;
  for (std::size_t a = 0; a < m; ++a) {
    const std::size_t r = find(a);
    if (root_label[r] < 0) root_label[r] = count++;
    label[a] = root_label[r];
  }
  return label;
}

}  // namespace fdml
