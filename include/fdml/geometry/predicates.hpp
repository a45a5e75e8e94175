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

}  // namespace fdml
