#pragma once
// A bucket grid of a map's edges, for the annulus test (proofs/03-enclosure.md, E10).
#include <cstdint>
#include <vector>

#include "cspace/enclosure.hpp"

namespace fdml::detail {

class EdgeGrid {
 public:
  EdgeGrid() = default;
  /// The edges of `a` and of `b` (null: none) that lie on a boundary or a wall (not strips).
  EdgeGrid(const std::vector<EdgeData>& a, const std::vector<EdgeData>* b);

  /// True if no edge may hold a point p + t·u (p ∈ P, u in the fan's narrow cone, t in the
  /// reading). False when it may, when the fan is wide, or when the annulus's box spans more than
  /// `max_cells` cells (testing it would cost more than it may save). Must run under a RoundingGuard.
  bool annulus_clear(const Fan& fan, const Reading& r, long max_cells, std::uint64_t* edge_tests) const;

  bool empty() const { return edges_.empty(); }

 private:
  double x0_ = 0, y0_ = 0, cell_ = 1;
  int nx_ = 0, ny_ = 0;
  std::vector<const EdgeData*> edges_;
  std::vector<std::uint32_t> start_;  // cell c holds ids_[start_[c] .. start_[c + 1])
  std::vector<std::uint32_t> ids_;
};

}  // namespace fdml::detail
