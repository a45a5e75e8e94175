#pragma once
/// \file
/// Sparse voxel clouds over an n × n × n grid: sorted keys, memory proportional to the cloud.
#include <cstdint>
#include <vector>

namespace fdml {

/// Integer voxel coordinates (i: x, j: y, k: θ).
struct VoxelIndex {
  int i, j, k;
  friend bool operator==(const VoxelIndex&, const VoxelIndex&) = default;
};

/// A set of voxels (i, j, k) of an n-grid, θ (k) periodic. Stored as sorted 63-bit keys.
class VoxelCloud {
 public:
  /// The empty cloud (n = 0).
  VoxelCloud() = default;
  /// \pre keys sorted and unique, each from key_of with this n.
  VoxelCloud(int n, std::vector<std::uint64_t> keys);
  /// Sortable key of voxel (i, j, k); \pre 0 ≤ i, j, k < 2^21. O(1).
  static std::uint64_t key_of(int i, int j, int k) {
    return (static_cast<std::uint64_t>(i) << 42) | (static_cast<std::uint64_t>(j) << 21) | static_cast<std::uint64_t>(k);
  }
  /// Inverse of key_of. O(1).
  static VoxelIndex index_of(std::uint64_t key) {
    return {static_cast<int>(key >> 42), static_cast<int>((key >> 21) & 0x1FFFFF), static_cast<int>(key & 0x1FFFFF)};
  }

  /// Resolution of the grid the cloud lives on.
  int n() const { return n_; }
  /// Number of voxels. O(1).
  std::size_t size() const { return keys_.size(); }
  bool empty() const { return keys_.empty(); }
  /// The sorted keys (deterministic order: by i, then j, then k).
  const std::vector<std::uint64_t>& keys() const { return keys_; }
  /// Whether voxel (i, j, k) is in the cloud. O(log N).
  bool contains(int i, int j, int k) const;

  /// Set intersection, O(N + M). \pre same n
  VoxelCloud intersect(const VoxelCloud& other) const;
  /// 26-neighbour dilation (θ wraps; x and y clamp at the grid), O(27 N log N).
  VoxelCloud dilate() const;
  /// Connected components in the 26-neighbourhood with θ cells 0 and n−1 adjacent. Iterative
  /// (union–find over merged (i, j) columns), O(N log N). Returns one label per key, labels
  /// 0..count−1 in order of their smallest key.
  std::vector<int> components(int& count) const;

 private:
  int n_ = 0;
  std::vector<std::uint64_t> keys_;
};

}  // namespace fdml
