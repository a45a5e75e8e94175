#pragma once
/// \file
/// Exact first-hit ray shooting against the boundary of a workspace.
#include <memory>

#include "fdml/geometry/types.hpp"
#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Result of shooting one ray. For an origin inside W, `distance` is h: the length of the ray
/// to its first point on ∂W. For an origin on ∂W it is 0. For an origin outside W it is the
/// distance to the first boundary point the ray meets, and `hit` is false if there is none.
/// When the first point is shared by several edges (a vertex), `edge` is the lowest index.
struct RayHit {
  bool hit = false;
  double distance = 0;  ///< t·|dir|, within about 1e-13 relative; the edge and the order of hits are exact
  int edge = -1;        ///< index into Workspace::edges()
};

/// First-hit queries. Decisions are exact for the double ray (origin, direction): a double fast
/// path over a uniform grid of edges, with an exact rational fallback whenever two candidate hits,
/// or a hit and a vertex, are within the fast path's error bound. Thread-safe (const queries).
/// Construction O(E·G) for a G×G grid; a query visits the cells along the ray up to the hit.
class RayShooter {
 public:
  /// Builds the grid index over w's edges (copied). O(E · cells per edge).
  explicit RayShooter(const Workspace& w);
  ~RayShooter();
  RayShooter(RayShooter&&) noexcept;
  RayShooter& operator=(RayShooter&&) noexcept;

  /// Shoots from `origin` along the double vector `dir` (need not be unit). \pre dir ≠ 0, and
  /// origin and dir finite (FDML_ASSERT). Typically O(cells crossed up to the hit); exact rational arithmetic on near-ties.
  RayHit shoot(Point2 origin, Point2 dir) const;
  /// Shoots along (cos theta, sin theta) as computed in double.
  RayHit shoot(Point2 origin, double theta) const;
  /// h(x, y, θ) (DESIGN §1). Meaningful for (x, y) in W.
  double h(double x, double y, double theta) const { return shoot({x, y}, theta).distance; }

  /// Where p lies, as Workspace::locate (the same exact predicates and crossing rule), from the
  /// edges in the cells of p's row to its right: O(√E) where locate is O(E).
  Location locate(Point2 p) const;
  /// The distance from p to the nearest point of ∂W (as distance_to_segment, the least over the
  /// edges), from the cells in rings around p's until no farther edge can be nearer.
  double distance_to_boundary(Point2 p) const;
  /// Reference: exact rational test against every edge, no index. O(E) rationals per ray.
  RayHit shoot_exact_brute_force(Point2 origin, Point2 dir) const;

  /// How many queries so far needed the exact fallback (statistics; relaxed atomic).
  long exact_fallbacks() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fdml
