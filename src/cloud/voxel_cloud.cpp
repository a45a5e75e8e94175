#include "fdml/cloud/voxel_cloud.hpp"

#include <algorithm>
#include <numeric>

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
  // Each pair once: only neighbours with a larger key, searched after a.
  for (std::size_t a = 0; a < m; ++a)
    for_each_neighbour(n_, index_of(keys_[a]), [&](int i, int j, int k) {
      const std::uint64_t key = key_of(i, j, k);
      if (key <= keys_[a]) return;
      const auto it = std::lower_bound(keys_.begin() + static_cast<std::ptrdiff_t>(a) + 1, keys_.end(), key);
      if (it == keys_.end() || *it != key) return;
      std::size_t ra = find(a), rb = find(static_cast<std::size_t>(it - keys_.begin()));
      if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);  // root = smallest index
    });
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
