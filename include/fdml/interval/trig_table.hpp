#pragma once
/// \file
/// Rigorous per-cell angle data for a grid of n heading cells: cone boundary directions and
/// enclosures of a rotated offset, built from MPFI enclosures (directed rounding).
#include <utility>
#include <vector>

#include "fdml/geometry/types.hpp"

namespace fdml {

/// Range hull over index ranges of per-cell enclosures [lo_k, hi_k]: O(n log n) build, O(1) query.
/// Proof: proofs/02-heading-tables.md (T3).
class RangeHull {
 public:
  RangeHull() = default;
  /// Builds the sparse tables. \pre lo.size() == hi.size() ≥ 1. O(n log n).
  RangeHull(std::vector<double> lo, std::vector<double> hi);
  /// min lo_k and max hi_k over k in [a, b] (inclusive). \pre 0 ≤ a ≤ b < n
  std::pair<double, double> query(int a, int b) const;

 private:
  std::vector<std::vector<double>> lo_, hi_;
};

/// For cell k of n heading cells, the sensor headings are θ + dθ ± δθ with θ in
/// [−π + k·2π/n, −π + (k+1)·2π/n].
struct HeadingTable {
  int n = 0;
  double cell_angle = 0;  ///< angular width of one cell's headings, widening included (upper bound)
  /// cw[k]: a double vector strictly clockwise of every heading of cell k, by less than 1e-9 rad.
  std::vector<Point2> cw;
  /// ccw[k]: a double vector strictly counter-clockwise of every heading of cell k.
  std::vector<Point2> ccw;
  bool has_offset = false;
  RangeHull offset_x, offset_y;  ///< enclosures of R(θ)(dx, dy) for θ in cell k
};

/// Builds the table for motion (dx, dy, dθ) with heading tolerance dtheta_tol ≥ 0.
/// \pre n ≥ 4. Running time O(n) interval operations plus O(n/32) MPFI evaluations, and
/// O(n log n) for the range hulls. \throws InternalError if a rigorous check fails.
/// Proof: proofs/02-heading-tables.md (T1, T2).
HeadingTable make_heading_table(int n, double dx, double dy, double dtheta, double dtheta_tol);

/// The table of (dx, dy, dθ) from the cone directions of a table for (·, ·, dθ) and the offsets of
/// one for (dx, dy, ·): the directions do not depend on the translation, nor the offsets on the
/// turn, so motions that share either share its MPFI work. Equal, field by field, to
/// make_heading_table(n, dx, dy, dθ, δθ). \pre both tables have the same n.
HeadingTable combine_heading_tables(const HeadingTable& directions, const HeadingTable& offsets);

}  // namespace fdml
