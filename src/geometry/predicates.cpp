#include "fdml/geometry/predicates.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

namespace fdml {
namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
K::Point_2 cgal(Point2 p) { return {p.x, p.y}; }
}  // namespace

int orientation(Point2 p, Point2 q, Point2 r) {
  return static_cast<int>(CGAL::orientation(cgal(p), cgal(q), cgal(r)));
}

bool segments_intersect(Point2 a, Point2 b, Point2 c, Point2 d) {
  return CGAL::do_intersect(K::Segment_2(cgal(a), cgal(b)), K::Segment_2(cgal(c), cgal(d)));
}

bool on_segment(Point2 p, Point2 a, Point2 b) {
  if (orientation(a, b, p) != 0) return false;
  return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
         p.y <= std::max(a.y, b.y);
}

}  // namespace fdml
