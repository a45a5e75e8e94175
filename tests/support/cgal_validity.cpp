// Kept alone, and out of the library: CGAL's general-polygon-set validity check is the heaviest
// translation unit here, and its package (Boolean_set_operations_2) is GPL-3.0-or-later.
#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Gps_segment_traits_2.h>
#include <CGAL/Polygon_with_holes_2.h>

#include "support/cgal_validity.hpp"

namespace fdml {

bool cgal_is_valid_polygon_with_holes(const std::vector<Ring>& rings) {
  // Our own checks explain failures on one line; CGAL's multi-line warnings would only repeat them.
  const auto previous = CGAL::set_warning_handler([](const char*, const char*, const char*, int, const char*) {});
  using K = CGAL::Exact_predicates_exact_constructions_kernel;
  using Polygon = CGAL::Polygon_2<K>;
  using Traits = CGAL::Gps_segment_traits_2<K>;
  auto to_polygon = [](const Ring& ring) {
    Polygon p;
    for (const Point2& v : ring) p.push_back(K::Point_2(v.x, v.y));
    return p;
  };
  CGAL::Polygon_with_holes_2<K> pwh(to_polygon(rings.front()));
  for (std::size_t i = 1; i < rings.size(); ++i) pwh.add_hole(to_polygon(rings[i]));
  Traits traits;
  bool ok = false;
  try {
    ok = CGAL::is_valid_polygon_with_holes(pwh, traits);
  } catch (const CGAL::Failure_exception&) {
    // An internal CGAL assertion (seen with coordinates near 1e100): report the map as invalid
    // on one line rather than let a CGAL exception escape.
    ok = false;
  }
  CGAL::set_warning_handler(previous);
  return ok;
}

}  // namespace fdml
