#pragma once
/// \file
/// Exact geometric predicates on double inputs (CGAL's filtered exact kernel behind a thin,
/// light-weight interface so that callers do not include CGAL).
#include "fdml/geometry/types.hpp"

namespace fdml {

/// Sign of the orientation of (p, q, r): +1 left turn, −1 right turn, 0 collinear. Exact.
int orientation(Point2 p, Point2 q, Point2 r);

/// Whether the closed segments [a, b] and [c, d] share a point. Exact.
bool segments_intersect(Point2 a, Point2 b, Point2 c, Point2 d);

/// Whether p lies on the closed segment [a, b]. Exact.
bool on_segment(Point2 p, Point2 a, Point2 b);

/// One edge's share of the exact point-in-polygon rule (Workspace::locate): true if p lies on
/// [a, b]; otherwise flips `inside` when the edge crosses the ray from p toward +x (half-open in
/// y, so a vertex on the ray counts once). Over every edge of a polygon with holes, `inside` ends
/// true exactly for points inside the outer ring and in no hole.
inline bool on_edge_or_crossing(Point2 p, Point2 a, Point2 b, bool& inside) {
  // Exact comparisons of doubles skip the predicates for edges that are clearly irrelevant.
  if ((a.y > p.y && b.y > p.y) || (a.y < p.y && b.y < p.y) || (a.x < p.x && b.x < p.x)) return false;
  if (on_segment(p, a, b)) return true;
  if ((a.y > p.y) != (b.y > p.y)) {
    const int o = orientation(a, b, p);
    if ((b.y > a.y) ? o > 0 : o < 0) inside = !inside;
  }
  return false;
}

}  // namespace fdml
