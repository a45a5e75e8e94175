#pragma once
/// \file
/// The n × n × n grid over bbox(W) × [−π, π) (DESIGN §1) and the mask of cells that may meet W.
#include <cstdint>
#include <utility>
#include <vector>

#include "fdml/geometry/types.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Grid geometry with outward-rounded cell boundaries: cell i spans at most
/// [x_lo[i], x_hi[i+1]] (and likewise in y), which contains the exact real cell.
/// Proof: proofs/01-floating-point.md (F2).
class Grid {
 public:
  /// Grid of n cells per axis over `box` × [−π, π). \pre n ≥ 1, box non-degenerate. O(n) exact
  /// rational boundary computations.
  Grid(const BBox2& box, int n);
  /// Cells per axis.
  int n() const { return n_; }
  /// The xy-domain, bbox(W).
  const BBox2& box() const { return box_; }
  /// Boundary i (0 ≤ i ≤ n) of the x axis rounded down / up; likewise in y. O(1).
  double x_lo(int i) const { return xlo_[i]; }
  double x_hi(int i) const { return xhi_[i]; }
  double y_lo(int j) const { return ylo_[j]; }
  double y_hi(int j) const { return yhi_[j]; }
  /// Nearest-double cell bounds (for output, not for certification).
  double x_at(double i) const { return box_.xmin + i * box_.width() / n_; }
  double y_at(double j) const { return box_.ymin + j * box_.height() / n_; }
  /// −π + k·2π/n (nearest double), k possibly fractional.
  double theta_at(double k) const;
  /// The most cells per axis that the double arithmetic of masks and enclosures resolves on
  /// `box`: a cell stays at least 1e-9 of the largest coordinate (about 4.5·10⁶ of its ulps), so
  /// that CellMask's margin of a thousandth of a cell dwarfs their rounding.
  /// Proof: proofs/04-completeness.md (C, step 1).
  static int max_cells(const BBox2& box);
  /// Index of the cell containing x, y or θ (θ in [−π, π)), clamped to [0, n). O(1).
  int cell_x(double x) const;
  int cell_y(double y) const;
  int cell_theta(double theta) const;

 private:
  BBox2 box_;
  int n_;
  std::vector<double> xlo_, xhi_, ylo_, yhi_;
};

/// The xy-cells [i0, i1) × [j0, j1) of a grid.
struct CellWindow {
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
};

/// n × n mask of the xy-cells that may meet W, with 2D prefix sums for O(1) range queries.
/// Conservative: a cell marked 0 certainly does not meet the closed workspace. A mask may be
/// built over a window only: the cells outside it count as marked.
/// Proof: proofs/04-completeness.md (C, step 1).
class CellMask {
 public:
  /// An empty mask (n = 0).
  CellMask() = default;
  /// O(n² + n·E). \pre grid.n() ≥ 1
  CellMask(const Workspace& w, const Grid& grid);
  /// Over `window` (clamped to the grid) only: O(a·b + b·E) for a window of a × b cells.
  CellMask(const Workspace& w, const Grid& grid, CellWindow window);
  /// The cells that may meet a marked pixel of `r` (closed pixels), over `window`: O(a·b + pixels).
  CellMask(const PixelRaster& r, const Grid& grid, CellWindow window);
  /// The mask of `outer`, and the mask of the cells that may meet outer \ interior(inner), for a
  /// map interval inner ⊆ outer (those either boundary may touch, and those inside outer but
  /// outside inner), over `window`. The cost of two masks.
  static std::pair<CellMask, CellMask> outer_and_band(const Workspace& inner, const Workspace& outer,
                                                      const Grid& grid, CellWindow window);
  /// The whole grid as a window.
  static CellWindow all(const Grid& grid) { return {0, grid.n(), 0, grid.n()}; }
  /// Whether some cell in [i0, i1] × [j0, j1] (inclusive, clamped) may meet W. O(1).
  bool any(int i0, int i1, int j0, int j1) const;
  /// Whether cell (i, j) may meet W. O(1).
  bool cell(int i, int j) const { return any(i, i, j, j); }
  /// Cells per axis.
  int n() const { return n_; }
  /// Bytes a mask of resolution n needs (for budget checks before allocating).
  static double bytes_needed(int n) { return (n + 1.0) * (n + 1.0) * sizeof(std::uint32_t) + 2.0 * n * n; }

 private:
  CellMask(int n, CellWindow window, const std::vector<std::uint8_t>& marked);
  // Per cell of the window: 0 outside, 1 inside, 2 possibly touched by the boundary.
  static std::vector<std::uint8_t> states(const Workspace& w, const Grid& grid, const CellWindow& window);
  static CellWindow clamped(CellWindow window, int n);

  int n_ = 0;
  CellWindow window_;
  std::vector<std::uint32_t> sum_;  // prefix sums over the window, (width + 1) × (height + 1)
};

}  // namespace fdml
