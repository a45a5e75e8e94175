#pragma once
// The paper's marching-voxel classifier (DESIGN §4): h∘g_i sampled at voxel corners by exact ray
// shooting, straddle test, 26-neighbour dilation, intersection. The baseline, not certified.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <vector>

#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/workspace.hpp"

namespace fdml::detail {

struct HeuristicReading {
  Motion<double> motion;
  double lo, hi;  ///< straddle test: some corner ≥ lo and some corner ≤ hi (hi = ∞: no return)
};

struct HeuristicStats {
  std::uint64_t corners = 0;  ///< rays shot
  bool budget_exceeded = false;
};

/// Sorted keys of the voxels in ∩_i dilate(S_i). Corners are evaluated only where the result
/// can still change: S_i is needed only on the dilation of the candidates left by readings
/// 1..i−1, so the output equals the dense definition. Memory: one byte per corner and per voxel.
/// `device`: an OpenCL corner sampler, or nullptr for the exact CPU ray shooter.
std::vector<std::uint64_t> classify_heuristic(const Workspace& w, const RayShooter& shooter, const Grid& grid,
                                              const std::vector<HeuristicReading>& readings,
                                              std::chrono::steady_clock::time_point deadline, HeuristicStats& stats,
                                              const class OpenClCornerSampler* device = nullptr);

}  // namespace fdml::detail
